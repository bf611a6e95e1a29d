"""Checks over every field of a ROS message, walked through rosidl's
``get_fields_and_field_types()`` (or, for the dataclass types of a plain DDS
peer such as cyclonedds' IdlStruct, the dataclass fields): a field added to
a message is covered without touching this file.  No rclpy here (the message
classes are enough).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Iterable, Iterator, List, Tuple

FLOAT_TYPES = frozenset({"float", "double", "long double"})


def stamp_ns(msg) -> int:
    """``msg.header.stamp`` in integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def stamp_s(msg) -> float:
    """``msg.header.stamp`` in seconds."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def twist_values(msg) -> Tuple[float, ...]:
    """(linear x, y, z, angular x, y, z) of a TwistStamped."""
    v = msg.twist
    return (v.linear.x, v.linear.y, v.linear.z, v.angular.x, v.angular.y, v.angular.z)


def is_zero_twist(msg) -> bool:
    """Every component of a TwistStamped exactly zero (the node's stop command)."""
    return all(c == 0.0 for c in twist_values(msg))


def _element_type(field_type: str) -> str:
    """The element type of a rosidl field type: ``double[16]`` and
    ``sequence<double, 3>`` -> ``double``, ``sequence<geometry_msgs/Point>`` ->
    ``geometry_msgs/Point``."""
    t = field_type
    if t.startswith("sequence<") and t.endswith(">"):
        t = t[len("sequence<"):-1].split(",")[0].strip()
    return t.split("[", 1)[0]


def float_fields(msg, prefix: str = "") -> Iterator[Tuple[str, float]]:
    """(path, value) of every floating-point value in ``msg``: scalar fields,
    arrays and sequences, and those of nested messages (at any depth, also in
    arrays of messages).  Integer, boolean and string fields are left out
    (they cannot be non-finite)."""
    if not hasattr(msg, "get_fields_and_field_types"):
        yield from _dataclass_float_fields(msg, prefix)
        return
    for name, field_type in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        path = f"{prefix}{name}"
        element = _element_type(field_type)
        is_array = element != field_type
        if element in FLOAT_TYPES:
            if is_array:
                for i, v in enumerate(value):
                    yield f"{path}[{i}]", float(v)
            else:
                yield path, float(value)
        elif "/" in element:  # a message type
            if is_array:
                for i, m in enumerate(value):
                    yield from float_fields(m, f"{path}[{i}].")
            else:
                yield from float_fields(value, f"{path}.")


def _dataclass_float_fields(msg, prefix: str) -> Iterator[Tuple[str, float]]:
    if not dataclasses.is_dataclass(msg):
        raise TypeError(f"{type(msg).__name__} is neither a ROS message nor a dataclass")
    for f in dataclasses.fields(msg):
        yield from _value_floats(getattr(msg, f.name), f"{prefix}{f.name}")


def _value_floats(value, path: str) -> Iterator[Tuple[str, float]]:
    if isinstance(value, float):
        yield path, value
    elif dataclasses.is_dataclass(value):
        yield from _dataclass_float_fields(value, f"{path}.")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            yield from _value_floats(v, f"{path}[{i}]")


def non_finite_fields(msg) -> List[str]:
    """``path = value`` of every NaN or infinite floating-point value in ``msg``."""
    return [f"{path} = {v}" for path, v in float_fields(msg) if not math.isfinite(v)]


def assert_finite(messages: Iterable, what: str = "a message") -> int:
    """Assert that every floating-point value of every message is finite;
    returns the number of values checked.  The error names the message
    (its type and index) and the fields."""
    checked = 0
    bad = []
    for i, msg in enumerate(messages):
        for path, v in float_fields(msg):
            checked += 1
            if not math.isfinite(v):
                bad.append(f"{type(msg).__name__} #{i}: {path} = {v}")
    if bad:
        more = f" (and {len(bad) - 10} more)" if len(bad) > 10 else ""
        raise AssertionError(f"a NaN or infinity in {what}: " + "; ".join(bad[:10]) + more)
    return checked
