"""The pure core: grid, geometry, mission schema, planners, behaviour tree, VTB-T and pursuer.

Nothing under this package performs I/O: no asyncio, sockets, threads, subprocesses,
``time.sleep``, pymavlink or aiomqtt. Time and randomness come in as arguments, so the same
inputs always give the same decisions (tests/test_dependency_rule.py enforces this).
"""
