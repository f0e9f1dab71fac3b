"""sitl_mock: the simulated world and grid-based mock autopilots speaking real MAVLink 2.

It may import ``companion.core`` (the brain under test and the mission schema) but never
``companion.protocol`` or ``companion.adapters``: the mock speaks MAVLink with its own code.
"""
