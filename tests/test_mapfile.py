"""The occupancy grid's `.map` files, message conversion and PNG rendering."""

from __future__ import annotations

import matplotlib.image
import numpy as np
import pytest

from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import MapFileError, read_map, write_map
from mbot.maps.image import save_png
from mbot.messages import MessageError, grid_from_msg, grid_to_msg

SAMPLES = ["convex.map", "empty.map", "filled.map", "wide.map"]


def _random_grid(seed=0, width=37, height=23):
    rng = np.random.default_rng(seed)
    cells = rng.integers(-128, 128, size=(height, width)).astype(np.int8)
    return OccupancyGrid(cells, -1.2345678901, 3.25, 0.05)


@pytest.mark.parametrize("name", SAMPLES)
def test_reads_every_course_map_and_writes_it_back_identically(botlab, tmp_path, name):
    grid = read_map(botlab / name)
    header = (botlab / name).read_text().split("\n", 1)[0].split()
    assert (grid.width, grid.height) == (int(header[2]), int(header[3]))
    assert grid.origin_x_m == float(header[0]) and grid.meters_per_cell == float(header[4])
    out = tmp_path / name
    write_map(grid, out)
    assert read_map(out) == grid
    # the original tools' own layout: the same header text, and the same numbers line by line
    ours, theirs = out.read_text().splitlines(), (botlab / name).read_text().splitlines()
    assert ours[0] == theirs[0]
    assert [line.split() for line in ours] == [line.split() for line in theirs]


def test_course_map_contents(botlab):
    assert (read_map(botlab / "empty.map").cells == -127).all()
    assert (read_map(botlab / "filled.map").cells == 127).all()
    convex = read_map(botlab / "convex.map")
    assert convex.occupied().sum() > 100 and convex.free().sum() > 1000


def test_row_is_y_index(tmp_path):
    path = tmp_path / "tiny.map"
    path.write_text("-1 -2 3 2 0.5\n1 2 3 \n4 5 6 \n")
    grid = read_map(path)
    assert grid.cells[1, 2] == 6  # row 1 = y index 1, column 2
    assert grid.cell_of(-1 + 2 * 0.5 + 0.1, -2 + 0.5 + 0.1) == (2, 1)
    assert grid.cell_center(0, 0) == (-0.75, -1.75)


def test_random_grid_round_trip(tmp_path):
    grid = _random_grid()
    write_map(grid, tmp_path / "r.map")
    assert read_map(tmp_path / "r.map") == grid


@pytest.mark.parametrize("text, line, words", [
    ("", 1, "empty"),
    ("0 0 2 2\n", 1, "4 fields"),
    ("0 0 two 2 0.05\n", 1, "not 'float"),
    ("0 0 2 2 -0.05\n0 0\n0 0\n", 1, "positive"),
    ("0 0 2 2 0.05\n0 0\n", 3, "ends after 1 of 2 rows"),
    ("0 0 2 2 0.05\n0 0\n0\n", 3, "1 values, expected 2"),
    ("0 0 2 2 0.05\n0 x\n0 0\n", 2, "not an integer"),
    ("0 0 2 2 0.05\n0 300\n0 0\n", 2, "outside -128..127"),
    ("0 0 2 2 0.05\n0 0\n0 0\n7 7\n", 4, "unexpected content"),
    ("nan 0 2 2 0.05\n0 0\n0 0\n", 1, "not finite"),
    ("0 0 99999999 2 0.05\n", 1, "out of range"),
])
def test_corrupt_map_names_file_and_line(tmp_path, text, line, words):
    path = tmp_path / "bad.map"
    path.write_text(text)
    with pytest.raises(MapFileError) as info:
        read_map(path)
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: ") and words in message
    assert "\n" not in message


def test_truncated_course_map(botlab, tmp_path):
    text = (botlab / "convex.map").read_text()
    path = tmp_path / "cut.map"
    path.write_text(text[: len(text) // 2])
    with pytest.raises(MapFileError, match=r"cut.map:\d+: "):
        read_map(path)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(MapFileError, match="cannot read"):
        read_map(tmp_path / "absent.map")
    (tmp_path / "bin.map").write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(MapFileError, match="bin.map"):
        read_map(tmp_path / "bin.map")


def test_failed_write_keeps_the_previous_file(tmp_path):
    path = tmp_path / "keep.map"
    grid = _random_grid()
    write_map(grid, path)
    with pytest.raises(AttributeError):
        write_map(None, path)
    assert read_map(path) == grid


def test_message_round_trip():
    grid = _random_grid(seed=3)
    msg = grid_to_msg(grid, utime=42)
    back = grid_from_msg(type(msg).decode(msg.encode()))
    assert np.array_equal(back.cells, grid.cells)
    assert back.origin_x_m == pytest.approx(grid.origin_x_m, abs=1e-6) and back.meters_per_cell == pytest.approx(0.05)
    assert msg.num_cells == grid.width * grid.height and msg.utime == 42


def test_message_with_inconsistent_sizes_is_refused():
    msg = grid_to_msg(_random_grid(), 0)
    msg.width += 1
    with pytest.raises(MessageError, match="disagrees"):
        grid_from_msg(msg)
    msg.width -= 1
    msg.meters_per_cell = 0.0
    with pytest.raises(MessageError, match="meters_per_cell"):
        grid_from_msg(msg)


def test_png_has_free_white_occupied_black_unknown_grey_and_y_up(tmp_path):
    cells = np.zeros((4, 3), np.int8)
    cells[0, 0] = -128   # bottom-left free
    cells[3, 2] = 127    # top-right occupied
    save_png(OccupancyGrid(cells, 0, 0, 0.1), tmp_path / "g.png", pixels_per_cell=2)
    image = matplotlib.image.imread(tmp_path / "g.png")
    assert image.shape[:2] == (8, 6)
    grey = image[..., 0]
    assert grey[-1, 0] == pytest.approx(1.0, abs=0.01)     # bottom-left pixel white
    assert grey[0, -1] == pytest.approx(0.0, abs=0.01)     # top-right pixel black
    assert grey[3, 3] == pytest.approx(0.5, abs=0.01)      # unknown mid-grey
