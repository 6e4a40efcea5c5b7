"""The MBot control board (RP2040) emulated from its protocol's description (docs/HARDWARE.md): it speaks the
board's framed serial protocol on a byte port (a pty) and does the board's work on the simulated robot's
motors and sensors: wheel control, its own differential-drive odometry, the time offset from timesync, the
comms watchdog. Faults (garbage, lost bytes, a corrupt frame, silence, a reboot) can be injected."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from mbot.robot.bridge import protocol as p
from mbot.robot.firmware.board_server import BytePort
from mbot.robot.firmware.calibration import PICO_WIRING, BoardWiring, MotorCalibration
from mbot.robot.firmware.controllers import DEFAULT_CONTROLLER, make_controller
from mbot.robot.firmware.controllers.base import robot_velocity
from mbot.geometry import wrap_angle
from mbot.robot.board import safe_duty
from mbot.robot.params import RobotParams
from mbot.runtime import Node, Timer
from mbot.robot.sim.robot import SimRobot


@dataclass(frozen=True)
class PicoBoardParams:
    """`loop_hz`: the board's main loop (sense, control, send: 25 Hz on the real board); `poll_hz`: how
    often incoming frames are handled (the real board's second core does it as bytes arrive);
    `comms_timeout_s`: no timesync for this long and the board stops its motors and sends nothing, until
    the next timesync; `idle_speed_mps`: with a zero velocity command, wheels slower than this are switched
    off; `wiring`: slot and sign of each wheel's motor and encoder; `robot`: geometry."""

    loop_hz: float = 25.0
    poll_hz: float = 200.0
    comms_timeout_s: float = 1.0
    idle_speed_mps: float = 0.02
    wiring: BoardWiring = PICO_WIRING
    robot: RobotParams = field(default_factory=RobotParams)


@dataclass
class PicoBoardStats:
    frames_in: dict[int, int] = field(default_factory=dict)   # per topic id, including unknown ones
    unknown_topics: int = 0
    bad_payloads: int = 0
    frames_out: int = 0
    reboots: int = 0


class PicoBoardNode(Node):
    """Serves the emulated board on `port`; the robot's physics is stepped by someone else (SimRobotNode)."""

    name = "pico_board"

    def __init__(self, robot: SimRobot, port: BytePort, motors: MotorCalibration = MotorCalibration(),
                 params: PicoBoardParams = PicoBoardParams()) -> None:
        super().__init__()
        self.robot = robot
        self.port = port
        self.params = params
        self.controller = make_controller(DEFAULT_CONTROLLER, motors, params.robot)
        self.stats = PicoBoardStats()
        self._garbage = bytearray()
        self._drop_bytes = 0
        self._corrupt_next = False
        self._silent_until_us = -1
        self._boot(0)

    def timers(self) -> Iterable[Timer]:
        return (Timer(1.0 / self.params.poll_hz, self.poll), Timer(1.0 / self.params.loop_hz, self.loop))

    def start(self) -> None:
        self._boot(self.now_us())

    def stop(self) -> None:
        self.robot.set_duty(0.0, 0.0)

    # ---- faults ------------------------------------------------------------------------------------------
    def inject_garbage(self, data: bytes) -> None:
        """Send these bytes before the next frame."""
        self._garbage += data

    def drop_bytes(self, count: int) -> None:
        """Lose the next `count` bytes the board sends."""
        self._drop_bytes += count

    def corrupt_next_frame(self) -> None:
        """Flip a bit in the next frame's payload (its checksum then fails)."""
        self._corrupt_next = True

    def go_silent(self, seconds: float) -> None:
        """Send nothing for a while (a stalled board or a loose cable); commands are still obeyed."""
        self._silent_until_us = self.now_us() + round(seconds * 1e6)

    def reboot(self, boot_s: float = 0.0) -> None:
        """Power-cycle: clock, encoders and odometry restart from zero; motors stop; nothing is sent for
        `boot_s` (the real board takes seconds to boot and enumerate on USB), nor until the next timesync."""
        self.stats.reboots += 1
        self._boot(self.now_us() + round(boot_s * 1e6))

    # ---- the board ---------------------------------------------------------------------------------------
    @property
    def comms_ok(self) -> bool:
        return self._comms_ok

    @property
    def odometry(self) -> tuple[float, float, float]:
        return self._odom

    def board_utime(self) -> int:
        """The board's time on the Pi's clock (its time since boot plus the last timesync's offset)."""
        return self.now_us() - self._boot_us + self._offset_us

    def poll(self) -> None:
        if self.now_us() < self._boot_us:
            self.port.read()    # still booting: bytes sent now are lost
            return
        for topic, payload in self._decoder.feed(self.port.read()):
            self.stats.frames_in[topic] = self.stats.frames_in.get(topic, 0) + 1
            if topic not in p.LAYOUTS:
                self.stats.unknown_topics += 1
                continue
            try:
                self._handle(topic, p.decode(topic, payload))
            except p.ProtocolError:
                self.stats.bad_payloads += 1

    def loop(self) -> None:
        pico_us = self.now_us() - self._boot_us
        if pico_us < 0:
            return              # still booting
        utime = pico_us + self._offset_us
        left_fwd, right_fwd = self.robot.encoder_ticks
        w = self.params.wiring
        raw = [0, 0, 0]
        raw[w.left_encoder_channel] = w.left_encoder_polarity * left_fwd + self._tick_offsets[w.left_encoder_channel]
        raw[w.right_encoder_channel] = (w.right_encoder_polarity * right_fwd
                                        + self._tick_offsets[w.right_encoder_channel])
        delta = [raw[i] - self._last_raw[i] for i in range(3)]
        dt_us = pico_us - self._last_pico_us if self._last_pico_us is not None else 0
        self._last_raw, self._last_pico_us = raw, pico_us
        dt_s = 1.0 / self.params.loop_hz
        meters_per_tick = self.params.robot.meters_per_tick
        left_mps = w.left_encoder_polarity * delta[w.left_encoder_channel] * meters_per_tick / dt_s
        right_mps = w.right_encoder_polarity * delta[w.right_encoder_channel] * meters_per_tick / dt_s
        v, omega = robot_velocity(left_mps, right_mps, self.params.robot.wheel_base_m)
        x, y, theta = self._odom
        self._odom = (x + v * math.cos(theta) * dt_s, y + v * math.sin(theta) * dt_s, wrap_angle(theta + omega * dt_s))
        if pico_us - self._last_sync_us > self.params.comms_timeout_s * 1e6:
            if self._comms_ok:
                self.log.warning("no timesync for %.1f s: motors stopped", self.params.comms_timeout_s)
            self._comms_ok = False
            self._set_duty(0.0, 0.0)
            return
        if not self._comms_ok:
            return
        self._set_duty(*self._control(left_mps, right_mps, dt_s))
        radius = self.params.robot.wheel_diameter_m / 2
        motor_vel = self._to_slots(left_mps / radius, right_mps / radius, motor=False)
        imu = self.robot.imu_sample()
        yaw = imu.tb_angles_rad[2]
        frames = [
            p.encode(p.ENCODERS, p.Encoders(utime, tuple(raw), tuple(delta), dt_us)),
            p.encode(p.ODOMETRY, p.Pose2D(utime, *self._odom)),
            p.encode(p.IMU, p.Imu(utime, imu.gyro_radps, imu.accel_mps2, imu.mag_ut, imu.tb_angles_rad,
                                  (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)), imu.temp_c)),
            p.encode(p.VEL, p.Twist2D(utime, v, 0.0, omega)),
            p.encode(p.MOTOR_VEL, p.MotorVel(utime, motor_vel)),
            p.encode(p.MOTOR_PWM, p.MotorPwm(utime, self._to_slots(*self.robot.duty, motor=True))),
        ]
        for frame in frames:
            self._send(frame)

    def _boot(self, now_us: int) -> None:
        self._boot_us = now_us
        self._offset_us = 0
        self._last_sync_us = -10**15
        self._comms_ok = False
        self._decoder = p.FrameDecoder()
        self._mode = "pwm"
        self._command: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._odom = (0.0, 0.0, 0.0)
        w = self.params.wiring
        left_fwd, right_fwd = self.robot.encoder_ticks
        self._tick_offsets = [0, 0, 0]
        self._tick_offsets[w.left_encoder_channel] = -w.left_encoder_polarity * left_fwd
        self._tick_offsets[w.right_encoder_channel] = -w.right_encoder_polarity * right_fwd
        self._last_raw = [0, 0, 0]
        self._last_pico_us: int | None = None
        self.controller.reset()
        self.robot.set_duty(0.0, 0.0)

    def _handle(self, topic: int, msg) -> None:
        pico_us = self.now_us() - self._boot_us
        if topic == p.TIMESYNC:
            self._offset_us = msg.utime - pico_us
            self._last_sync_us = pico_us
            self._comms_ok = True
        elif topic == p.ODOMETRY_RESET:
            self._odom = (msg.x, msg.y, wrap_angle(msg.theta))
        elif topic == p.ENCODERS_RESET:
            current = [self._last_raw[i] - self._tick_offsets[i] for i in range(3)]
            self._tick_offsets = [msg.ticks[i] - current[i] for i in range(3)]
            self._last_raw = list(msg.ticks)
        elif topic == p.VEL_CMD:
            self._mode, self._command = "body", (msg.vx, msg.wz, 0.0)
        elif topic == p.MOTOR_VEL_CMD:
            self._mode, self._command = "wheels", msg.velocity
        elif topic == p.MOTOR_PWM_CMD:
            self._mode, self._command = "pwm", msg.pwm
        # the board's own outputs (ODOMETRY, IMU, ...) sent to it are ignored, as the real board does

    def _control(self, left_mps: float, right_mps: float, dt_s: float) -> tuple[float, float]:
        """Forward-positive (left, right) duties for the current command."""
        if self._mode == "pwm":
            return self._from_slots(self._command, motor=True)
        if self._mode == "wheels":
            radius = self.params.robot.wheel_diameter_m / 2
            left_radps, right_radps = self._from_slots(self._command, motor=False)
            v, omega = robot_velocity(left_radps * radius, right_radps * radius, self.params.robot.wheel_base_m)
        else:
            v, omega = self._command[0], self._command[1]
        idle = self.params.idle_speed_mps
        if v == 0.0 and omega == 0.0 and abs(left_mps) < idle and abs(right_mps) < idle:
            self.controller.reset()
            return 0.0, 0.0
        return self.controller.update(v, omega, left_mps, right_mps, dt_s)

    def _set_duty(self, left: float, right: float) -> None:
        self.robot.set_duty(safe_duty(left), safe_duty(right))

    def _to_slots(self, left: float, right: float, motor: bool) -> tuple[float, float, float]:
        """Forward-positive per-wheel values in the board's slots and signs (motor or encoder wiring)."""
        w = self.params.wiring
        slots = [0.0, 0.0, 0.0]
        if motor:
            slots[w.left_motor_channel] = w.left_motor_polarity * left
            slots[w.right_motor_channel] = w.right_motor_polarity * right
        else:
            slots[w.left_encoder_channel] = w.left_encoder_polarity * left
            slots[w.right_encoder_channel] = w.right_encoder_polarity * right
        return (slots[0], slots[1], slots[2])

    def _from_slots(self, slots, motor: bool) -> tuple[float, float]:
        w = self.params.wiring
        if motor:
            return (w.left_motor_polarity * slots[w.left_motor_channel],
                    w.right_motor_polarity * slots[w.right_motor_channel])
        return (w.left_encoder_polarity * slots[w.left_encoder_channel],
                w.right_encoder_polarity * slots[w.right_encoder_channel])

    def _send(self, frame: bytes) -> None:
        if self.now_us() < self._silent_until_us:
            return
        if self._corrupt_next:
            self._corrupt_next = False
            frame = frame[:p.HEADER_BYTES] + bytes((frame[p.HEADER_BYTES] ^ 0x10,)) + frame[p.HEADER_BYTES + 1:]
        data = bytes(self._garbage) + frame
        self._garbage.clear()
        if self._drop_bytes:
            cut = min(self._drop_bytes, len(data))
            self._drop_bytes -= cut
            data = data[:len(data) // 2] + data[len(data) // 2 + cut:]   # lost from the middle of the frame
        self.stats.frames_out += 1
        self.port.write(data)
