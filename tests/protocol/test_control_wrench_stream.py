"""The motors and the controller's own command on the wire: ACTUATOR_OUTPUT_STATUS and DEBUG_FLOAT_ARRAY
``CTRL_U`` from the real autopilot wiring to a pymavlink ground station, at 20 Hz of simulated time, at
the same instants (what Fig. 2 sets side by side). In flight they are checked end to end
(tests/e2e/test_gcs_fly_square.py)."""

from __future__ import annotations

import math

from tests.protocol.linked_autopilot import Frames, linked_autopilot
from tests.protocol.services.harness import run


def test_motors_and_the_controllers_command_stream_together_at_20_hz() -> None:
    async def scenario() -> None:
        async with linked_autopilot() as (app, gcs):
            # GIVEN a disarmed autopilot WHEN 1 s of simulated time passes
            await Frames(app).run(1.0)
            motors = [m for m in gcs.log if m.get_type() == "ACTUATOR_OUTPUT_STATUS"]
            arrays = [m for m in gcs.log if m.get_type() == "DEBUG_FLOAT_ARRAY"]
            # THEN both come 20 times a second (from the first frame, 4 ms, to 1 s), with ATTITUDE and
            # stamped alike with the frame's simulated time
            stamps_us = [m.time_usec for m in motors]
            assert len(stamps_us) == 21 and stamps_us[0] == 4000 and stamps_us[-1] == 1_000_000
            assert [m.time_usec for m in arrays] == stamps_us
            assert [m.time_boot_ms * 1000 for m in gcs.log if m.get_type() == "ATTITUDE"] == stamps_us
            # AND they say the motors are off (the four of bitmask 0b1111) and no controller flies
            assert all(m.active == 0b1111 and list(m.actuator[:4]) == [0.0] * 4 for m in motors)
            assert {m.name for m in arrays} == {"CTRL_U"} and {m.array_id for m in arrays} == {1}
            assert all(math.isnan(v) for m in arrays for v in m.data[:4])
            record = app.core.record
            assert record.torque_sp is None and tuple(record.motors) == (0.0,) * 4

    run(scenario)
