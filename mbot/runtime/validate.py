"""Find non-finite numbers in decoded LCM messages, using the type information lcm-gen emits."""

from __future__ import annotations

import math
from typing import Any

_FLOAT_TYPES = {"float", "double"}
_PRIMITIVES = {"int8_t", "int16_t", "int32_t", "int64_t", "byte", "boolean", "string"} | _FLOAT_TYPES


def first_nonfinite_field(msg: Any, prefix: str = "") -> str | None:
    """The dotted name of the first NaN or infinite number in `msg`, or None.

    Scalars, fixed-size arrays and nested structs are checked; variable-length arrays of numbers (their
    dimension is another field) are left to the consumer, which treats bad elements one by one.
    """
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
                found = first_nonfinite_field(item, f"{label}." if dims is None else f"{label}[{k}].")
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
