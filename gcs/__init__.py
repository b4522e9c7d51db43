"""The ground station: an async MAVLink client library (:mod:`gcs.client`) and the ``gcs`` command line
built only on it (fly-square, status, mission, param, arm/disarm/takeoff/land/rtl, report), with flight
logs (tlog, CSV), metrics and plots."""
