"""The autopilot's MAVLink services, pure protocol over a :class:`~autopilot.services.links.LinkSet`.

- :mod:`.links`: the GCS/API links as one (broadcast, reply, dispatch, GCS heartbeat age, counters).
- :mod:`.statustext`: STATUSTEXT, chunked per MAVLink 2.
- :mod:`.params`: :class:`ParamStore` (values, checks, persistence) and :class:`ParamServer`.
- :mod:`.mission_items`: what each mission type (mission, fence, rally) accepts; the MISSION_ITEM_INT codec.
- :mod:`.mission_store`: :class:`MissionStore` (the validated lists by mission type, persistence).
- :mod:`.mission_protocol`: :class:`MissionServer` (upload, download, clear of every type; the
  current mission item, owned by the flight logic).
- :mod:`.commands`: :class:`CommandServer` (COMMAND_LONG/INT -> handler -> one COMMAND_ACK).
- :mod:`.streams`: :class:`StreamScheduler` (telemetry on simulated time, message interval commands).
- :mod:`.identity`: AUTOPILOT_VERSION with the capabilities of these services.
- :mod:`.failsafe_config`: COM_DL_LOSS_T, the data-link timeout.

docs/mavlink.md describes what each service answers, its timeouts and error codes.
"""
