"""The flight core frame by frame, without sockets: motors follow arming, launch and landing; what it
publishes (its FlightRecord) says so."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.app import CONFIG_CLASSES
from autopilot.flight import FlightCore
from autopilot.paramspec import specs_of
from autopilot.topics import BaroSample, GnssFix, ImuSample, MagSample
from flightkit.airframe import load_airframe
from flightkit.frames import GRAVITY_MPS2
from sitl.sensors.mag import MagConfig

HOME = (47.397742, 8.545594, 488.0)
FIELD_NED_GAUSS = np.array(MagConfig().field_ned_gauss())  # the plant's magnetometer at home
FRAME_US = 4000


def _defaults() -> dict[str, float]:
    return {spec.name: spec.default for cls in CONFIG_CLASSES for spec in specs_of(cls)}


def _run_at_rest(core: FlightCore, start_us: int, frames: int) -> list[tuple[float, ...]]:
    """Feed noise-free sensors of a vehicle standing level at home; the motor commands of each frame."""
    motors = []
    for k in range(frames):
        t = start_us + k * FRAME_US
        if k % 25 == 0:
            core.on_gps(GnssFix(t, *HOME, np.zeros(3), 0.5, 0.8, 3, 12))
        imu = ImuSample(t, np.array([0.0, 0.0, -GRAVITY_MPS2]), np.zeros(3))
        baro = BaroSample(t, HOME[2]) if k % 5 == 0 else None
        mag = MagSample(t, FIELD_NED_GAUSS.copy()) if k % 5 == 0 else None
        commands, _ = core.on_imu_frame(imu, baro, mag)
        motors.append(commands)
    return motors


@pytest.fixture
def aligned_core() -> FlightCore:
    core = FlightCore(_defaults(), load_airframe())
    _run_at_rest(core, 0, 2500)  # 10 s: aligned, origin fixed, pre-arm checks pass
    return core


def test_disarmed_motors_are_off_and_prearm_passes(aligned_core: FlightCore) -> None:
    record = aligned_core.record
    assert record.motors == (0.0, 0.0, 0.0, 0.0) and not record.armed
    assert aligned_core.commander.prearm_ok, aligned_core.commander.prearm_reasons
    assert record.estimate.state.valid
    assert record.attitude_sp is None and record.rate_sp is None and record.torque_sp is None


def test_armed_on_the_ground_idles_then_takeoff_spins_up(aligned_core: FlightCore) -> None:
    core = aligned_core
    idle = _defaults()["MOT_CMD_MIN"]
    assert core.commander.arm().accepted
    motors = _run_at_rest(core, 2500 * FRAME_US, 50)
    assert all(m == (idle,) * 4 for m in motors[1:])
    assert core.commander.takeoff(5.0).accepted
    motors = _run_at_rest(core, 2550 * FRAME_US, 50)
    assert all(math.isfinite(c) and 0.0 <= c <= 1.0 for m in motors for c in m)
    airframe = load_airframe()
    hover_cmd = airframe.hover_rotor_speed_radps / airframe.rotor_speed_max_radps
    assert min(motors[-1]) > 0.9 * hover_cmd  # climbing: about hover thrust or more
    record = core.record
    assert record.motors == motors[-1] and record.armed
    assert record.attitude_sp is not None and record.rate_sp is not None and record.torque_sp is not None
    assert record.thrust_frac == record.attitude_sp.thrust_n / airframe.max_thrust_n > 0.0


def test_a_non_finite_imu_sample_never_reaches_the_motors(aligned_core: FlightCore) -> None:
    core = aligned_core
    assert core.commander.arm().accepted and core.commander.takeoff(5.0).accepted
    _run_at_rest(core, 2500 * FRAME_US, 50)
    t = 2550 * FRAME_US
    commands, armed = core.on_imu_frame(ImuSample(t, np.full(3, np.nan), np.full(3, np.nan)), None, None)
    assert armed and all(math.isfinite(c) for c in commands)


def test_the_estimate_is_published_with_its_validity_and_reset_counters(aligned_core: FlightCore) -> None:
    estimate = aligned_core.record.estimate
    assert estimate.xy_valid and estimate.z_valid and estimate.v_xy_valid and estimate.v_z_valid
    assert estimate.heading_valid and estimate.validity.imu_ok
    # the first GPS fix after the alignment set position and velocity: one reset each
    assert (estimate.xy_reset_counter, estimate.v_xy_reset_counter) == (1, 1)
    # WHEN the GPS falls silent for longer than EKF_NOAID_TOUT THEN position and velocity are invalid
    t0 = 2500 * FRAME_US
    for k in range(round(_defaults()["EKF_NOAID_TOUT"] * 250) + 50):
        imu = ImuSample(t0 + k * FRAME_US, np.array([0.0, 0.0, -GRAVITY_MPS2]), np.zeros(3))
        aligned_core.on_imu_frame(imu, None, None)
    estimate = aligned_core.record.estimate
    assert not (estimate.xy_valid or estimate.z_valid or estimate.v_xy_valid or estimate.v_z_valid)
    assert not aligned_core.record.health.gps_fix_ok


def test_the_flying_controller_reads_its_own_reference_and_reports_its_diagnostics(
    aligned_core: FlightCore,
) -> None:
    # GIVEN the MPC (the default) flying a takeoff
    core = aligned_core
    assert core.commander.arm().accepted and core.commander.takeoff(5.0).accepted
    _run_at_rest(core, 2500 * FRAME_US, 250)
    record = core.record
    mpc = record.diagnostics_of("mpc")
    # THEN it read its own horizon (N + 1 rows at its step), solved every 50 Hz step and never fell back
    assert record.controller == "mpc" and record.reference is not None
    assert (len(record.reference.pos_ned_m), record.reference.dt_s) == (21, 0.05)
    # AND handed it on to the vehicle level with the setpoint (the altitude reference of mpc-att)
    assert record.attitude_sp is not None and record.attitude_sp.reference is record.reference
    assert mpc.solver is not None and mpc.solver.solves > 0 and mpc.solver.failures == 0
    assert (mpc.fallbacks, mpc.fallback_active) == (0, False)
    # WHEN CTRL_TYPE selects the PID in flight THEN it flies on one row of reference, and the MPC's
    # totals stay as they were
    values = _defaults() | {"CTRL_TYPE": 0}
    core.apply_parameters(values, "CTRL_TYPE")
    _run_at_rest(core, 2750 * FRAME_US, 25)
    record = core.record
    assert record.controller == "pid" and len(record.reference.pos_ned_m) == 1
    assert record.diagnostics_of("mpc").solver.solves == mpc.solver.solves
    assert record.diagnostics_of("pid").solver is None
    assert all(0.0 <= c <= 1.0 for c in record.motors) and record.torque_sp is not None


def test_ctrl_type_switches_the_vehicle_level_into_and_out_of_the_attitude_mpc_in_flight(
    aligned_core: FlightCore,
) -> None:
    # GIVEN the PID flying a takeoff
    core = aligned_core
    core.apply_parameters(_defaults() | {"CTRL_TYPE": 0}, "CTRL_TYPE")
    assert core.commander.arm().accepted and core.commander.takeoff(5.0).accepted
    _run_at_rest(core, 2500 * FRAME_US, 250)
    assert core.record.diagnostics_of("mpc-att").solver.solves == 0
    # WHEN CTRL_TYPE selects mpc-att THEN its MPC solves every 250 Hz frame, without falling back, and
    # the command carries the body rates it plans
    core.take_solves()
    core.apply_parameters(_defaults() | {"CTRL_TYPE": 3}, "CTRL_TYPE")
    _run_at_rest(core, 2750 * FRAME_US, 50)
    record = core.record
    att = record.diagnostics_of("mpc-att")
    assert record.controller == "mpc-att" and att.solver is not None
    assert att.solver.solves == 50 and (att.fallbacks, att.fallback_active) == (0, False)
    assert record.torque_sp is not None and record.torque_sp.rates_frd_rps is not None
    # with a reference as long as its MPC's horizon (12 x 8 ms) and a position step more, 20 ms apart
    assert (len(record.reference.pos_ned_m), record.reference.dt_s) == (7, 0.02)
    # AND each of those steps is in the solve log, one per frame, for telemetry
    steps, _ = core.take_solves()
    assert [(s.ctrl_type, s.time_us) for s in steps] == [(3, (2750 + k) * FRAME_US) for k in range(50)]
    assert all(s.answered and s.iterations > 0 for s in steps)
    # WHEN CTRL_TYPE selects the PID again THEN the PID inner loop flies, and the MPC no longer solves
    core.apply_parameters(_defaults() | {"CTRL_TYPE": 0}, "CTRL_TYPE")
    motors = _run_at_rest(core, 2800 * FRAME_US, 25)
    assert core.record.controller == "pid" and core.record.diagnostics_of("mpc-att").solver.solves == 50
    assert all(0.0 <= c <= 1.0 for m in motors for c in m)
