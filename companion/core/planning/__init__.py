"""Grid planners behind one protocol (``base.Planner``) and the registry of their names."""
