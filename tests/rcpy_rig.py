"""The fake `rcpy` package (tests/fake_rcpy) imported, and a cape backed by a simulated robot, so the
BeagleBone backend runs the firmware loop against the same physics as the simulated board."""

from __future__ import annotations

import importlib.util
import math
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

from mbot.robot.firmware.calibration import BoardWiring

FAKE_RCPY = Path(__file__).parent / "fake_rcpy"


@contextmanager
def fake_rcpy():
    """Import the fake rcpy (fresh: a new cape) for the duration, loaded from its folder by path rather than
    through sys.path; sys.modules as it was afterwards."""
    package = FAKE_RCPY / "rcpy"
    spec = importlib.util.spec_from_file_location("rcpy", package / "__init__.py",
                                                  submodule_search_locations=[str(package)])
    rcpy = importlib.util.module_from_spec(spec)
    sys.modules["rcpy"] = rcpy
    try:
        spec.loader.exec_module(rcpy)
        for name in ("encoder", "motor", "mpu9250"):   # found through the package's own path
            importlib.import_module(f"rcpy.{name}")
        rcpy.cape = rcpy.ScriptedCape()
        yield rcpy
    finally:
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
