"""The plant: a "+" quadrotor rigid body, its motors, wind and sensors, and the HIL bridge to the autopilot.

Folders and modules are the slots of the simulation loop (see ``sitl/README.md``); only
:mod:`sitl.bridge` touches sockets.
"""
