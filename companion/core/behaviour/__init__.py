"""The BT-OPP and OPP behaviour trees (paper Fig. 2), built with py_trees.

py_trees is imported only in this package: the pursuer, the planners and VTB-T never know about
trees. ``keys`` names the blackboard keys, ``leaves`` holds the condition and action behaviours,
``trees`` the tree factories and ``render_tree``, and ``runner`` the ``PursuitTree`` the pursuer
ticks. The leaves reach their collaborators only through ``companion.core.decision``'s
``GoalSource`` and ``PathSource``, so nothing here imports the pursuer.
"""

from companion.core.behaviour.trees import create_bt_opp_tree, create_opp_tree, render_tree

__all__ = ["create_bt_opp_tree", "create_opp_tree", "render_tree"]
