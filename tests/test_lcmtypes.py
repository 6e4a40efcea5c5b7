"""The message types: SPEC fingerprints, generated code untouched, encode/decode round trips."""

from __future__ import annotations

import filecmp
import subprocess

import pytest

import lcmtypes
from conftest import REPO, tool

SPEC_FINGERPRINTS = {
    "timestamp_t": "4d0d41c1f105b12f",
    "pose_xyt_t": "1f317af1246276ac",
    "odometry_t": "1f317af1246276ac",
    "reset_odometry_t": "67ef3ce1a09f5795",
    "mbot_motor_command_t": "e817386df0c405a3",
    "mbot_encoder_t": "a8b04e85ffa9d1d1",
    "mbot_imu_t": "5d3f1ec742142382",
    "lidar_t": "89dc5b879a5056cf",
    "occupancy_grid_t": "d5447e494a66cc92",
    "particle_t": "acc8b8b271c80480",
    "particles_t": "e2a767ec6d2ab420",
    "robot_path_t": "efadf583af374079",
    "exploration_status_t": "8d980c012cd857c6",
    "message_received_t": "1eae5c6080a6edc7",
}


@pytest.mark.parametrize("name", sorted(SPEC_FINGERPRINTS))
def test_fingerprint_matches_spec(name):
    cls = getattr(lcmtypes, name)
    assert cls._get_packed_fingerprint().hex() == SPEC_FINGERPRINTS[name]


def test_exploration_status_constants():
    s = lcmtypes.exploration_status_t
    assert (s.STATE_INITIALIZING, s.STATE_EXPLORING_MAP, s.STATE_RETURNING_HOME,
            s.STATE_COMPLETED_EXPLORATION, s.STATE_FAILED_EXPLORATION, s.STATE_INCOMPLETE_EXPLORATION) == (0, 1, 2, 3, 4, 5)
    assert (s.STATUS_IN_PROGRESS, s.STATUS_COMPLETE, s.STATUS_FAILED) == (0, 1, 2)


def test_every_lcm_file_has_a_committed_binding():
    stems = {p.stem for p in (REPO / "lcmtypes").glob("*.lcm")}
    bindings = {p.stem for p in (REPO / "lcmtypes").glob("*_t.py")}
    assert stems == bindings
    assert set(SPEC_FINGERPRINTS) <= stems


def test_regenerating_gives_identical_python(tmp_path):
    sources = sorted(str(p) for p in (REPO / "lcmtypes").glob("*.lcm"))
    subprocess.run([tool("lcm-gen"), "-p", "--ppath", str(tmp_path), *sources], check=True)
    generated = sorted(p.name for p in (tmp_path / "lcmtypes").glob("*.py"))
    committed = sorted(p.name for p in (REPO / "lcmtypes").glob("*.py"))
    assert generated == committed
    match, mismatch, errors = filecmp.cmpfiles(tmp_path / "lcmtypes", REPO / "lcmtypes", generated, shallow=False)
    assert mismatch == [] and errors == []


def _sample(cls):
    """An instance with a distinctive value in every field."""
    msg = cls()
    for k, (name, typename, dims) in enumerate(zip(cls.__slots__, cls.__typenames__, cls.__dimensions__)):
        if dims is not None and isinstance(dims[0], str):
            count_field = dims[0]
            element = _scalar(typename, k) if typename in _SCALARS else _sample(_resolve(typename))
            items = [element] * 3
            setattr(msg, name, items)
            setattr(msg, count_field, 3)
        elif dims is not None:
            setattr(msg, name, [_scalar(typename, k + i) for i in range(dims[0])])
        elif typename in _SCALARS:
            if not (name.startswith("num_") or name.endswith("_length")):
                setattr(msg, name, _scalar(typename, k))
        else:
            setattr(msg, name, _sample(_resolve(typename)))
    return msg


_SCALARS = {"int8_t", "int16_t", "int32_t", "int64_t", "float", "double", "string", "boolean", "byte"}


def _scalar(typename, k):
    return {"float": 0.5 + k, "double": 0.25 + k, "string": f"CH{k}", "boolean": True}.get(typename, k + 1)


def _resolve(typename):
    return getattr(lcmtypes, typename.split(".")[-1])


@pytest.mark.parametrize("name", sorted(SPEC_FINGERPRINTS))
def test_encode_decode_round_trip(name):
    cls = getattr(lcmtypes, name)
    msg = _sample(cls)
    data = msg.encode()
    back = cls.decode(data)
    assert back.encode() == data
    for field in cls.__slots__:
        value = getattr(back, field)
        if isinstance(value, (int, float, str)):
            assert value == getattr(msg, field)


def test_decode_rejects_a_foreign_fingerprint():
    data = lcmtypes.pose_xyt_t().encode()
    with pytest.raises(ValueError):
        lcmtypes.mbot_motor_command_t.decode(data)
