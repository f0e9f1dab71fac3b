"""Sans-I/O protocols: the MAVLink session (codec, commands, vehicle state, sensing, command
bookkeeping), setpoint choice and the MQTT payloads.

Nothing in this package opens a socket, starts a task or reads a clock; the adapters do that.
"""
