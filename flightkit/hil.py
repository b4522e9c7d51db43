"""HIL_SENSOR ``fields_updated`` bits (MAVLink HIL_SENSOR_UPDATED_FLAGS), grouped by sensor.

The plant sets them on each frame it sends, the autopilot reads them back: one definition for both,
built from pymavlink's constants.
"""

from __future__ import annotations

from flightkit.transport import mavlink

HIL_SENSOR_ACCEL = (
    mavlink.HIL_SENSOR_UPDATED_XACC | mavlink.HIL_SENSOR_UPDATED_YACC | mavlink.HIL_SENSOR_UPDATED_ZACC
)
"""The three accelerometer axes."""

HIL_SENSOR_GYRO = (
    mavlink.HIL_SENSOR_UPDATED_XGYRO | mavlink.HIL_SENSOR_UPDATED_YGYRO | mavlink.HIL_SENSOR_UPDATED_ZGYRO
)
"""The three gyroscope axes."""

HIL_SENSOR_MAG = (
    mavlink.HIL_SENSOR_UPDATED_XMAG | mavlink.HIL_SENSOR_UPDATED_YMAG | mavlink.HIL_SENSOR_UPDATED_ZMAG
)
"""The three magnetometer axes."""

HIL_SENSOR_BARO = (
    mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE
    | mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT
    | mavlink.HIL_SENSOR_UPDATED_TEMPERATURE
)
"""A barometer sample: static pressure, pressure altitude and temperature."""
