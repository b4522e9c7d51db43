"""The estimator's parameters: names for the parameter server, and defaults that match the plant."""

from __future__ import annotations

from autopilot.estimation import EkfConfig
from autopilot.paramspec import config_from_values, specs_of
from tests.unit.estimation.simulation import PlantNoise


def test_every_setting_is_a_parameter_named_ekf() -> None:
    specs = specs_of(EkfConfig)
    names = [s.name for s in specs]
    assert len(specs) == len(EkfConfig.__dataclass_fields__)
    assert len(set(names)) == len(names)
    assert all(n.startswith("EKF_") and len(n) <= 16 for n in names)
    assert all(s.unit or s.param_type == "INT32" for s in specs)  # an INT32 choice has no unit
    assert all(s.description and s.min_value < s.max_value for s in specs)


def test_noise_defaults_are_the_plants_sensor_models() -> None:
    cfg, plant = EkfConfig(), PlantNoise()
    assert cfg.imu_rate_hz == 250.0
    assert (cfg.accel_noise_mps2, cfg.accel_bias_rw, cfg.accel_bias_init_mps2) == (
        plant.accel_noise_mps2,
        plant.accel_bias_rw,
        plant.accel_bias_init_mps2,
    )
    assert (cfg.gyro_noise_rps, cfg.gyro_bias_rw, cfg.gyro_bias_init_rps) == (
        plant.gyro_noise_rps,
        plant.gyro_bias_rw,
        plant.gyro_bias_init_rps,
    )
    assert (cfg.baro_noise_m, cfg.baro_offset_rw) == (plant.baro_noise_m, plant.baro_bias_rw)
    assert (cfg.mag_noise_gauss, cfg.mag_declination_deg, cfg.mag_inclination_deg) == (
        plant.mag_noise_gauss,
        plant.declination_deg,
        plant.inclination_deg,
    )
    assert (cfg.gps_pos_noise_m, cfg.gps_alt_noise_m, cfg.gps_vel_noise_mps) == (
        plant.gps_pos_noise_m,
        plant.gps_alt_noise_m,
        plant.gps_vel_noise_mps,
    )


def test_config_rebuilds_from_parameter_values() -> None:
    cfg = config_from_values(EkfConfig, {"EKF_GPS_P_GATE": 3.0, "EKF_MAG_DECL": -1.5})
    assert cfg.gps_pos_gate_sd == 3.0 and cfg.mag_declination_deg == -1.5
    assert cfg.baro_gate_sd == EkfConfig().baro_gate_sd
