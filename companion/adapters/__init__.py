"""I/O at the edge: the MAVLink link and its transports, the setpoint streamer, the MQTT bus, the
broker, tlogs."""
