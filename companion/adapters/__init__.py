"""I/O at the edge: the MAVLink link, the setpoint streamer, the MQTT bus, the broker, tlogs."""
