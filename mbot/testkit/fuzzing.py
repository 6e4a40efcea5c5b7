"""Generated bad payloads for any LCM type, from the type information lcm-gen emits (for fuzz tests)."""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Callable, Iterator

import lcmtypes

_FORMATS = {"int8_t": "b", "int16_t": "h", "int32_t": "i", "int64_t": "q", "float": "f", "double": "d",
            "byte": "B", "boolean": "b"}
_INT_LIMITS = {"int8_t": 7, "int16_t": 15, "int32_t": 31, "int64_t": 63}
_BAD_FLOATS = [math.nan, math.inf, -math.inf, -1.0, 0.0, 1e30, -1e30, 1e-40]
# Values a well-formed message may still carry that no sender should: float32 extremes and denormals, int
# extremes, and utimes at zero, at the epoch, far in the past or future of the message they came with.
_EXTREME_FLOATS = [math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e-45, -1e-45, 0.0, -1.0, 1e6]
_DAY_US = 86_400_000_000
_UTIME_SHIFTS = [-365 * _DAY_US, -_DAY_US, -3_600_000_000, -10_000_000, 10_000_000, 3_600_000_000, _DAY_US,
                 365 * _DAY_US]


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


def counts_disagree(msg) -> bool:
    """Whether a decoded message has a count field that disagrees with its arrays (lcm-gen decodes a
    negative count as an empty array), here or in a nested struct."""
    for name, typename, dims in zip(msg.__slots__, msg.__typenames__, msg.__dimensions__):
        value = getattr(msg, name)
        if dims is not None:
            size = dims[0] if isinstance(dims[0], int) else getattr(msg, dims[0])
            if len(value) != size:
                return True
        if typename not in _FORMATS and typename != "string":
            if any(counts_disagree(item) for item in (value if dims is not None else [value])):
                return True
    return False


def _count_fields(msg_type: type) -> set[str]:
    return {d for dims in msg_type.__dimensions__ if dims for d in dims if isinstance(d, str)}


def _int_extremes(typename: str) -> list[int]:
    bits = _INT_LIMITS.get(typename, 7)
    return [0, -1, 1, (1 << bits) - 1, -(1 << bits), -(1 << (bits - 1)), 1 << (bits - 1)]


def random_message(msg_type: type, rng: random.Random, max_elements: int = 50):
    """A well-formed message of any type with plausible random values (consistent counts, finite floats)."""
    msg = msg_type()
    counts = {name: rng.randrange(0, max_elements + 1) for name in _count_fields(msg_type)}
    for name, typename, dims in zip(msg_type.__slots__, msg_type.__typenames__, msg_type.__dimensions__):
        if name in counts:
            setattr(msg, name, counts[name])
            continue

        def value():
            if typename in ("float", "double"):
                return rng.uniform(-20.0, 20.0)
            if typename == "string":
                return "".join(rng.choice("ABCXYZ_") for _ in range(rng.randrange(0, 12)))
            if typename == "int64_t":
                return 1_700_000_000_000_000 + rng.randrange(10**9)
            if typename in _FORMATS:
                return rng.randrange(0, 50)
            return random_message(_resolve(typename), rng, max_elements)

        if dims is None:
            setattr(msg, name, value())
        else:
            n = 1
            for d in dims:
                n *= d if isinstance(d, int) else counts[d]
            setattr(msg, name, [value() for _ in range(n)])
    return msg


def _leaves(msg) -> list[tuple[object, str, str, int | None]]:
    """Every number or string in a message as (holder, field, lcm type, index or None), nested ones too."""
    out = []
    counts = _count_fields(type(msg))
    for name, typename, dims in zip(msg.__slots__, msg.__typenames__, msg.__dimensions__):
        value = getattr(msg, name)
        primitive = typename in _FORMATS or typename == "string"
        if dims is None:
            if primitive:
                if name not in counts:
                    out.append((msg, name, typename, None))
            else:
                out.extend(_leaves(value))
        elif primitive:
            out.extend((msg, name, typename, k) for k in range(len(value)))
        else:
            for item in value:
                out.extend(_leaves(item))
    return out


def _extreme_value(typename: str, name: str, old, rng: random.Random):
    if typename in ("float", "double"):
        return rng.choice(_EXTREME_FLOATS)
    if typename == "string":
        return rng.choice(["", "\x00", "X" * 300, "\u00e9\u4e2d"])
    if typename == "int64_t" and ("time" in name or name.endswith("utime")):
        shifted = max(-(2**63), min(2**63 - 1, old + rng.choice(_UTIME_SHIFTS)))
        return rng.choice([0, -1, 1, 2**62, -(2**62), 2**63 - 1, -(2**63), shifted])
    if typename == "boolean":
        return rng.choice([0, 1, -1, 2])
    if typename == "byte":
        return rng.choice([0, 255])
    return rng.choice(_int_extremes(typename))


def _resize_arrays(msg, rng: random.Random, max_elements: int) -> None:
    """Give one count field of `msg` a new value (0, 1 or huge) and its arrays that many elements."""
    counts = sorted(_count_fields(type(msg)))
    if not counts:
        return
    name = rng.choice(counts)
    n = rng.choice([0, 1, max_elements * 10, max_elements * 50])
    setattr(msg, name, n)
    for field, typename, dims in zip(msg.__slots__, msg.__typenames__, msg.__dimensions__):
        if dims == [name]:
            old = list(getattr(msg, field))
            filler = old if old else [random_message(_resolve(typename), rng, 3) if typename not in _FORMATS
                                      else (0.0 if typename in ("float", "double") else 0)]
            setattr(msg, field, [filler[k % len(filler)] for k in range(n)])


def mutate(msg, rng: random.Random, max_elements: int = 400):
    """A copy of a well-formed message with one to three values made extreme (NaN/inf or huge numbers, in
    variable-length arrays too; negative or zero sizes; utimes at zero or far off), or one array resized."""
    msg = type(msg).decode(msg.encode())
    if rng.random() < 0.15:
        _resize_arrays(msg, rng, max_elements)
        return msg
    leaves = _leaves(msg)
    for _ in range(rng.randrange(1, 4) if leaves else 0):
        holder, name, typename, index = rng.choice(leaves)
        old = getattr(holder, name) if index is None else getattr(holder, name)[index]
        if index is None:
            setattr(holder, name, _extreme_value(typename, name, old, rng))
            continue
        values = list(getattr(holder, name))
        if typename in ("float", "double") and rng.random() < 0.3:
            bad = rng.choice(_EXTREME_FLOATS)   # a run of bad elements, e.g. a lidar blinded for a while
            start = rng.randrange(len(values))
            end = start + rng.randrange(1, len(values) - start + 1)
            values[start:end] = [bad] * (end - start)
        else:
            values[index] = _extreme_value(typename, name, old, rng)
        setattr(holder, name, values)
    return msg


def fuzz_payloads(msg_type: type, seed: int = 0, count: int = 200, max_elements: int = 400,
                  template: Callable[[random.Random], object] | None = None) -> Iterator[bytes]:
    """`count` payloads meant for `msg_type`'s channel: garbage, foreign fingerprints, truncations,
    inconsistent or huge counts, NaN/inf fields, and well-formed messages (from `template(rng)`, a valid
    message for the node under test, else random ones) with extreme values. Deterministic for a seed; the
    template is called as the payloads are drawn, so it may read the runner's clock."""
    rng = random.Random(seed)
    writer = _Writer(rng, max_elements)
    fingerprint = msg_type._get_packed_fingerprint()
    others = [getattr(lcmtypes, n) for n in dir(lcmtypes) if n.endswith("_t") and getattr(lcmtypes, n) is not msg_type]
    for k in range(count):
        kind = k % 8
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
        elif kind < 6:
            yield fingerprint + writer.body(msg_type, nasty=kind == 5)
        else:
            valid = template(rng) if template is not None else random_message(msg_type, rng)
            yield mutate(valid, rng, max_elements).encode()


# ---- files ----------------------------------------------------------------------------------------------

_TEXT_TOKENS = ["1e400", "-1e400", "nan", "inf", "-inf", "99999999999999999999", "-1", "0", "-0", "0x10", "1_0",
                "\uff11", "\u00b2", "\u0663", "", " ", "\t", "\x00", "{", "}", "[", "]", "\"", ",", ":", "null",
                "true", "1e-400", "2147483648", "-2147483649"]


def file_variants(data: bytes, seed: int = 0, count: int = 200) -> Iterator[bytes]:
    """Damaged versions of a good file: cut short at every few bytes (every byte for small files), then
    bytes flipped, junk inserted, stretches deleted or doubled, numbers and words replaced by extreme or
    foreign tokens, binary junk, nothing, and the text re-encoded. Deterministic for a seed."""
    rng = random.Random(seed)
    step = max(1, len(data) // 60)
    for cut in range(0, len(data), step):
        yield data[:cut]
    yield b""
    yield b"\n\n  \n"
    yield bytes(rng.randrange(256) for _ in range(300))
    yield data.decode("latin-1").encode("utf-16")
    yield data.replace(b"\n", b"\r\n")
    yield data * 2
    words = data.split()
    for k in range(count):
        kind = k % 5
        out = bytearray(data)
        if kind == 0 and out:
            for _ in range(rng.randrange(1, 6)):
                out[rng.randrange(len(out))] = rng.randrange(256)
        elif kind == 1:
            at = rng.randrange(len(out) + 1)
            out[at:at] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
        elif kind == 2 and out:
            a = rng.randrange(len(out))
            b = min(len(out), a + rng.randrange(1, 40))
            out[a:b] = b"" if rng.random() < 0.5 else out[a:b] * 2
        elif words:
            text = data.decode("latin-1").split(" ") if kind == 3 else None
            if text is not None:
                i = rng.randrange(len(text))
                text[i] = rng.choice(_TEXT_TOKENS) + (text[i][-1:] if text[i].endswith("\n") else "")
                out = bytearray(" ".join(text).encode("utf-8"))
            else:
                i = rng.randrange(len(words))
                out = bytearray(data.replace(words[i], rng.choice(_TEXT_TOKENS).encode("utf-8"), 1))
        yield bytes(out)
