"""uavtrack companion: flies one tracking UAV over MAVLink and talks to its peers over MQTT."""

__version__ = "0.1.0"
