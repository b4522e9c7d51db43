"""What the plant, the autopilot and the ground station share.

- :mod:`flightkit.frames`: NED / FRD frames, quaternions (w, x, y, z), flat-earth geodetic conversion.
- :mod:`flightkit.transport`: asyncio MAVLink 2 over UDP on pymavlink's codec.
- :mod:`flightkit.addresses`: parsing of ``udpout:HOST:PORT`` style link strings.
- :mod:`flightkit.simclock`: simulated time taken from ``time_usec`` and fixed-rate schedules on it.
- :mod:`flightkit.airframe`: the airframe description (the paper's Table 2) loaded from a data file.
"""
