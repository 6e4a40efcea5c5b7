"""The fake `rcpy` package (tests/fake_rcpy) on sys.path, and a cape backed by a simulated robot, so the
BeagleBone backend runs the firmware loop against the same physics as the simulated board."""

from __future__ import annotations

import math
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

from mbot.robot.firmware.calibration import BoardWiring

FAKE_RCPY = Path(__file__).parent / "fake_rcpy"


@contextmanager
def fake_rcpy():
    """Import the fake rcpy (fresh: a new cape) for the duration; sys.modules as it was afterwards."""
    sys.path.insert(0, str(FAKE_RCPY))
    try:
        import rcpy
        import rcpy.encoder  # noqa: F401
        import rcpy.motor  # noqa: F401
        import rcpy.mpu9250  # noqa: F401
        rcpy.cape = rcpy.ScriptedCape()
        yield rcpy
    finally:
        sys.path.remove(str(FAKE_RCPY))
        for name in [n for n in sys.modules if n == "rcpy" or n.startswith("rcpy.")]:
            del sys.modules[name]


def make_sim_cape(rcpy, robot, wiring: BoardWiring = BoardWiring()):
    """A cape whose channels are the simulated robot's wheels as `wiring` says they are wired."""

    class SimCape(rcpy.ScriptedCape):
        def __init__(self) -> None:
            super().__init__()
            self.hang = threading.Event()    # set: IMU reads block (a DMP that stopped interrupting)
            self.released = threading.Event()

        def set_duty(self, channel, duty):
            super().set_duty(channel, duty)
            left, right = robot.duty
            if channel == wiring.left_motor_channel:
                left = wiring.left_motor_polarity * duty
            if channel == wiring.right_motor_channel:
                right = wiring.right_motor_polarity * duty
            robot.set_duty(left, right)

        def encoder_count(self, channel):
            left, right = robot.encoder_ticks
            if channel == wiring.left_encoder_channel:
                return wiring.left_encoder_polarity * left
            if channel == wiring.right_encoder_channel:
                return wiring.right_encoder_polarity * right
            return 0

        def imu_read(self):
            if self.hang.is_set():
                self.released.wait()
            self.imu_reads += 1
            imu = robot.imu_sample()
            gx, gy, gz = imu.gyro_radps
            roll, pitch, yaw = imu.tb_angles_rad
            p = wiring.imu_yaw_polarity
            return {"accel": imu.accel_mps2, "gyro": (math.degrees(gx), math.degrees(gy), math.degrees(p * gz)),
                    "mag": imu.mag_ut, "head": 0.0, "quat": (1.0, 0.0, 0.0, 0.0), "tb": (roll, pitch, p * yaw),
                    "temp": imu.temp_c}

    return SimCape()
