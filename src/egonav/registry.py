"""Named backends of one stage protocol: name → lazy ``"module:factory"``, one ``make`` for every caller.

Each stage package owns one :class:`Registry` (``egonav.vpr.DESCRIPTORS``, ``egonav.prediction.PREDICTORS``,
``egonav.perception.SEGMENTERS``, ``egonav.localization.TRACKERS``); the configuration's allowed choices,
the "can it run here" check, the agent, the CLI and the benchmark all read it. A factory is imported only
when its backend is made, so optional dependencies (torch, onnxruntime) load only for the backends that
need them. Other packages add backends with :meth:`Registry.register`, either when imported or through
an ``egonav.backends`` entry point (a callable without arguments that registers them), which every
process, benchmark workers included, loads on the registries' first use.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import Any

__all__ = ["PLUGIN_GROUP", "BackendUnavailableError", "Registry", "RegistryEntry", "UnknownBackendError",
           "load_plugins"]

PLUGIN_GROUP = "egonav.backends"


class UnknownBackendError(ValueError):
    """A backend name that no registry entry has."""


class BackendUnavailableError(ImportError):
    """A registered backend whose factory cannot be imported here (an optional extra is missing)."""


@dataclass(frozen=True)
class RegistryEntry:
    """One backend: its name, where its factory lives (``"package.module:callable"``), what it is, and
    whether it needs a checkpoint file (the configuration's ``checkpoint`` of that stage)."""

    name: str
    entry_point: str
    doc: str
    needs_checkpoint: bool = False


_plugins_loaded = False


def load_plugins() -> None:
    """Run every installed ``egonav.backends`` entry point once per process."""
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for point in metadata.entry_points(group=PLUGIN_GROUP):
        hook = point.load()
        if callable(hook):
            hook()


def _entry_point_of(factory: str | Callable) -> str:
    if isinstance(factory, str):
        module, _, attribute = factory.partition(":")
        if not module or not attribute:
            raise ValueError(f"entry point {factory!r} must read 'package.module:callable'")
        return factory
    module, qualname = getattr(factory, "__module__", None), getattr(factory, "__qualname__", "")
    if not module or "<" in qualname:
        raise ValueError(f"{factory!r} is not importable by name (a lambda or a local function); register a "
                         "module-level callable or a 'package.module:callable' string")
    return f"{module}:{qualname}"


class Registry:
    """The backends of one stage protocol. ``signature`` documents how :meth:`make` calls a factory."""

    def __init__(self, kind: str, signature: str) -> None:
        self.kind, self.signature = kind, signature
        self._entries: dict[str, RegistryEntry] = {}

    def register(self, name: str, factory: str | Callable, *, doc: str = "", needs_checkpoint: bool = False,
                 replace: bool = False) -> RegistryEntry:
        """Add a backend. ``factory`` is a ``"package.module:callable"`` string (imported on first use) or a
        module-level callable (stored by its import path, so benchmark worker processes find it too).
        Re-registering a name raises unless ``replace``."""
        if not name or not isinstance(name, str) or ":" in name or "," in name:
            raise ValueError(f"{self.kind} name {name!r} must be a non-empty string without ':' or ','")
        if name in self._entries and not replace:
            raise ValueError(f"{self.kind} {name!r} is already registered (pass replace=True to override it)")
        entry = RegistryEntry(name, _entry_point_of(factory), doc, needs_checkpoint)
        self._entries[name] = entry
        return entry

    def unregister(self, name: str) -> None:
        """Remove a backend (tests and plugins that replace one)."""
        self.entry(name)
        del self._entries[name]

    def names(self) -> tuple[str, ...]:
        """Every registered name, in registration order (the configuration's allowed choices)."""
        load_plugins()
        return tuple(self._entries)

    def entry(self, name: str) -> RegistryEntry:
        load_plugins()
        if name not in self._entries:
            raise UnknownBackendError(f"unknown {self.kind} {name!r}; registered: {', '.join(self._entries)}")
        return self._entries[name]

    def factory(self, name: str) -> Callable[..., Any]:
        """The imported factory of ``name``; :class:`BackendUnavailableError` names what is missing."""
        module_name, _, attribute = self.entry(name).entry_point.partition(":")
        try:
            target: Any = importlib.import_module(module_name)
        except ImportError as err:
            raise BackendUnavailableError(f"the {self.kind} {name!r} cannot be loaded here ({err}); install its "
                                          "extra, e.g. pip install 'egonav[torch,onnx]'") from err
        for part in attribute.split("."):
            if not hasattr(target, part):
                raise BackendUnavailableError(f"the {self.kind} {name!r}: {module_name} has no {attribute}")
            target = getattr(target, part)
        return target

    def available(self, name: str) -> bool:
        """Whether ``name`` is registered and its factory imports here."""
        try:
            self.factory(name)
        except (UnknownBackendError, BackendUnavailableError):
            return False
        return True

    def make(self, name: str, *args: Any, **kwargs: Any) -> Any:
        """Build backend ``name``: its factory called with ``args`` as :attr:`signature` describes."""
        return self.factory(name)(*args, **kwargs)

    def require_checkpoint(self, name: str, checkpoint: str, key: str) -> None:
        """Raise :class:`~egonav.params.ConfigError` on ``key`` when backend ``name`` needs a checkpoint
        and ``checkpoint`` is empty."""
        from egonav.params import ConfigError

        if self.entry(name).needs_checkpoint and not checkpoint:
            raise ConfigError(key, f"the {self.kind} {name!r} needs a checkpoint file (--checkpoint on the command "
                                   "line); got ''")

    def describe(self) -> list[str]:
        """One line per backend: name, what it is, whether it needs a checkpoint."""
        return [f"{e.name:14s} {e.doc}{' (needs a checkpoint)' if e.needs_checkpoint else ''}"
                for e in (self.entry(n) for n in self.names())]
