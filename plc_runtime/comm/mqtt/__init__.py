"""Sparkplug B 3.0 edge node over MQTT (``comm.mqtt``).

``proto``: the payload schema (a protobuf descriptor built in code); ``session``: bdSeq,
seq, aliases, report by exception and the payloads, pure; ``server``: the connection to the
broker (paho-mqtt), the only part that does I/O.
"""
