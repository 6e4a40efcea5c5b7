"""The bridge as a node: the MBot control board's frames onto this stack's LCM channels, motor commands and
time sync back to the board, with a command watchdog and continuity across board resets."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from lcmtypes import mbot_motor_command_t, odometry_t, reset_odometry_t
from mbot import channels
from mbot.robot.bridge import protocol as p
from mbot.robot.firmware.board_server import BytePort
from mbot.robot.firmware.calibration import PICO_WIRING, BoardWiring, MotorCalibration
from mbot.robot.firmware.controllers.base import wheel_speeds
from mbot.robot.firmware.node import limit_command
from mbot.geometry import Pose, compose, inverse, wrap_angle
from mbot.robot.board import safe_duty
from mbot.messages import encoders_to_msg, imu_values_to_msg, motor_command_from_msg, pose_to_msg
from mbot.robot.params import RobotParams
from mbot.runtime import Node, Subscription, Timer

DRIVE_MODES = ("body", "wheels", "pwm")
STALE_RUN_FRAMES = 25   # a second of the board's frames on one topic, all older than the last: a clock step


@dataclass(frozen=True)
class BridgeParams:
    """`drive`: how motor commands reach the board: body (robot velocity, the board's own wheel control),
    wheels (each wheel's rad/s, the board's wheel control) or pwm (duty from the calibration's motor lines,
    open loop); `poll_period_s`: how often the port is read; `command_period_s`: commands are re-sent at
    this period (a lost frame is repaired by the next); `timesync_period_s`: the board stops its motors
    after 1 s without a timesync; `command_timeout_s`: the watchdog: no MBOT_MOTOR_COMMAND for this long
    and the board is told to stop; `answer_timeout_s`: no frame from the board for this long is a silent
    board (logged once); `max_plausible_speed_mps`: an odometry or encoder jump implying a faster robot (twice
    the MBot's top speed) is a corruption when it is one frame's, a board reset when the next frame follows
    on from it, and values restarted near zero after a silence are a reboot: the published values carry on
    from where they were; `command_limit_*`: commands are
    clamped to these; `wiring`: the board's slots and signs of each wheel."""

    drive: str = "body"
    poll_period_s: float = 0.005
    command_period_s: float = 0.04
    timesync_period_s: float = 0.25
    command_timeout_s: float = 0.5
    answer_timeout_s: float = 0.5
    max_plausible_speed_mps: float = 2.0
    command_limit_mps: float = 1.2
    command_limit_radps: float = 2 * math.pi
    wiring: BoardWiring = PICO_WIRING
    robot: RobotParams = field(default_factory=RobotParams)

    def __post_init__(self) -> None:
        if self.drive not in DRIVE_MODES:
            raise ValueError(f"drive '{self.drive}' is none of {', '.join(DRIVE_MODES)}")


@dataclass
class BridgeStats:
    frames: dict[str, int] = field(default_factory=dict)   # good frames per topic name
    unknown_topics: int = 0      # frames with a topic id the bridge does not know
    bad_payloads: int = 0        # known topic, wrong length or non-finite numbers
    stale_frames: int = 0        # a utime not after the last one of its topic
    implausible_frames: int = 0  # a lone jump or an impossible reading: a corruption the checksum missed
    odometry_rebases: int = 0    # odometry jumps (a board reset): the published odometry carried on
    encoder_rebases: int = 0     # encoder jumps (a board reset): the published ticks carried on
    board_losses: int = 0        # times the board went silent
    commands: int = 0
    commands_clamped: int = 0
    watchdog_stops: int = 0


class BridgeNode(Node):
    """Publishes ODOMETRY, MBOT_ENCODERS and MBOT_IMU from the board's frames (utimes on the Pi's clock: the
    board stamps them after our timesync); subscribes MBOT_MOTOR_COMMAND (sent to the board) and
    RESET_ODOMETRY (applied here, as a change of the board odometry's frame, so frames already on the wire
    cannot undo it). Published odometry starts at (0, 0, 0) (SPEC section 3) however long the board has run."""

    name = "bridge"

    def __init__(self, link: BytePort, params: BridgeParams = BridgeParams(),
                 motors: MotorCalibration = MotorCalibration()) -> None:
        super().__init__()
        self.link = link
        self.params = params
        self.motors = motors
        self.decoder = p.FrameDecoder()
        self.stats = BridgeStats()
        self.board_velocity: tuple[float, float] = (0.0, 0.0)   # the board's (forward m/s, turn rad/s)
        self._command: tuple[float, float] | None = None
        self._command_us = 0
        self._driving = False
        self._last_frame_us: int | None = None
        self._silent = False
        self._last_utime: dict[int, int] = {}
        self._stale_runs: dict[int, int] = {}
        self._anchor: Pose | None = None      # published odometry = anchor (+) board odometry
        self._board_pose: Pose | None = None
        self._published_pose: Pose | None = None
        self._ticks: tuple[int, tuple[int, int]] | None = None   # utime and board ticks (forward-positive)
        self._tick_offsets = (0, 0)                     # published ticks = board ticks + offsets
        self._suspects: dict[int, object] = {}          # per topic: a jumped frame, held until the next

    def subscriptions(self) -> Iterable[Subscription]:
        return (Subscription(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t, self.on_command),
                Subscription(channels.RESET_ODOMETRY, reset_odometry_t, self.on_reset))

    def timers(self) -> Iterable[Timer]:
        return (Timer(self.params.poll_period_s, self.poll), Timer(self.params.command_period_s, self.send_command),
                Timer(self.params.timesync_period_s, self.send_timesync))

    def start(self) -> None:
        self.send_timesync()
        self._last_frame_us = self.now_us()

    def stop(self) -> None:
        self._send_motion(0.0, 0.0)

    # ---- to the board ------------------------------------------------------------------------------------
    def on_command(self, msg: mbot_motor_command_t) -> None:
        v, w, clamped = limit_command(*motor_command_from_msg(msg), self.params.command_limit_mps,
                                      self.params.command_limit_radps)
        self.stats.commands_clamped += clamped
        self._command, self._command_us = (v, w), self.now_us()
        self.stats.commands += 1

    def on_reset(self, msg: reset_odometry_t) -> None:
        target = Pose(float(msg.x), float(msg.y), wrap_angle(float(msg.theta)))
        board = self._board_pose or Pose(0.0, 0.0, 0.0)
        self._anchor = compose(target, inverse(board))
        self._published_pose = target
        self.log.info("odometry reset to (%.3f, %.3f, %.3f)", target.x, target.y, target.theta)

    def send_timesync(self) -> None:
        self.link.write(p.encode(p.TIMESYNC, p.Timestamp(self.now_us())))

    def send_command(self) -> None:
        """The current command, or a stop once it is older than the watchdog's timeout."""
        stale = self.now_us() - self._command_us > self.params.command_timeout_s * 1e6
        if self._command is None or stale:
            if self._driving:
                self.stats.watchdog_stops += 1
                self.log.warning("no motor command for %.1f s: board told to stop", self.params.command_timeout_s)
            self._command, self._driving = None, False
            self._send_motion(0.0, 0.0)
            return
        self._driving = self._command != (0.0, 0.0)
        self._send_motion(*self._command)

    def _send_motion(self, v: float, w: float) -> None:
        utime, params, wiring = self.now_us(), self.params, self.params.wiring
        left, right = wheel_speeds(v, w, params.robot.wheel_base_m)
        if params.drive == "body":
            frame = p.encode(p.VEL_CMD, p.Twist2D(utime, v, 0.0, w))
        elif params.drive == "wheels":
            radius = params.robot.wheel_diameter_m / 2
            slots = _slots(wiring.left_encoder_channel, wiring.left_encoder_polarity * left / radius,
                           wiring.right_encoder_channel, wiring.right_encoder_polarity * right / radius)
            frame = p.encode(p.MOTOR_VEL_CMD, p.MotorVel(utime, slots))
        else:
            duty_l = safe_duty(self.motors.left.duty_for(left))
            duty_r = safe_duty(self.motors.right.duty_for(right))
            slots = _slots(wiring.left_motor_channel, wiring.left_motor_polarity * duty_l,
                           wiring.right_motor_channel, wiring.right_motor_polarity * duty_r)
            frame = p.encode(p.MOTOR_PWM_CMD, p.MotorPwm(utime, slots))
        self.link.write(frame)

    # ---- from the board ----------------------------------------------------------------------------------
    def poll(self) -> None:
        now = self.now_us()
        frames = self.decoder.feed(self.link.read())
        for topic, payload in frames:
            self._handle_frame(topic, payload)
        if frames:
            self._last_frame_us = now
            if self._silent:
                self._silent = False
                self.log.info("board answers again")
        elif (not self._silent and self._last_frame_us is not None
              and now - self._last_frame_us > self.params.answer_timeout_s * 1e6):
            self._silent = True
            self.stats.board_losses += 1
            self.log.warning("no frame from the board for %.1f s (is it powered and plugged in?)",
                             self.params.answer_timeout_s)

    def _handle_frame(self, topic: int, payload: bytes) -> None:
        if topic not in p.LAYOUTS:
            self.stats.unknown_topics += 1
            self.warn_limited("unknown", "frame with unknown topic id %d ignored", topic)
            return
        try:
            msg = p.decode(topic, payload)
        except p.ProtocolError as err:
            self.stats.bad_payloads += 1
            self.warn_limited(f"bad{topic}", "bad frame dropped: %s", err)
            return
        last = self._last_utime.get(topic)
        if last is not None and msg.utime <= last:
            self.stats.stale_frames += 1
            self._stale_runs[topic] = self._stale_runs.get(topic, 0) + 1
            if self._stale_runs[topic] < STALE_RUN_FRAMES:
                return
            # A whole second of them: the Pi's clock stepped back (and the timesync with it); follow it
            self.log.warning("%s utimes went back %.1f s: following the new clock", p.TOPIC_NAMES[topic],
                             (last - msg.utime) / 1e6)
        self._stale_runs.pop(topic, None)
        if topic == p.ODOMETRY:
            accepted = self._on_odometry(msg)
        elif topic == p.ENCODERS:
            accepted = self._on_encoders(msg)
        elif topic == p.IMU:
            accepted = _imu_plausible(msg)
            if accepted:
                self.publish(channels.MBOT_IMU, imu_values_to_msg(msg.utime, msg.gyro, msg.accel, msg.mag,
                                                                  msg.angles_rpy, msg.temp))
        else:
            accepted = True
            if topic == p.VEL:
                self.board_velocity = (msg.vx, msg.wz)
            # MOTOR_VEL and MOTOR_PWM are checked and counted; no channel of SPEC carries them
        if not accepted:
            self.stats.implausible_frames += 1
            self.warn_limited(f"implausible{topic}", "implausible %s frame dropped", p.TOPIC_NAMES[topic])
            return
        self._last_utime[topic] = msg.utime
        name = p.TOPIC_NAMES[topic]
        self.stats.frames[name] = self.stats.frames.get(name, 0) + 1

    def _plausible_move(self, distance: float, dt_us: int, slack: float) -> bool:
        return distance <= self.params.max_plausible_speed_mps * max(dt_us, 0) / 1e6 + slack

    def _confirmed_jump(self, topic: int, plausible_from_suspect: bool, sample) -> bool:
        """A jump seen in two frames in a row, the second following on from the first, is a board reset (it
        returns True and forgets the suspect); a single odd frame is a corruption the checksum missed (kept
        as the suspect, dropped)."""
        if topic in self._suspects and plausible_from_suspect:
            del self._suspects[topic]
            return True
        self._suspects[topic] = sample
        return False

    def _restarted(self, gap_us: int, jump_m: float, from_origin_m: float) -> bool:
        """After a silence longer than the answer timeout (a reboot takes seconds), values nearer the
        board's power-up values than its last ones: the board restarted."""
        return (gap_us > self.params.answer_timeout_s * 1e6 and jump_m > from_origin_m + 0.01
                and self._plausible_move(from_origin_m, gap_us, 0.05))

    def _on_odometry(self, msg: p.Pose2D) -> bool:
        board = Pose(msg.x, msg.y, wrap_angle(msg.theta), msg.utime)
        previous, last = self._board_pose, self._published_pose or Pose(0.0, 0.0, 0.0)
        if previous is not None:
            gap_us, jump = board.utime - previous.utime, board.distance_to(previous)
            if self._restarted(gap_us, jump, math.hypot(board.x, board.y)):
                self._note_reset("odometry restarted after %.1f s of silence", gap_us / 1e6)
                self.stats.odometry_rebases += 1
                self._anchor = Pose(last.x, last.y, last.theta)   # the board's origin is where it was
            elif not self._plausible_move(jump, gap_us, 0.05):
                suspect = self._suspects.get(p.ODOMETRY)
                follows = suspect is not None and self._plausible_move(board.distance_to(suspect),
                                                                       board.utime - suspect.utime, 0.05)
                if not self._confirmed_jump(p.ODOMETRY, follows, board):
                    return False
                self._note_reset("odometry jumped %.2f m", jump)
                self.stats.odometry_rebases += 1
                self._anchor = compose(last, inverse(suspect))
        self._suspects.pop(p.ODOMETRY, None)
        self._board_pose = board
        if self._anchor is None:
            self._anchor = inverse(board)   # ODOMETRY starts at (0, 0, 0), whatever the board had counted
        pose = compose(self._anchor, board, utime=msg.utime)
        self._published_pose = pose
        self.publish(channels.ODOMETRY, pose_to_msg(pose, odometry_t, msg.utime))
        return True

    def _on_encoders(self, msg: p.Encoders) -> bool:
        w = self.params.wiring
        ticks = (w.left_encoder_polarity * msg.ticks[w.left_encoder_channel],
                 w.right_encoder_polarity * msg.ticks[w.right_encoder_channel])
        deltas = (w.left_encoder_polarity * msg.delta_ticks[w.left_encoder_channel],
                  w.right_encoder_polarity * msg.delta_ticks[w.right_encoder_channel])
        sample = (msg.utime, ticks)
        if self._ticks is not None:
            last_utime, last = self._ticks
            published = (last[0] + self._tick_offsets[0], last[1] + self._tick_offsets[1])
            mpt = self.params.robot.meters_per_tick
            jump_m = max(abs(ticks[0] - last[0]), abs(ticks[1] - last[1])) * mpt
            if self._restarted(msg.utime - last_utime, jump_m, max(abs(ticks[0]), abs(ticks[1])) * mpt):
                self._note_reset("encoders restarted after %.1f s of silence", (msg.utime - last_utime) / 1e6)
                self.stats.encoder_rebases += 1
                self._tick_offsets = published             # the board counts again from zero
            elif not self._plausible_ticks(self._ticks, sample):
                suspect = self._suspects.get(p.ENCODERS)
                follows = suspect is not None and self._plausible_ticks(suspect, sample)
                if not self._confirmed_jump(p.ENCODERS, follows, sample):
                    return False
                self._note_reset("encoders jumped to %s ticks", ticks)
                self.stats.encoder_rebases += 1
                since = (ticks[0] - suspect[1][0], ticks[1] - suspect[1][1])   # counting from the suspect
                self._tick_offsets = (published[0] + since[0] - ticks[0], published[1] + since[1] - ticks[1])
        self._suspects.pop(p.ENCODERS, None)
        self._ticks = sample
        self.publish(channels.MBOT_ENCODERS, encoders_to_msg(msg.utime, ticks[0] + self._tick_offsets[0],
                                                              ticks[1] + self._tick_offsets[1], *deltas))
        return True

    def _plausible_ticks(self, before: tuple[int, tuple[int, int]], after: tuple[int, tuple[int, int]]) -> bool:
        jump_m = max(abs(after[1][0] - before[1][0]), abs(after[1][1] - before[1][1])) * \
            self.params.robot.meters_per_tick
        return self._plausible_move(jump_m, after[0] - before[0], 0.01)

    def _note_reset(self, what: str, amount) -> None:
        self.log.warning("board reset? " + what + ": published values carry on from the last ones", amount)


def _imu_plausible(msg: p.Imu) -> bool:
    """Within the MPU's ranges (2000 deg/s, 16 g) and angles within a turn: a frame shifted by a lost byte
    that still passed its checksum seldom is."""
    return (all(abs(v) <= 35.0 for v in msg.gyro) and all(abs(v) <= 160.0 for v in msg.accel)
            and all(abs(v) <= 7.0 for v in msg.angles_rpy) and abs(msg.temp) <= 150.0)


def _slots(left_slot: int, left: float, right_slot: int, right: float) -> tuple[float, float, float]:
    slots = [0.0, 0.0, 0.0]
    slots[left_slot], slots[right_slot] = left, right
    return (slots[0], slots[1], slots[2])
