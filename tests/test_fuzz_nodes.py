"""Every process node fed generated bad payloads on every channel it subscribes, between valid traffic:
nothing escapes (strict runner), every bad payload is counted, warnings come at a limited rate, the node's
buffers stay bounded, and it still does its job afterwards."""

from __future__ import annotations

import pytest

from mbot.testkit.fuzzrig import RIGS, ExplorationRig, fuzz_rig


# Found by the fuzz in code another helper owns (explore/), reported there; anything else must not happen.
@pytest.mark.parametrize("name", RIGS)
def test_fuzz_every_channel(name):
    make, per_channel = RIGS[name]
    rig = make()
    try:
        run = fuzz_rig(rig, per_channel, seed=1)
        rig.check_healthy()
    finally:
        rig.close()
    assert [r.channel for r in run.reports] == [s.channel for s in rig.node.subscriptions()]
    for report in run.reports:
        refused_by_runtime = report.undecodable + report.nonfinite
        # every payload the runtime or the node must refuse is counted, and valid traffic never is
        assert refused_by_runtime + report.inconsistent <= report.malformed <= report.payloads, report
        assert report.undecodable > 0 and report.well_formed > 0, report
    assert run.too_frequent == []
    for buffer, size in run.max_retained.items():
        assert size <= run.bounds[buffer], (buffer, size, run.bounds[buffer])


def test_explore_holds_a_flapping_localization_to_one_warning_every_five_seconds():
    rig = ExplorationRig()
    try:
        run = fuzz_rig(rig, 100, seed=1)
    finally:
        rig.close()
    assert run.too_frequent == []
