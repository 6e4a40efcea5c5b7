"""ROS map_server maps (YAML + PGM): map_server's reading of every pixel value in each mode, against a
per-pixel reference written from its documentation; P5 and P2, 8- and 16-bit images (checked against
Pillow's reading); the image's top row as the map's top; round trips through `mbot map convert`; bad files
refused in one line with nothing written; the course's sample map converted."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from PIL import Image

from mbot.cli import main
from mbot.errors import UserError
from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import read_map, write_map
from mbot.maps.load import load_map, save_map_and_ros
from mbot.maps.pgm import read_pgm, write_pgm
from mbot.maps.rosmap import write_ros_map

THRESHOLDS = {"occupied_thresh": 0.65, "free_thresh": 0.196}


def asymmetric_grid() -> OccupancyGrid:
    """7 wide, 5 high, no symmetry: occupied along the bottom row and up the left column, a free block
    top-right, unknown elsewhere; an origin off zero."""
    cells = np.zeros((5, 7), np.int8)
    cells[0, :] = 127         # bottom row (row 0 = lowest y)
    cells[:, 0] = 127         # left column
    cells[3:, 4:] = -128      # top right
    cells[1, 2] = -128
    return OccupancyGrid(cells, -1.25, 2.5, 0.05)


def pgm_bytes(samples: np.ndarray, maxval: int, plain: bool = False, comment: bool = True) -> bytes:
    """A PGM written here by hand (not by the code under test), row 0 first."""
    h, w = samples.shape
    header = ("P2" if plain else "P5") + ("\n# made by a test\n" if comment else "\n") + f"{w} {h}\n{maxval}\n"
    if plain:
        return (header + "\n".join(" ".join(str(int(v)) for v in row) for row in samples) + "\n").encode()
    return header.encode() + samples.astype(">u2" if maxval > 255 else np.uint8).tobytes()


def write_ros(folder, samples, maxval=255, plain=False, name="m", **keys) -> object:
    """A map_server YAML (with `keys` over the defaults) and its PGM image in `folder`."""
    (folder / f"{name}.pgm").write_bytes(pgm_bytes(np.asarray(samples), maxval, plain))
    meta = {"image": f"{name}.pgm", "resolution": 0.05, "origin": [0.0, 0.0, 0.0], "negate": 0, **THRESHOLDS,
            **keys}
    (folder / f"{name}.yaml").write_text(yaml.safe_dump(meta))
    return folder / f"{name}.yaml"


def reference_occupancy(x: int, maxval: int, mode: str, negate: bool, occ_th: float, free_th: float):
    """map_server's documented value interpretation for one pixel: 0..100, or None for unknown (-1)."""
    if mode == "raw":
        return x if x <= 100 else None
    p = x / maxval if negate else (maxval - x) / maxval
    if p > occ_th:
        return 100
    if p < free_th:
        return 0
    if mode == "trinary":
        return None
    return 99 * (p - free_th) / (occ_th - free_th)


def reference_log_odds(occupancy) -> int:
    """Our log-odds of a ROS occupancy: 0 -> -128, 50 -> 0, 100 -> 127, unknown -> 0, linear in between."""
    if occupancy is None:
        return 0
    scale = 127 if occupancy > 50 else 128
    return int(np.clip(np.rint((occupancy - 50) / 50 * scale), -128, 127))


@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [0, 1])
def test_every_8_bit_value_reads_as_map_server_documents(tmp_path, mode, negate):
    samples = np.arange(256).reshape(16, 16)
    grid = load_map(write_ros(tmp_path, samples, mode=mode, negate=negate))
    expected = [[reference_log_odds(reference_occupancy(int(x), 255, mode, bool(negate), 0.65, 0.196))
                 for x in row] for row in samples[::-1]]
    assert grid.cells.tolist() == expected


def test_anchor_values_of_each_mode(tmp_path):
    row = [[0, 205, 254, 255, 128]]
    trinary = load_map(write_ros(tmp_path, row, name="t")).cells[0].tolist()
    assert trinary == [127, 0, -128, -128, 0]  # map_saver's occupied, unknown, free; white; mid-grey unknown
    # scale: 128 is p = 127/255 = 0.498, so 99 (0.498 - 0.196) / (0.65 - 0.196) = 65.9 -> log-odds 40;
    # 205 is p = 0.19608, just above free_thresh: occupancy 0.017, all but free
    assert load_map(write_ros(tmp_path, row, name="s", mode="scale")).cells[0].tolist() == [127, -128, -128, -128, 40]
    raw = load_map(write_ros(tmp_path, [[0, 50, 100, 101, 255]], name="r", mode="raw")).cells[0].tolist()
    assert raw == [-128, 0, 127, 0, 0]
    assert load_map(write_ros(tmp_path, row, name="n", negate=1)).cells[0].tolist() == [-128, 127, 127, 127, 0]


def test_16_bit_images_read_on_their_own_maxval_and_agree_with_pillow(tmp_path):
    samples = np.array([[0, 65535, 13000, 52000], [65535, 0, 65535, 30000]])  # p = 1, 0, 0.80, 0.21 on top
    path = write_ros(tmp_path, samples, maxval=65535)
    image = read_pgm(tmp_path / "m.pgm", 100)
    assert image.maxval == 65535 and np.array_equal(image.samples, samples)
    assert np.array_equal(np.asarray(Image.open(tmp_path / "m.pgm")), samples)
    assert load_map(path).cells.tolist() == [[-128, 127, -128, 0], [127, -128, 127, 0]]  # bottom row first
    odd = write_ros(tmp_path, [[0, 700, 1000]], maxval=1000, name="odd")  # maxval 1000: p = 1, 0.3, 0
    assert load_map(odd).cells.tolist() == [[127, 0, -128]]


@pytest.mark.parametrize("maxval", [255, 65535])
def test_plain_p2_reads_as_the_binary_p5(tmp_path, maxval):
    rng = np.random.default_rng(maxval)
    samples = rng.integers(0, maxval + 1, (9, 13))
    binary = write_ros(tmp_path, samples, maxval, name="binary")
    plain = write_ros(tmp_path, samples, maxval, plain=True, name="plain")
    assert np.array_equal(read_pgm(tmp_path / "plain.pgm", 100).samples, samples)
    assert load_map(plain) == load_map(binary)
    if maxval == 255:  # Pillow reads plain PGM of 8 bits
        assert np.array_equal(np.asarray(Image.open(tmp_path / "plain.pgm")), samples)


def test_written_pair_is_map_savers_with_the_image_top_row_the_maps_top(tmp_path):
    grid = asymmetric_grid()
    written = write_ros_map(grid, tmp_path / "a.yaml")
    assert written == [tmp_path / "a.yaml", tmp_path / "a.pgm"]
    meta = yaml.safe_load((tmp_path / "a.yaml").read_text())
    assert meta == {"image": "a.pgm", "resolution": 0.05, "origin": [-1.25, 2.5, 0.0], "negate": 0,
                    "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}
    pixels = np.asarray(Image.open(tmp_path / "a.pgm"))  # read by Pillow, row 0 the image's top
    assert pixels.shape == (5, 7) and pixels.dtype == np.uint8
    assert pixels[4].tolist() == [0] * 7                    # the grid's bottom row is the image's last
    assert pixels[:, 0].tolist() == [0] * 5                 # left stays left
    assert pixels[0].tolist() == [0, 205, 205, 205, 254, 254, 254]   # the grid's top row, free on the right
    assert pixels[3, 2] == 254 and set(pixels.ravel().tolist()) == {0, 205, 254}
    assert load_map(tmp_path / "a.yaml") == grid


def test_raw_mode_keeps_the_sign_and_more_of_the_log_odds(tmp_path):
    cells = np.array([[-128, -100, -1, 0, 1, 60, 127]], np.int8)
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.1)
    write_ros_map(grid, tmp_path / "r.yaml", mode="raw")
    assert np.asarray(Image.open(tmp_path / "r.pgm"))[0].tolist() == [0, 10, 49, 255, 51, 74, 100]
    back = load_map(tmp_path / "r.yaml").cells[0]
    assert np.array_equal(np.sign(back), np.sign(cells[0])) and back[0] == -128 and back[-1] == 127
    assert np.abs(back.astype(int) - cells[0]).max() <= 3


def test_convert_round_trips_map_to_ros_and_back(tmp_path, capsys):
    grid = asymmetric_grid()
    write_map(grid, tmp_path / "a.map")
    assert main(["map", "convert", str(tmp_path / "a.map"), str(tmp_path / "ros" / "a.yaml")]) == 0
    assert capsys.readouterr().out.split() == ["wrote", str(tmp_path / "ros" / "a.yaml"),
                                               "wrote", str(tmp_path / "ros" / "a.pgm")]
    assert main(["map", "convert", str(tmp_path / "ros" / "a.yaml"), str(tmp_path / "b.map")]) == 0
    assert read_map(tmp_path / "b.map") == grid
    assert (tmp_path / "b.map").read_text() == (tmp_path / "a.map").read_text()
    assert main(["map", "show", str(tmp_path / "ros" / "a.yaml")]) == 0
    assert main(["map", str(tmp_path / "ros" / "a.yaml")]) == 0  # the bare form of show
    out = capsys.readouterr().out.splitlines()
    assert out[1] == out[2] and "7 x 5 cells of 0.05 m, origin (-1.25, 2.5); 11 occupied, 7 free, 17 unknown" in out[1]


def test_save_map_and_ros_writes_all_three_beside_each_other(tmp_path):
    written = save_map_and_ros(asymmetric_grid(), tmp_path / "s.map")
    assert written == [tmp_path / "s.map", tmp_path / "s.yaml", tmp_path / "s.pgm"]
    assert read_map(written[0]) == load_map(written[1]) == asymmetric_grid()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.map", "s.pgm", "s.yaml"]  # no temporary left


def test_a_yaml_elsewhere_finds_its_image_by_relative_or_absolute_path(tmp_path):
    write_ros_map(asymmetric_grid(), tmp_path / "maps" / "a.yaml")
    (tmp_path / "rel.yaml").write_text("image: maps/a.pgm\nresolution: 0.05\norigin: [-1.25, 2.5, 0]\n"
                                       "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    (tmp_path / "abs.yml").write_text(f"image: {tmp_path / 'maps' / 'a.pgm'}\nresolution: 0.05\n"
                                      "origin:\n  - -1.25\n  - 2.5\n  - 0.0\nnegate: false\n"
                                      "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    assert load_map(tmp_path / "rel.yaml") == load_map(tmp_path / "abs.yml") == asymmetric_grid()


def test_the_courses_sample_map_converts_and_keeps_every_cells_class(botlab, tmp_path):
    source = read_map(botlab / "convex.map")
    assert main(["map", "convert", str(botlab / "convex.map"), str(tmp_path / "convex.yaml")]) == 0
    ros = load_map(tmp_path / "convex.yaml")
    assert ros.same_geometry(source)
    assert np.array_equal(np.sign(ros.cells), np.sign(source.cells))
    assert main(["map", "convert", str(tmp_path / "convex.yaml"), str(tmp_path / "back.map")]) == 0
    assert read_map(tmp_path / "back.map") == ros


GOOD_YAML = "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
GOOD_PGM = b"P5\n3 2\n255\n" + bytes([0, 205, 254, 254, 205, 0])
BAD = {  # name: (yaml text, pgm bytes, words of the error)
    "bad yaml": ("image: [m.pgm\n", GOOD_PGM, "not valid YAML"),
    "not a mapping": ("- image\n- m.pgm\n", GOOD_PGM, "not a map_server YAML"),
    "missing image key": (GOOD_YAML.replace("image: m.pgm\n", ""), GOOD_PGM, "missing key image"),
    "missing keys": ("image: m.pgm\n", GOOD_PGM, "missing keys resolution, origin"),
    "missing image": (GOOD_YAML.replace("m.pgm", "gone.pgm"), GOOD_PGM, "gone.pgm: cannot read"),
    "non-numeric resolution": (GOOD_YAML.replace("0.05", "fine"), GOOD_PGM, "resolution 'fine' is not"),
    "zero resolution": (GOOD_YAML.replace("0.05", "0"), GOOD_PGM, "resolution 0 is not a cell size"),
    "short origin": (GOOD_YAML.replace("[0, 0, 0]", "[0, 0]"), GOOD_PGM, "is not [x, y, yaw]"),
    "rotated": (GOOD_YAML.replace("[0, 0, 0]", "[0, 0, 0.5]"), GOOD_PGM, "yaw 0.5 is not 0"),
    "nan origin": (GOOD_YAML.replace("[0, 0, 0]", "[.nan, 0, 0]"), GOOD_PGM, "origin nan is not a finite"),
    "negate 2": (GOOD_YAML.replace("negate: 0", "negate: 2"), GOOD_PGM, "negate 2 is not 0 or 1"),
    "thresholds crossed": (GOOD_YAML.replace("0.196", "0.7"), GOOD_PGM, "free_thresh 0.7 and occupied_thresh"),
    "unknown mode": (GOOD_YAML + "mode: fancy\n", GOOD_PGM, "mode 'fancy' is not one of"),
    "png image": (GOOD_YAML, b"\x89PNG\r\n\x1a\n" + bytes(20), "not a PGM image"),
    "bad header": (GOOD_YAML, b"P5\n3 x\n255\n" + bytes(6), "bad PGM header"),
    "header cut": (GOOD_YAML, b"P5\n3 2", "bad PGM header"),
    "zero maxval": (GOOD_YAML, b"P5\n3 2\n0\n" + bytes(6), "maxval 0 is out of range"),
    "huge maxval": (GOOD_YAML, b"P5\n3 2\n70000\n" + bytes(12), "maxval 70000 is out of range"),
    "zero width": (GOOD_YAML, b"P5\n0 2\n255\n", "size 0 x 2 is out of range"),
    "huge size": (GOOD_YAML, b"P5\n90000 90000\n255\n", "is out of range"),
    "short data": (GOOD_YAML, GOOD_PGM[:-2], "ends after 4 of 6 pixels"),
    "short 16-bit data": (GOOD_YAML, b"P5\n3 2\n65535\n" + bytes(11), "ends after 5 of 6 pixels"),
    "extra data": (GOOD_YAML, GOOD_PGM + b"\x01\x02", "2 bytes follow the 6 pixels"),
    "plain too few": (GOOD_YAML, b"P2\n3 2\n255\n0 1 2 3 4\n", "holds 5 values, expected 6"),
    "plain junk": (GOOD_YAML, b"P2\n3 2\n255\n0 1 2 3 4 x\n", "not a non-negative integer"),
    "sample above maxval": (GOOD_YAML, b"P2\n3 2\n100\n0 1 2 3 4 101\n", "101 is above maxval 100"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_files_are_one_line_exit_2_and_nothing_written(tmp_path, capsys, case):
    text, image, words = BAD[case]
    (tmp_path / "m.yaml").write_text(text)
    (tmp_path / "m.pgm").write_bytes(image)
    assert main(["map", "convert", str(tmp_path / "m.yaml"), str(tmp_path / "out" / "m.map")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mbot map: error: ") and words in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, words", [
    (["convert", "{tmp}/a.map"], "convert needs SRC and DST"),
    (["convert", "{tmp}/a.map", "{tmp}/b.png"], "b.png: not a map file name"),
    (["convert", "{tmp}/a.pgm", "{tmp}/b.map"], "a.pgm: not a map file name"),
    (["convert", "{tmp}/a.map", "{tmp}", "extra"], "convert needs SRC and DST"),
    (["convert", "{tmp}/a.map", "{tmp}/b.map", "--mode", "raw"], "--mode raw is for a ROS map"),
    (["convert", "{tmp}/a.map", "{tmp}/b.yaml", "--png", "{tmp}/x.png"], "--png is for show"),
    (["convert", "{tmp}/a.map", "{tmp}/dir.yaml"], "is a folder"),
    (["show"], "show needs one FILE"),
    (["show", "{tmp}/a.map", "{tmp}/a.map"], "show needs one FILE"),
])
def test_wrong_map_commands_are_one_line_exit_2(tmp_path, capsys, argv, words):
    write_map(asymmetric_grid(), tmp_path / "a.map")
    (tmp_path / "dir.yaml").mkdir()
    before = sorted(tmp_path.iterdir())
    assert main(["map", *(a.format(tmp=tmp_path) for a in argv)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    assert sorted(tmp_path.iterdir()) == before


def test_write_pgm_refuses_what_is_not_8_bit_and_2_d(tmp_path):
    with pytest.raises(ValueError):
        write_pgm(tmp_path / "x.pgm", np.zeros((2, 2), np.uint16))
    with pytest.raises(ValueError):
        write_pgm(tmp_path / "x.pgm", np.zeros(4, np.uint8))
    assert not (tmp_path / "x.pgm").exists()


def test_an_image_name_that_needs_quoting_and_an_empty_map(tmp_path):
    write_ros_map(asymmetric_grid(), tmp_path / "my map: #1.yaml")
    assert yaml.safe_load((tmp_path / "my map: #1.yaml").read_text())["image"] == "my map: #1.pgm"
    assert load_map(tmp_path / "my map: #1.yaml") == asymmetric_grid()
    with pytest.raises(UserError, match="an empty map"):
        write_ros_map(OccupancyGrid(np.zeros((0, 0), np.int8), 0.0, 0.0, 0.05), tmp_path / "empty.yaml")
    assert not (tmp_path / "empty.yaml").exists() and not (tmp_path / "empty.pgm").exists()


def test_an_image_that_is_a_device_or_a_folder_is_refused_without_reading_it(tmp_path):
    for image in ("/dev/zero", str(tmp_path)):
        (tmp_path / "d.yaml").write_text(GOOD_YAML.replace("m.pgm", image))
        with pytest.raises(UserError, match="not a regular file"):
            load_map(tmp_path / "d.yaml")
