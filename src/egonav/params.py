"""Validated, documented, frozen configuration dataclasses.

Every stage keeps its own config class beside its code, built from :func:`param` fields and
:class:`StageConfig`. Each field carries its documentation, unit, source and allowed values, so that
construction, YAML loading and ``egonav config show`` all report the same facts.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

__all__ = ["ConfigError", "StageConfig", "choices_of", "config_from_mapping", "config_to_mapping", "describe_field", "param"]

C = TypeVar("C", bound="StageConfig")


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type or out of range; ``key`` is its dotted path."""

    def __init__(self, key: str, problem: str) -> None:
        self.key = key
        self.problem = problem
        super().__init__(f"config key '{key}': {problem}")

    def under(self, prefix: str) -> ConfigError:
        return ConfigError(f"{prefix}.{self.key}" if prefix else self.key, self.problem)


def param(
    default: Any,
    *,
    doc: str,
    source: str,
    unit: str = "",
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] | None = None,
) -> Any:
    """A config field with its documentation, unit, source and allowed range or choices (a tuple, or a
    callable such as a registry's ``names`` when the choices grow at run time)."""
    meta = {"doc": doc, "source": source, "unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices}
    return dataclasses.field(default=default, metadata=meta)


def choices_of(meta: Mapping[str, Any]) -> tuple[str, ...] | None:
    """The allowed values of a field with choices (resolved now when they come from a registry)."""
    choices = meta.get("choices")
    return tuple(choices()) if callable(choices) else choices


def _allowed(meta: Mapping[str, Any], type_name: str) -> str:
    if choices_of(meta):
        return "one of " + ", ".join(repr(c) for c in choices_of(meta))
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is None and hi is None:
        return f"any {type_name}"
    left = "(" if meta.get("lo_open") else "["
    return f"a {type_name} in {left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"


def _check_value(name: str, value: Any, expected: Any, meta: Mapping[str, Any]) -> Any:
    """Return ``value`` coerced to ``expected`` or raise ConfigError naming ``name``."""
    if isinstance(expected, type) and issubclass(expected, StageConfig):
        if not isinstance(value, expected):
            raise ConfigError(name, f"expected a {expected.__name__} section, got {type(value).__name__}")
        return value
    type_name = getattr(expected, "__name__", str(expected))
    allowed = _allowed(meta, type_name)
    if expected is bool:
        if not isinstance(value, bool):
            raise ConfigError(name, f"expected true or false, got {value!r}")
        return value
    if expected is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(name, f"expected an integer, got {value!r}; allowed: {allowed}")
    elif expected is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(name, f"expected a number, got {value!r}; allowed: {allowed}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(name, f"expected a finite number, got {value!r}; allowed: {allowed}")
    elif expected is str:
        if not isinstance(value, str):
            raise ConfigError(name, f"expected a string, got {value!r}; allowed: {allowed}")
        if choices_of(meta) and value not in choices_of(meta):
            raise ConfigError(name, f"got {value!r}; allowed: {allowed}")
        return value
    else:  # pragma: no cover - a programming error in a config class, not user input
        raise TypeError(f"unsupported config field type {expected!r} for {name}")
    lo, hi = meta.get("lo"), meta.get("hi")
    too_low = lo is not None and (value <= lo if meta.get("lo_open") else value < lo)
    if too_low or (hi is not None and value > hi):
        raise ConfigError(name, f"got {value!r}; allowed: {allowed}")
    return value


@dataclasses.dataclass(frozen=True)
class StageConfig:
    """Base of every config class: validates each field on construction."""

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            checked = _check_value(f.name, getattr(self, f.name), hints[f.name], f.metadata)
            object.__setattr__(self, f.name, checked)

    def replace(self: C, **changes: Any) -> C:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)


def config_from_mapping(cls: type[C], data: Mapping[str, Any] | None, *, base: C | None = None, prefix: str = "") -> C:
    """Build ``cls`` from a (partial) mapping; missing keys keep the values of ``base`` (or the defaults).

    Raises:
        ConfigError: for an unknown key (naming the allowed keys), a wrong type or an out-of-range value.
    """
    base = base if base is not None else cls()
    if data is None:
        return base
    if not isinstance(data, Mapping):
        raise ConfigError(prefix or "<root>", f"expected a mapping of keys, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values: dict[str, Any] = {}
    for key, value in data.items():
        dotted = f"{prefix}.{key}" if prefix else str(key)
        if key not in fields:
            raise ConfigError(dotted, "unknown key; allowed keys: " + ", ".join(sorted(fields)))
        expected = hints[key]
        if isinstance(expected, type) and issubclass(expected, StageConfig):
            values[key] = config_from_mapping(expected, value, base=getattr(base, key), prefix=dotted)
        else:
            try:
                values[key] = _check_value(key, value, expected, fields[key].metadata)
            except ConfigError as err:
                raise err.under(prefix) from None
    try:
        return dataclasses.replace(base, **values)
    except ConfigError as err:
        raise err.under(prefix) from None


def config_to_mapping(config: StageConfig) -> dict[str, Any]:
    """Nested plain dict (YAML-safe scalars) of a config."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        out[f.name] = config_to_mapping(value) if isinstance(value, StageConfig) else value
    return out


def describe_field(f: dataclasses.Field, set_by: str | None = None) -> str:
    """One line: documentation, unit and source of a field; with ``set_by`` (what overrode the default), that
    is the source, followed by the default and its own source."""
    meta = f.metadata
    if not meta:
        return ""
    unit = f" [{meta['unit']}]" if meta.get("unit") else ""
    if set_by is None:
        return f"{meta['doc']}{unit}; source: {meta['source']}"
    return f"{meta['doc']}{unit}; source: {set_by} (default {f.default!r}: {meta['source']})"
