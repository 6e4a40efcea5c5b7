"""Read and write Netpbm PGM grey images: P5 (binary) and P2 (plain text), 8-bit and 16-bit samples."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mbot.errors import UserError

_WHITESPACE = b" \t\n\v\f\r"
_COMMENT = re.compile(rb"#[^\n\r]*")
MAX_MAXVAL = 65535


class PgmError(UserError):
    """A PGM file that cannot be read; the message names the file and what is wrong."""


@dataclass(frozen=True)
class PgmImage:
    """Grey samples, row 0 the top of the image; `maxval` is white (0 is black)."""

    samples: np.ndarray  # uint16, shape (height, width), every value <= maxval
    maxval: int


def _header(data: bytes, path: Path) -> tuple[bytes, list[int], int]:
    """The magic number, [width, height, maxval] and the offset just after maxval's last digit."""
    magic, pos, fields = data[:2], 2, []
    if magic not in (b"P5", b"P2"):
        raise PgmError(f"{path}: not a PGM image: starts with {data[:2]!r}, expected P5 or P2")
    while len(fields) < 3:
        if pos < len(data) and data[pos:pos + 1] == b"#":  # a comment runs to the end of its line
            while pos < len(data) and data[pos] not in b"\n\r":
                pos += 1
        elif pos < len(data) and data[pos] in _WHITESPACE:
            pos += 1
        else:
            start = pos
            while pos < len(data) and data[pos:pos + 1].isdigit():
                pos += 1
            if start == pos:
                found = "the end of the file" if pos >= len(data) else repr(data[pos:pos + 10])
                raise PgmError(f"{path}: bad PGM header: expected width, height and maxval, found {found}")
            fields.append(int(data[start:pos]))
            if start == 2 or (pos < len(data) and data[pos] not in _WHITESPACE and data[pos:pos + 1] != b"#"):
                raise PgmError(f"{path}: bad PGM header: numbers must be separated by whitespace")
    return magic, fields, pos


def read_pgm(path: str | Path, max_side: int) -> PgmImage:
    """Read a PGM image of at most `max_side` pixels a side; PgmError (one line) for anything else."""
    path = Path(path)
    if path.exists() and not path.is_file():  # a device or a pipe could be read for ever
        raise PgmError(f"{path}: cannot read the image: not a regular file")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise PgmError(f"{path}: cannot read the image: {err.strerror or err}") from None
    magic, (width, height, maxval), pos = _header(data, path)
    if not (1 <= width <= max_side and 1 <= height <= max_side):
        raise PgmError(f"{path}: image size {width} x {height} is out of range 1..{max_side}")
    if not 1 <= maxval <= MAX_MAXVAL:
        raise PgmError(f"{path}: maxval {maxval} is out of range 1..{MAX_MAXVAL}")
    count = width * height
    if magic == b"P5" and pos < len(data) and data[pos] not in _WHITESPACE:
        raise PgmError(f"{path}: bad PGM header: maxval must be followed by one whitespace character")
    if magic == b"P5":
        samples = _binary_raster(data[pos + 1:], count, maxval, path)
    else:
        samples = _plain_raster(data[pos:], count, path)
    if samples.size and int(samples.max()) > maxval:
        raise PgmError(f"{path}: a sample value {int(samples.max())} is above maxval {maxval}")
    return PgmImage(samples.astype(np.uint16).reshape(height, width), maxval)


def _binary_raster(raster: bytes, count: int, maxval: int, path: Path) -> np.ndarray:
    """P5: one byte per sample, or two (most significant first) when maxval > 255."""
    size = 1 if maxval < 256 else 2
    if len(raster) < count * size:
        raise PgmError(f"{path}: image data ends after {len(raster) // size} of {count} pixels")
    if raster[count * size:].strip(_WHITESPACE):
        raise PgmError(f"{path}: {len(raster) - count * size} bytes follow the {count} pixels of the image")
    return np.frombuffer(raster, np.uint8 if size == 1 else ">u2", count)


def _plain_raster(raster: bytes, count: int, path: Path) -> np.ndarray:
    """P2: decimal samples separated by whitespace."""
    tokens = _COMMENT.sub(b" ", raster).split()
    if len(tokens) != count:
        raise PgmError(f"{path}: image data holds {len(tokens)} values, expected {count} (width x height)")
    if not all(token.isdigit() for token in tokens):
        raise PgmError(f"{path}: image data holds a value that is not a non-negative integer")
    if any(len(token) > 5 for token in tokens):  # before numpy: no sample can exceed 65535
        raise PgmError(f"{path}: a sample value is above maxval {MAX_MAXVAL}")
    return np.array(tokens).astype(np.int64)


def write_pgm(path: str | Path, samples: np.ndarray) -> None:
    """Write 8-bit samples (row 0 the top) as a binary P5 PGM with maxval 255, atomically."""
    samples = np.asarray(samples)
    if samples.dtype != np.uint8 or samples.ndim != 2:
        raise ValueError(f"samples must be a 2-D uint8 array, got {samples.dtype} with shape {samples.shape}")
    path = Path(path)
    height, width = samples.shape
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(f"P5\n{width} {height}\n255\n".encode() + np.ascontiguousarray(samples).tobytes())
    tmp.replace(path)  # a crash mid-write never leaves half an image under the real name
