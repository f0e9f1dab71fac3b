"""Sans-I/O codecs: MAVLink ↔ core facts, command bookkeeping, setpoint choice, MQTT payloads.

Nothing in this package opens a socket, starts a task or reads a clock; the adapters do that.
"""
