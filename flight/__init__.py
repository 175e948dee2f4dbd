"""The vehicle link: MAVLink 2 to an ArduCopter-style autopilot in GUIDED.

``link`` (VehicleLink: connection, threads, commands), ``telemetry`` (the cache the reader thread
fills), ``acks`` (replies matched to requests), ``modes``, ``targets`` (SET_POSITION_TARGET type
masks), ``setpoints`` (PathStreamer) over ``path`` (polyline geometry), ``tlog`` and ``connection``
(URLs, MAVLink 2). Nothing here knows about missions, planning or perception.
"""
