"""Generated bad payloads for any LCM type, from the type information lcm-gen emits (for fuzz tests)."""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Iterator

import lcmtypes

_FORMATS = {"int8_t": "b", "int16_t": "h", "int32_t": "i", "int64_t": "q", "float": "f", "double": "d",
            "byte": "B", "boolean": "b"}
_INT_LIMITS = {"int8_t": 7, "int16_t": 15, "int32_t": 31, "int64_t": 63}
_BAD_FLOATS = [math.nan, math.inf, -math.inf, -1.0, 0.0, 1e30, -1e30, 1e-40]


def _resolve(typename: str) -> type:
    return getattr(lcmtypes, typename.split(".")[-1])


class _Writer:
    """Encodes field values of a type without the consistency lcm-gen's encoder insists on."""

    def __init__(self, rng: random.Random, max_elements: int) -> None:
        self.rng = rng
        self.max_elements = max_elements

    def scalar(self, typename: str, nasty: bool) -> bytes:
        rng = self.rng
        if typename == "string":
            text = "".join(rng.choice("ABC_\x00\xff") for _ in range(rng.randrange(0, 12))).encode("latin-1")
            return struct.pack(">I", len(text) + 1) + text + b"\x00"
        fmt = _FORMATS[typename]
        if fmt in "fd":
            value = rng.choice(_BAD_FLOATS) if nasty else rng.uniform(-20, 20)
        elif fmt == "B":
            value = rng.randrange(256)
        else:
            bits = _INT_LIMITS.get(typename, 7)
            value = rng.choice([0, -1, 1, (1 << bits) - 1, -(1 << bits), rng.randrange(-100, 100)])
        return struct.pack(">" + fmt, value)

    def body(self, msg_type: type, nasty: bool) -> bytes:
        """A body whose count fields may disagree with what follows them (negative, huge, or off by some)."""
        out = bytearray()
        counts: dict[str, int] = {}
        for name, typename, dims in zip(msg_type.__slots__, msg_type.__typenames__, msg_type.__dimensions__):
            if dims is None:
                if name in _count_fields(msg_type):
                    declared = (self.rng.randrange(0, self.max_elements) if self.rng.random() < 0.6
                                else self.rng.choice([0, 1, -1, -7, 2**31 - 1]))
                    counts[name] = declared
                    out += struct.pack(">" + _FORMATS[typename], declared)
                elif typename in _FORMATS or typename == "string":
                    out += self.scalar(typename, nasty and self.rng.random() < 0.5)
                else:
                    out += self.body(_resolve(typename), nasty)
                continue
            n = 1
            for d in dims:
                size = d if isinstance(d, int) else counts.get(d, 0)
                # what really follows may be fewer elements than declared, never more than max_elements
                n *= max(0, min(size, self.max_elements)) if self.rng.random() < 0.7 else self.rng.randrange(0, 4)
            for _ in range(n):
                if typename in _FORMATS or typename == "string":
                    out += self.scalar(typename, nasty and self.rng.random() < 0.2)
                else:
                    out += self.body(_resolve(typename), nasty)
        return bytes(out)


def _count_fields(msg_type: type) -> set[str]:
    return {d for dims in msg_type.__dimensions__ if dims for d in dims if isinstance(d, str)}


def fuzz_payloads(msg_type: type, seed: int = 0, count: int = 200, max_elements: int = 400) -> Iterator[bytes]:
    """`count` payloads meant for `msg_type`'s channel: garbage, foreign fingerprints, truncations,
    inconsistent or huge counts, NaN/inf fields. Deterministic for a seed."""
    rng = random.Random(seed)
    writer = _Writer(rng, max_elements)
    fingerprint = msg_type._get_packed_fingerprint()
    others = [getattr(lcmtypes, n) for n in dir(lcmtypes) if n.endswith("_t") and getattr(lcmtypes, n) is not msg_type]
    for k in range(count):
        kind = k % 6
        if kind == 0:
            yield bytes(rng.randrange(256) for _ in range(rng.randrange(0, 64)))
        elif kind == 1:
            yield fingerprint + bytes(rng.randrange(256) for _ in range(rng.randrange(0, 64)))
        elif kind == 2:
            other = rng.choice(others)
            yield other._get_packed_fingerprint() + writer.body(other, nasty=False)
        elif kind == 3:
            data = fingerprint + writer.body(msg_type, nasty=False)
            yield data[: rng.randrange(0, len(data) + 1)]
        else:
            yield fingerprint + writer.body(msg_type, nasty=kind == 5)
