"""Declared parameters -> a frozen config dataclass.

Parameters flow one way: a node's config is a frozen dataclass whose fields carry their
description and range in ``metadata`` (:func:`param`); :func:`declare_config` declares each field
as a read-only ROS parameter with that descriptor (rclpy then rejects out-of-range values with
the reason) and returns the filled dataclass. Only the descriptor messages are built here; the
node is passed in, so this module does not import rclpy.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = ["check_config", "check_overrides", "declare_config", "param", "parameters_help"]

C = TypeVar("C")
_INT_MAX = 2**31 - 1


def param(
    default: Any,
    description: str,
    *,
    low: float | None = None,
    high: float | None = None,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """A config dataclass field that is also a ROS parameter with a descriptor."""
    meta = {"description": description, "low": low, "high": high, "choices": choices}
    if isinstance(default, list | tuple):
        return dataclasses.field(default_factory=lambda: tuple(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _descriptor(name: str, default: Any, meta: Mapping[str, Any]) -> ParameterDescriptor:
    desc = ParameterDescriptor(name=name, description=meta["description"], read_only=True)
    low, high = meta["low"], meta["high"]
    if low is not None or high is not None:
        if isinstance(default, bool) or not isinstance(default, int | float):
            msg = f"parameter {name!r}: a range needs an int or float default, got {default!r}"
            raise TypeError(msg)
        if isinstance(default, int):
            lo = int(low) if low is not None else -_INT_MAX
            hi = int(high) if high is not None else _INT_MAX
            desc.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
        else:
            lo = float(low) if low is not None else -1e300
            hi = float(high) if high is not None else 1e300
            desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    if meta["choices"]:
        desc.additional_constraints = f"one of {', '.join(meta['choices'])}"
    return desc


def declare_config(node: Node, cls: type[C]) -> C:
    """Declare every field of the frozen dataclass ``cls`` as a parameter; return the config.

    Raises
    ------
    ValueError
        A string parameter is not one of its field's ``choices`` (rclpy itself enforces ranges
        and types when the value is set).
    """
    values = {}
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        ros_default = list(default) if isinstance(default, tuple) else default
        value = node.declare_parameter(
            f.name, ros_default, _descriptor(f.name, default, f.metadata)
        ).value
        choices = f.metadata.get("choices")
        if choices and value not in choices:
            msg = f"parameter {f.name!r} of {node.get_name()} must be one of {choices}, got {value!r}"
            raise ValueError(msg)
        values[f.name] = tuple(value) if isinstance(default, tuple) else value
    return cls(**values)


def check_overrides(node: Node) -> None:
    """Refuse parameters given to ``node`` (``--params-file``, ``-p``, overrides) that it never
    declared; call it once the node has declared everything (its QoS overrides included).

    rclpy keeps such values silently and the node runs without them, so a misspelt
    ``--set encoder.wide_scael=0`` would train with the default.

    Raises
    ------
    ValueError
        Naming the undeclared parameters and the declared ones.
    """
    # rclpy has no public getter for the overrides a node was started with
    given = getattr(node, "_parameter_overrides", {})
    unknown = sorted(name for name in given if not node.has_parameter(name))
    if unknown:
        known = sorted(n for n in node.list_parameters([], 0).names
                       if not n.startswith("qos_overrides."))  # fmt: skip
        msg = (f"unknown parameter(s) {unknown} for node {node.get_name()}; it declares "
               f"{', '.join(known)} (and qos_overrides.<topic>... of its topics)")  # fmt: skip
        raise ValueError(msg)


def check_config(cfg: Any) -> None:
    """The rules rclpy applies to declared parameters (``choices``, ``low`` / ``high``), for a
    config built without ROS; call it from the dataclass's ``__post_init__``.

    Raises
    ------
    ValueError
        Naming the first field out of its choices or range.
    """
    for f in dataclasses.fields(cfg):
        value, meta = getattr(cfg, f.name), f.metadata
        if meta["choices"] and value not in meta["choices"]:
            msg = f"The {f.name!r} parameter must be one of {meta['choices']}. Got {value!r}."
            raise ValueError(msg)
        low, high = meta["low"], meta["high"]
        if (low is not None and value < low) or (high is not None and value > high):
            lo, hi = ("-inf" if low is None else low), ("inf" if high is None else high)
            msg = f"The {f.name!r} parameter must be in [{lo}, {hi}]. Got {value!r}."
            raise ValueError(msg)


def parameters_help(cls: type, *, usage: str, summary: str) -> str:
    """A ``--help`` text: ``usage``, ``summary`` and every field of the config dataclass ``cls``
    with its default, choices or range, and description."""
    lines = [
        usage,
        "",
        summary,
        "",
        "parameters (read-only; invalid values make the node refuse to start, exit status 2):",
    ]
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else list(f.default_factory())
        meta = f.metadata
        rule = (
            f"one of {', '.join(meta['choices'])}" if meta.get("choices")
            else f"range [{meta['low']}, {meta['high'] if meta['high'] is not None else 'inf'}]"
            if meta.get("low") is not None else ""
        )
        lines.append(f"  {f.name} (default {default!r}{'; ' + rule if rule else ''})")
        lines.append(f"      {meta['description']}")
    return "\n".join(lines)
