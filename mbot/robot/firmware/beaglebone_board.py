"""`BeagleboneBoard`: the `Board` interface on a BeagleBone Blue, through librobotcontrol's Python bindings
(the `rcpy` package), imported only when this board is chosen."""

from __future__ import annotations

import importlib
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from mbot.errors import UserError
from mbot.robot.firmware.calibration import BoardWiring
from mbot.robot.board import BoardReading, safe_duty

log = logging.getLogger("mbot.firmware.beaglebone")

RCPY_MISSING = ("--board beaglebone needs librobotcontrol's Python bindings: on the BeagleBone Blue, "
                "install librobotcontrol (apt install librobotcontrol) and then the rcpy package (pip install rcpy)")
CHANNELS = range(1, 5)   # the Blue's motor and encoder channels


@dataclass(frozen=True)
class BeagleboneParams:
    """`dmp_sample_rate_hz`: the IMU's motion processor rate (a divisor of 200; the loop runs at 50..100 Hz,
    so a sample is always fresh); `imu_timeout_s`: a read of the IMU that takes longer than this (the DMP
    stopped interrupting) makes the board count as silent, so the loop stops the motors;
    `enable_magnetometer`: read the compass too (else `mag` is zeros); `wiring`: channels and polarities."""

    dmp_sample_rate_hz: int = 200
    imu_timeout_s: float = 0.2
    enable_magnetometer: bool = False
    wiring: BoardWiring = field(default_factory=BoardWiring)


def import_rcpy():
    """The rcpy package with its motor, encoder and mpu9250 modules, or a one-line `UserError`."""
    try:
        rcpy = importlib.import_module("rcpy")
        for name in ("motor", "encoder", "mpu9250"):
            importlib.import_module(f"rcpy.{name}")
    except (ImportError, OSError):   # not installed, or installed without librobotcontrol beneath it
        raise UserError(RCPY_MISSING) from None
    return rcpy


class BeagleboneBoard:
    """Encoders and motor duty on the Blue's channels, gyro, accelerometer and DMP heading from its MPU-9250.

    Readings are stamped with `clock_us` (default: the monotonic clock in microseconds; the firmware loop
    maps them onto the Pi's clock). rcpy's gyro is in degrees per second; readings carry rad/s.
    """

    def __init__(self, params: BeagleboneParams = BeagleboneParams(),
                 clock_us: Callable[[], int] = lambda: time.monotonic_ns() // 1000) -> None:
        wiring = params.wiring
        for name in ("left_motor_channel", "right_motor_channel", "left_encoder_channel", "right_encoder_channel"):
            if getattr(wiring, name) not in CHANNELS:
                raise UserError(f"wiring.{name} = {getattr(wiring, name)}: a BeagleBone Blue has channels 1..4")
        if 200 % params.dmp_sample_rate_hz:
            raise UserError(f"DMP sample rate {params.dmp_sample_rate_hz} Hz is not a divisor of 200")
        rcpy = import_rcpy()
        self.params = params
        self._rcpy = rcpy
        self._clock_us = clock_us
        rcpy.set_state(rcpy.RUNNING)
        self._imu = rcpy.mpu9250.IMU(enable_dmp=True, dmp_sample_rate=params.dmp_sample_rate_hz,
                                     enable_magnetometer=params.enable_magnetometer)
        # The DMP read blocks until the next sample; it runs on a daemon thread so that a dead DMP can hang
        # neither the loop nor the process's exit.
        self._pending: _Call | None = None
        self.imu_timeouts = 0
        self.imu_errors = 0
        self._failing = False

    def read(self) -> BoardReading | None:
        data = self._read_imu()
        if data is None:
            return None
        w, encoder = self.params.wiring, self._rcpy.encoder
        left = w.left_encoder_polarity * int(encoder.get(w.left_encoder_channel))
        right = w.right_encoder_polarity * int(encoder.get(w.right_encoder_channel))
        gx, gy, gz = (math.radians(float(v)) for v in data["gyro"])
        roll, pitch, yaw = (float(v) for v in data["tb"])
        return BoardReading(utime=self._clock_us(), left_ticks=left, right_ticks=right,
                            gyro_radps=(gx, gy, w.imu_yaw_polarity * gz),
                            accel_mps2=tuple(float(v) for v in data["accel"]),
                            mag=tuple(float(v) for v in data.get("mag", (0.0, 0.0, 0.0))),
                            tb_angles_rad=(roll, pitch, w.imu_yaw_polarity * yaw),
                            temp_c=float(data.get("temp", 0.0)))

    def set_duty(self, left: float, right: float) -> None:
        w, motor = self.params.wiring, self._rcpy.motor
        motor.set(w.left_motor_channel, w.left_motor_polarity * safe_duty(left))
        motor.set(w.right_motor_channel, w.right_motor_polarity * safe_duty(right))

    def close(self) -> None:
        self.set_duty(0.0, 0.0)

    def _read_imu(self) -> dict | None:
        if self._pending is None:
            self._pending = _Call(self._imu.read)
        if not self._pending.done.wait(self.params.imu_timeout_s):
            self.imu_timeouts += 1   # the same read is waited for again next step
            return None
        call, self._pending = self._pending, None
        if call.error is not None:   # rcpy.mpu9250.error, or whatever the bindings raise on a failed read
            self.imu_errors += 1
            if not self._failing:
                log.warning("IMU read failed: %s", call.error)
            self._failing = True
            return None
        self._failing = False
        return call.result


class _Call:
    """`fn()` on a daemon thread; `done` is set when it returned (`result`) or raised (`error`)."""

    def __init__(self, fn: Callable[[], dict]) -> None:
        self.done = threading.Event()
        self.result: dict | None = None
        self.error: Exception | None = None
        threading.Thread(target=self._run, args=(fn,), name="mpu9250", daemon=True).start()

    def _run(self, fn: Callable[[], dict]) -> None:
        try:
            self.result = fn()
        except Exception as err:    # handed to the loop's thread, which logs and counts it
            self.error = err
        finally:
            self.done.set()
