"""Encoding of the plant's HIL messages (shared/CONTRACT.md "Plant ⇄ autopilot") to MAVLink 2 bytes.

Each packet is encoded once and kept as bytes, so a re-sent frame is byte-identical to the first send.
"""

from __future__ import annotations

from flightkit.frames import GRAVITY_MPS2, Vec3
from flightkit.mavfields import INT16_MAX, UINT16_MAX, int16
from flightkit.transport import mavlink
from sitl.battery import BatteryReading
from sitl.dynamics import PlantState
from sitl.sensors.gps import GpsFix

_COG_UNKNOWN = 65535
BATTERY_CELL_FIELDS = 10


def _uint16(value: float) -> int:
    return max(0, min(65534, round(value)))  # 65535 means "unknown" in these fields


class HilEncoder:
    """Packs HIL_SENSOR, HIL_GPS, HIL_STATE_QUATERNION and BATTERY_STATUS with one sequence counter."""

    def __init__(self, system_id: int = 1, component_id: int = 1) -> None:
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)

    @property
    def system_id(self) -> int:
        """The sysid stamped on every packet (the autopilot's, once it has said it)."""
        return self._mav.srcSystem

    @system_id.setter
    def system_id(self, value: int) -> None:
        self._mav.srcSystem = value

    def _pack(self, msg: mavlink.MAVLink_message) -> bytes:
        buf = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return buf

    def sensor(
        self,
        time_us: int,
        imu: tuple[float, ...],
        mag_frd_gauss: Vec3,
        baro: tuple[float, float, float],
        fields_updated: int,
    ) -> bytes:
        """HIL_SENSOR: ``imu`` = (ax, ay, az m/s², gx, gy, gz rad/s), ``baro`` = (hPa, m, °C);
        ``fields_updated`` from :mod:`flightkit.hil`."""
        return self._pack(
            mavlink.MAVLink_hil_sensor_message(
                time_us, imu[0], imu[1], imu[2], imu[3], imu[4], imu[5],
                mag_frd_gauss[0], mag_frd_gauss[1], mag_frd_gauss[2],
                baro[0], 0.0, baro[1], baro[2], fields_updated, 0,
            )
        )

    def gps(self, time_us: int, fix: GpsFix) -> bytes:
        """HIL_GPS of one fix, stamped ``time_us`` (when it is delivered)."""
        vn, ve, vd = fix.vel_ned_mps
        speed_mps = fix.ground_speed_mps
        cog_cdeg = _COG_UNKNOWN if speed_mps < 1e-3 else round(fix.course_deg * 100.0) % 36000
        return self._pack(
            mavlink.MAVLink_hil_gps_message(
                time_us, fix.fix_type, round(fix.lat_deg * 1e7), round(fix.lon_deg * 1e7),
                round(fix.alt_m * 1000.0), fix.eph_cm, fix.epv_cm, _uint16(speed_mps * 100.0),
                int16(vn * 100.0), int16(ve * 100.0), int16(vd * 100.0), cog_cdeg, fix.satellites, 0, 0,
            )
        )

    def state_quaternion(
        self,
        time_us: int,
        state: PlantState,
        lat_lon_alt: tuple[float, float, float],
        specific_force_frd_mps2: Vec3,
        true_airspeed_mps: float,
        indicated_airspeed_mps: float,
    ) -> bytes:
        """HIL_STATE_QUATERNION (truth): attitude, body rates, position, NED velocity, airspeed, accel."""
        lat_deg, lon_deg, alt_m = lat_lon_alt
        vn, ve, vd = state.vel_ned_mps
        p, q, r = state.rates_frd_rps
        mg_per_mps2 = 1000.0 / GRAVITY_MPS2
        fx, fy, fz = specific_force_frd_mps2
        return self._pack(
            mavlink.MAVLink_hil_state_quaternion_message(
                time_us, list(state.quat_wxyz), p, q, r,
                round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_m * 1000.0),
                int16(vn * 100.0), int16(ve * 100.0), int16(vd * 100.0),
                _uint16(indicated_airspeed_mps * 100.0), _uint16(true_airspeed_mps * 100.0),
                int16(fx * mg_per_mps2), int16(fy * mg_per_mps2), int16(fz * mg_per_mps2),
            )
        )

    def battery(self, reading: BatteryReading) -> bytes:
        """BATTERY_STATUS of the pack: cell voltages (mV, the pack's voltage shared evenly), current cA,
        consumed mAh and hJ, remaining %; no temperature. The charge state is left UNDEFINED: the
        autopilot judges it against its own thresholds (BAT_LOW_THR ...)."""
        cell_mv = min(65534, round(reading.voltage_v * 1000.0 / reading.cells))
        voltages = [cell_mv] * reading.cells + [UINT16_MAX] * (BATTERY_CELL_FIELDS - reading.cells)
        return self._pack(
            mavlink.MAVLink_battery_status_message(
                0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, INT16_MAX, voltages,
                int16(reading.current_a * 100.0), round(reading.consumed_mah),
                round(reading.energy_consumed_j / 100.0),
                round(reading.remaining_frac * 100.0), 0, mavlink.MAV_BATTERY_CHARGE_STATE_UNDEFINED,
                [0, 0, 0, 0], mavlink.MAV_BATTERY_MODE_UNKNOWN, 0,
            )
        )
