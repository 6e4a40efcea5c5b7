"""Stand-in for rcpy.mpu9250: `initialize(**config)`, the blocking `read()` (a dict: accel m/s^2, gyro
deg/s, quat, tb rad, temp; mag uT and head rad with the magnetometer), the `IMU` singleton and `error`."""

import rcpy

ACCEL_FSR_2G, ACCEL_FSR_4G, ACCEL_FSR_8G, ACCEL_FSR_16G = 0, 1, 2, 3
GYRO_FSR_250DPS, GYRO_FSR_500DPS, GYRO_FSR_1000DPS, GYRO_FSR_2000DPS = 0, 1, 2, 3


class error(Exception):
    pass


def initialize(**config):
    rcpy.cape.imu_config = dict(config)
    rcpy.cape.log.append(("imu", dict(config)))


def read():
    if rcpy.cape.imu_config is None:
        raise error("IMU not initialized")
    data = rcpy.cape.imu_read()
    if not rcpy.cape.imu_config.get("enable_magnetometer"):
        data.pop("mag", None)
        data.pop("head", None)
    return data


def power_off():
    rcpy.cape.imu_config = None


class IMU:
    _shared_state = {}

    def __init__(self, **kwargs):
        self.__dict__ = self._shared_state
        initialize(**kwargs)

    def set(self, **kwargs):
        initialize(**kwargs)

    def read(self):
        return read()
