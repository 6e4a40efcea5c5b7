"""`mbot --help` and `mbot COMMAND --help` load neither numba, matplotlib nor gtsam (they answer at once)."""

from __future__ import annotations

import json
import subprocess
import sys

from mbot.cli import COMMANDS

PROBE = """
import contextlib, io, json, sys
from mbot.cli import COMMANDS, main
heavy = ("numba", "matplotlib", "gtsam")
report = {}
for argv in [["--help"]] + [[name, "--help"] for name in COMMANDS]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        try:
            code = main(argv)
        except SystemExit as exit:
            code = exit.code
    report[" ".join(argv)] = [code, "usage" in out.getvalue(), [m for m in heavy if m in sys.modules]]
print(json.dumps(report))
"""


def test_help_of_every_command_loads_no_numba_matplotlib_or_gtsam():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120, check=True)
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(report) == {"--help"} | {f"{name} --help" for name in COMMANDS}
    for argv, (code, usage, heavy) in report.items():
        assert code == 0 and usage, argv
        assert heavy == [], f"mbot {argv} loaded {heavy}"


def test_a_command_still_runs_its_kernels_after_a_help_in_the_same_process():
    probe = ("import contextlib, io\nfrom mbot.cli import main\n"
             "with contextlib.redirect_stdout(io.StringIO()):\n"
             "    try: main(['astar-test', '--help'])\n    except SystemExit: pass\n"
             "import numpy as np\nfrom planner import _kernels\n"
             "print(_kernels.enter_costs(np.zeros((1, 1)), 0.1, 0.3, 1.0).size)\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300, check=True)
    assert done.stdout.split() == ["9"]
