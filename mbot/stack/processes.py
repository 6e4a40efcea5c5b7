"""The stack's processes described once: each one's name, `mbot` subcommand, what it gives the others and what
it needs, and its command line built from typed options. `mbot launch` and `mbot fault-drill` start these as OS
processes; the runners on the simulated bus build the same processes' nodes (`mbot.stack.nodes`)."""

from __future__ import annotations

import sys
from collections.abc import Iterable
from dataclasses import dataclass, field, replace


@dataclass(frozen=True)
class Part:
    """What one process of the stack is: its `mbot` subcommand, what it gives the others, what it needs."""

    command: str
    gives: tuple[str, ...] = ()
    needs: tuple[str, ...] = ()


# Every process of the stack by name (the prefix of its output lines, what `--without` and `--pause` take), in
# start order. Gives and needs name what is given, not who gives it: either board process gives odometry, and
# so does another program under `mbot launch --profile external`; the real robot's ports give a board and a
# lidar device, and `mbot sim` gives them on pseudo-terminals.
PARTS: dict[str, Part] = {
    "sim": Part("sim", gives=("board", "lidar device"), needs=("world",)),
    "firmware": Part("firmware", gives=("odometry", "wheels"), needs=("board",)),
    "bridge": Part("bridge", gives=("odometry", "wheels"), needs=("board",)),
    "lidar": Part("lidar", gives=("scans",), needs=("lidar device",)),
    "slam": Part("slam", gives=("pose", "map"), needs=("odometry", "scans")),
    "planner": Part("planner", gives=("paths",), needs=("pose", "map")),
    "motion": Part("motion", gives=("path following",), needs=("odometry", "wheels")),
    "explore": Part("explore", needs=("pose", "map", "path following")),
    "localize": Part("localize", needs=("pose", "map", "scans", "odometry", "wheels")),
    "botgui": Part("botgui"),
}
BOARDS = ("serial", "beaglebone", "pico")
DEFAULT_BOARD_PORTS = {"serial": "/dev/ttyS1", "pico": "/dev/ttyACM0"}
# What the world outside the stack gives under each profile of `mbot launch`.
PROFILE_INPUTS = {"sim": ("world",), "robot": ("board", "lidar device"), "external": ("odometry", "wheels", "scans")}
EXTERNAL_LEAVES_OUT = ("sim", "firmware", "bridge", "lidar")   # the other program is robot, board and lidar


def unmet_needs(names: Iterable[str], inputs: Iterable[str] = ()) -> dict[str, tuple[str, ...]]:
    """What each process of `names` needs that no process of `names` gives and `inputs` do not: by name."""
    names = list(names)
    given = set(inputs).union(*(PARTS[n].gives for n in names))
    unmet = {n: tuple(need for need in PARTS[n].needs if need not in given) for n in names}
    return {n: needs for n, needs in unmet.items() if needs}


def unmet_text(unmet: dict[str, tuple[str, ...]]) -> str:
    """`unmet_needs`'s answer in one line: "explore needs pose, map; motion needs odometry"."""
    return "; ".join(f"{name} needs {', '.join(needs)}" for name, needs in unmet.items())


def _flag(flag: str, value: object) -> tuple[str, ...]:
    """`flag value` when the value is set (None: the command's own default)."""
    return () if value is None else (flag, str(value))


@dataclass(frozen=True)
class LcmOptions:
    """The options of every LCM process (`mbot.cli.add_lcm_arguments`); None and "": the command's defaults."""

    url: str | None = None
    channel_prefix: str = ""

    def args(self) -> tuple[str, ...]:
        return (*_flag("--lcm-url", self.url), *_flag("--channel-prefix", self.channel_prefix or None))


@dataclass(frozen=True)
class Process:
    """One process to start: `name` and `command`, the `mbot` subcommand with its arguments."""

    name: str
    command: tuple[str, ...]

    def argv(self, lcm: LcmOptions) -> list[str]:
        """Its OS command line: this Python's `mbot`, the command, then the LCM options."""
        return [sys.executable, "-m", "mbot.cli", *self.command, *lcm.args()]


@dataclass(frozen=True)
class WorldOptions:
    """The simulated world: built-in `name` (`mbot.robot.sim.worlds`) or the world of `map` (a map file), and `seed`."""

    name: str
    seed: int
    map: str | None = None

    def args(self) -> tuple[str, ...]:
        return (*(("--map", self.map) if self.map else ("--world", self.name)), "--seed", str(self.seed))


@dataclass(frozen=True)
class SlamOptions:
    """What the stack's runners choose of SLAM, for `mbot slam`'s command line and for its node on the simulated
    bus (`mbot.stack.nodes.slam_node_params`). None: `mbot slam`'s default."""

    method: str | None = None             # pf or graph (`slam.slam.METHODS`)
    particles: int | None = None          # a fixed particle count; None: adaptive
    max_range_m: float | None = None      # the lidar's maximum range
    localize_on: str | None = None        # localization only, on this map file ...
    global_start: bool = False            # ... from an unknown start
    autosave: str | None = None           # save map and pose to PREFIX.map and PREFIX.pose now and then
    autosave_period_s: float | None = None
    resume: str | None = None             # start from the state saved with autosave PREFIX
    seed: int | None = None

    def args(self) -> tuple[str, ...]:
        return (*_flag("--method", self.method), *_flag("--particles", self.particles),
                *_flag("--max-range-m", self.max_range_m), *_flag("--map", self.localize_on),
                *(("--global",) if self.global_start else ()), *_flag("--autosave", self.autosave),
                *_flag("--autosave-period", self.autosave_period_s), *_flag("--resume", self.resume),
                *_flag("--seed", self.seed))


@dataclass(frozen=True)
class PlannerOptions:
    """What the runners choose of the planner (`mbot planner`); None: its default."""

    robot_radius_m: float | None = None

    def args(self) -> tuple[str, ...]:
        return _flag("--robot-radius", self.robot_radius_m)


@dataclass(frozen=True)
class ExploreOptions:
    """What the runners choose of exploration (`mbot explore`); None: its default."""

    strategy: str | None = None           # a `explore.targets.Strategy` value

    def args(self) -> tuple[str, ...]:
        return _flag("--strategy", self.strategy)


@dataclass(frozen=True)
class StackOptions:
    """The live stack `mbot launch` starts: the `profile` (sim: `mbot sim` is the robot; robot: a real one on
    `board_port` and `lidar_port`; external: another program gives odometry and scans), the board's kind, the
    lidar's maximum range (SLAM's and the viewer's), localization on `localize_on` instead of exploration,
    and the processes `left_out`. None: the processes' own defaults."""

    world: WorldOptions | None = None     # sim profile
    profile: str = "sim"
    board: str = "serial"
    board_port: str | None = None         # robot profile; None: DEFAULT_BOARD_PORTS[board]
    lidar_port: str | None = None         # robot profile
    calibration: str | None = None
    max_range_m: float | None = None
    localize_on: str | None = None
    slam: SlamOptions = SlamOptions()
    planner: PlannerOptions = PlannerOptions()
    explore: ExploreOptions = ExploreOptions()
    left_out: frozenset[str] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        unknown = set(self.left_out) - set(PARTS)
        if unknown or self.profile not in PROFILE_INPUTS or self.board not in BOARDS:
            raise ValueError(f"no such process, profile or board: {sorted(unknown)}, {self.profile}, {self.board}")
        if (self.profile == "sim") != (self.world is not None):
            raise ValueError("the sim profile, and only it, simulates a world")

    def slam_options(self) -> SlamOptions:
        """SLAM's options with the stack's lidar range and, to localize, the map and an unknown start."""
        slam = replace(self.slam, max_range_m=self.max_range_m or self.slam.max_range_m)
        return replace(slam, localize_on=self.localize_on, global_start=True) if self.localize_on else slam

    def names(self) -> tuple[str, ...]:
        """The processes this stack runs, in start order."""
        wanted = {"bridge" if self.board == "pico" else "firmware", "lidar", "slam", "planner", "motion",
                  "localize" if self.localize_on else "explore", "botgui"}
        if self.profile == "sim":
            wanted.add("sim")
        if self.profile == "external":
            wanted -= set(EXTERNAL_LEAVES_OUT)
        return tuple(name for name in PARTS if name in wanted - self.left_out)

    def inputs(self) -> tuple[str, ...]:
        return PROFILE_INPUTS[self.profile]


def simulator(options: StackOptions, ports_file: str) -> Process:
    """`mbot sim` of the sim profile, announcing its board's and lidar's pseudo-terminals in `ports_file`."""
    assert options.world is not None
    return Process("sim", ("sim", *options.world.args(), "--board", options.board, "--ports-file", ports_file))


def slam_process(options: SlamOptions) -> Process:
    """`mbot slam` with `options`."""
    return Process("slam", ("slam", *options.args()))


def live_stack(options: StackOptions, ports: dict[str, str] | None) -> list[Process]:
    """The processes after the simulator, in start order; `ports`: the simulator's (sim profile only)."""
    if options.profile == "sim":
        assert ports is not None
        board_port, lidar_port = ports["board"], ports["lidar"]
    else:
        board_port = options.board_port or DEFAULT_BOARD_PORTS.get(options.board)
        lidar_port = options.lidar_port
    calibration = _flag("--calibration", options.calibration)
    range_m = _flag("--max-range-m", options.max_range_m)
    commands = {
        "firmware": ("firmware", "--board", "beaglebone", *calibration) if options.board == "beaglebone"
        else ("firmware", *_flag("--port", board_port), *calibration),
        "bridge": ("bridge", *_flag("--port", board_port), *calibration),
        "lidar": ("lidar", *_flag("--port", lidar_port)),
        "slam": slam_process(options.slam_options()).command,
        "planner": ("planner", *options.planner.args()),
        "motion": ("motion",),
        "explore": ("explore", *options.explore.args()),
        "localize": ("localize",),
        "botgui": ("botgui", *range_m),
    }
    return [Process(name, commands[name]) for name in options.names() if name != "sim"]


def launch_process(options: StackOptions) -> Process:
    """`mbot launch` starting the stack of `options`."""
    if (replace(options.slam, method=None), options.planner, options.explore) \
            != (SlamOptions(), PlannerOptions(), ExploreOptions()):
        raise ValueError("mbot launch takes no options of SLAM but its method, none of the planner or exploration")
    o = options
    world = o.world.args() if o.world else ()
    return Process("launch", ("launch", "--profile", o.profile, *world, "--board", o.board,
                              *_flag("--board-port", o.board_port), *_flag("--lidar-port", o.lidar_port),
                              *_flag("--calibration", o.calibration), *_flag("--max-range-m", o.max_range_m),
                              *_flag("--localize", o.localize_on),
                              *_flag("--method", o.slam.method),
                              *(arg for name in sorted(o.left_out) for arg in ("--without", name))))
