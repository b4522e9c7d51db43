"""Protocol conformance of autopilot.services: real sockets, a pymavlink ground station."""
