"""The simulated robot's board: the `mbot.robot.board.Board` the firmware loop drives, in-process."""

from __future__ import annotations

from mbot.robot.board import BoardReading
from mbot.robot.sim.robot import SimRobot


class SimBoard:
    """Reads the simulated robot's encoders and IMU and sets its motor duty cycles.

    The board does not advance the physics: whoever hosts the robot steps it (`SimRobotNode`, or a test
    calling `robot.step`). Readings are stamped with the robot's clock.
    """

    def __init__(self, robot: SimRobot) -> None:
        self.robot = robot

    def read(self) -> BoardReading:
        robot = self.robot
        left, right = robot.encoder_ticks
        imu = robot.imu_sample()
        return BoardReading(utime=robot.time_us, left_ticks=left, right_ticks=right, gyro_radps=imu.gyro_radps,
                            accel_mps2=imu.accel_mps2, mag=imu.mag_ut, tb_angles_rad=imu.tb_angles_rad,
                            temp_c=imu.temp_c)

    def set_duty(self, left: float, right: float) -> None:
        self.robot.set_duty(left, right)
