"""The import rule of docs/ARCHITECTURE.md: the SLAM, planning and exploration cores, and mbot's shared types,
map files, motion core and robot-side drivers and physics, import neither `lcm` nor `lcmtypes`, directly or
through another module; only the modules in RUNTIME_MODULES (nodes, commands and the runners that put nodes on
a bus) may."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from conftest import subprocess_env

REPO = Path(__file__).resolve().parents[1]
CORE_PACKAGES = ("slam", "planner", "explore", "mbot", "mbot.maps", "mbot.motion", "mbot.robot",
                 "mbot.robot.firmware", "mbot.robot.firmware.controllers", "mbot.robot.lidar", "mbot.robot.bridge",
                 "mbot.robot.sim")
RUNTIME_MODULES = {
    "slam.node", "slam.cli", "slam.replay",
    "planner.node", "planner.cli", "planner.astar_test",
    "explore.node", "explore.cli", "explore.mission", "explore.soak", "explore.localization_trial",
    "explore.localize", "explore.patrol",
    "mbot.messages", "mbot.motion.node", "mbot.motion.cli", "mbot.robot.timesync",
    "mbot.robot.firmware.node", "mbot.robot.firmware.cli", "mbot.robot.firmware.board_server",
    "mbot.robot.lidar.node", "mbot.robot.lidar.cli", "mbot.robot.bridge.node", "mbot.robot.bridge.cli",
    "mbot.robot.sim.nodes", "mbot.robot.sim.cli", "mbot.robot.sim.course_client", "mbot.robot.sim.pico_board",
    "mbot.robot.sim.rplidar_device",
}

# Core modules first, one by one: the first to pull in lcm or lcmtypes is the offender (none before it did).
PROBE = """
import importlib, json, sys
found = {}
for name in sys.argv[1:]:
    importlib.import_module(name)
    found[name] = sorted(m for m in ("lcm", "lcmtypes") if m in sys.modules)
    if found[name]:
        break
print(json.dumps(found))
"""


def modules(package: str) -> list[str]:
    folder = REPO.joinpath(*package.split("."))
    return sorted(f"{package}.{p.stem}" for p in folder.glob("*.py") if p.stem != "__init__")


def test_the_runtime_list_names_real_modules():
    every = {m for package in CORE_PACKAGES for m in modules(package)}
    assert RUNTIME_MODULES <= every


def test_no_core_module_imports_lcm_directly_or_indirectly():
    core = [m for package in CORE_PACKAGES for m in modules(package) if m not in RUNTIME_MODULES]
    assert len(core) > 80
    out = subprocess.run([sys.executable, "-c", PROBE, *core], capture_output=True, text=True, cwd=REPO,
                         env=subprocess_env(), check=True).stdout
    found = json.loads(out)
    offenders = {name: which for name, which in found.items() if which}
    assert offenders == {}, f"core modules importing LCM: {offenders}"
    assert list(found) == core          # every core module was imported


def test_the_probe_catches_a_module_that_imports_lcm():
    out = subprocess.run([sys.executable, "-c", PROBE, "planner.astar", "planner.node"], capture_output=True,
                         text=True, cwd=REPO, env=subprocess_env(), check=True).stdout
    assert json.loads(out) == {"planner.astar": [], "planner.node": ["lcm", "lcmtypes"]}
