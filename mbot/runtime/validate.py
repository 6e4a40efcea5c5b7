"""Find non-finite numbers in decoded LCM messages, using the type information lcm-gen emits."""

from __future__ import annotations

import math
import sys
from functools import lru_cache
from operator import attrgetter
from typing import Any

_FLOAT_TYPES = {"float", "double"}
_PRIMITIVES = {"int8_t", "int16_t", "int32_t", "int64_t", "byte", "boolean", "string"} | _FLOAT_TYPES


def first_nonfinite_field(msg: Any) -> str | None:
    """The dotted name of the first NaN or infinite number in `msg`, or None.

    Scalars, fixed-size arrays and nested structs are checked; variable-length arrays of numbers (their
    dimension is another field) are left to the consumer, which treats bad elements one by one.
    """
    # Fast path: the sum of the checked numbers is finite when all of them are (a sum can only overflow
    # for values near the double limit, which the exact search below then clears).
    if math.isfinite(_checked_sum(msg)):
        return None
    return _search(msg, "")


def _checked_sum(msg: Any) -> float:
    scalars, float_arrays, struct_fields = _plan(type(msg))
    total = sum(scalars(msg)) if scalars is not None else 0.0
    for name in float_arrays:
        total += sum(_flatten(getattr(msg, name)))
    for name, is_array in struct_fields:
        value = getattr(msg, name)
        for item in (_flatten(value) if is_array else (value,)):
            total += _checked_sum(item)
    return total


def _resolve(typename: str) -> type:
    module = sys.modules[typename.rsplit(".", 1)[0]] if "." in typename else sys.modules["lcmtypes"]
    return getattr(module, typename.rsplit(".", 1)[-1])


def _flat_float_paths(msg_type: type) -> list[str] | None:
    """Dotted paths of every scalar float of a type without arrays (nested structs included), else None."""
    paths: list[str] = []
    for name, typename, dims in zip(msg_type.__slots__, msg_type.__typenames__, msg_type.__dimensions__):
        if dims is not None:
            return None
        if typename in _FLOAT_TYPES:
            paths.append(name)
        elif typename not in _PRIMITIVES:
            inner = _flat_float_paths(_resolve(typename))
            if inner is None:
                return None
            paths.extend(f"{name}.{p}" for p in inner)
    return paths


@lru_cache(maxsize=None)
def _plan(msg_type: type):
    """How to gather a type's checked numbers: one attrgetter for its scalar floats (array-free nested
    structs included), its fixed-size float arrays, and the struct fields that must be walked."""
    paths: list[str] = []
    float_arrays: list[str] = []
    struct_fields: list[tuple[str, bool]] = []
    for name, typename, dims in zip(msg_type.__slots__, msg_type.__typenames__, msg_type.__dimensions__):
        if typename in _FLOAT_TYPES:
            if dims is None:
                paths.append(name)
            elif all(isinstance(d, int) for d in dims):
                float_arrays.append(name)
        elif typename not in _PRIMITIVES:
            inner = None if dims is not None else _flat_float_paths(_resolve(typename))
            if inner is None:
                struct_fields.append((name, dims is not None))
            else:
                paths.extend(f"{name}.{p}" for p in inner)
    getter = None
    if paths:
        single = attrgetter(*paths)
        getter = (lambda m: (single(m),)) if len(paths) == 1 else single
    return getter, tuple(float_arrays), tuple(struct_fields)


def _search(msg: Any, prefix: str) -> str | None:
    for name, typename, dims in zip(msg.__slots__, msg.__typenames__, msg.__dimensions__):
        value = getattr(msg, name)
        label = prefix + name
        if typename in _FLOAT_TYPES:
            if dims is None:
                if not math.isfinite(value):
                    return label
            elif all(isinstance(d, int) for d in dims):
                for k, v in enumerate(_flatten(value)):
                    if not math.isfinite(v):
                        return f"{label}[{k}]"
        elif typename not in _PRIMITIVES:
            items = [value] if dims is None else _flatten(value)
            for k, item in enumerate(items):
                found = _search(item, f"{label}." if dims is None else f"{label}[{k}].")
                if found:
                    return found
    return None


def _flatten(value: Any) -> list:
    if isinstance(value, (list, tuple)):
        out: list = []
        for v in value:
            out.extend(_flatten(v))
        return out
    return [value]
