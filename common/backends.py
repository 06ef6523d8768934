"""Backends as plug-ins: one module per backend, one pydantic config model each, looked up by name.

A service keeps a :class:`BackendRegistry` mapping backend names to ``"module:Factory"`` strings;
the module is imported only when that backend is chosen, so an optional SDK (pyrealsense2,
ur-rtde, ...) is needed only by the cell that uses it. A factory class carries its config model
as ``Config`` and is built as ``Factory(config, context)``.

Every failure to pick, configure or open a backend is a :class:`BackendError` with one line that
says what is missing (the SDK, the device serial, the controller address, the known names).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError


class BackendError(RuntimeError):
    """A backend that cannot be chosen, configured or started; the message is one line."""


@dataclass(frozen=True)
class BackendRegistry:
    """The backends of one service: ``name -> "module:Factory"``."""

    service: str
    entries: dict[str, str]

    @property
    def names(self) -> list[str]:
        return list(self.entries)

    def factory(self, name: str) -> type:
        """The factory class of ``name`` (imports its module); BackendError for an unknown name."""
        if name not in self.entries:
            raise BackendError(f"unknown {self.service} backend {name!r}; known: {', '.join(self.names)}")
        module, _, attr = self.entries[name].partition(":")
        return getattr(importlib.import_module(module), attr)

    def config(self, name: str, sections: dict[str, dict[str, Any]]) -> BaseModel:
        """Validate ``sections[name]`` with the backend's ``Config`` model; one-line BackendError."""
        model: type[BaseModel] = self.factory(name).Config
        try:
            return model(**sections.get(name, {}))
        except ValidationError as e:
            first = e.errors()[0]
            where = ".".join(map(str, first["loc"])) or name
            raise BackendError(f"{self.service} backend {name!r}: {where}: {first['msg']}") from None

    def create(self, name: str, sections: dict[str, dict[str, Any]], context: Any) -> Any:
        """Build backend ``name`` from its config section and the service's ``context``."""
        return self.factory(name)(self.config(name, sections), context)


def import_sdk(module: str, backend: str, extra: str) -> Any:
    """Import a vendor SDK lazily; BackendError naming the package and the extra when it is absent."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise BackendError(f"backend {backend!r} needs the {module} package: pip install 'zgrasp[{extra}]'") from None


def fold_dotted_keys(values: Any) -> Any:
    """Turn ``{"backends.realsense.serial": "x"}`` (a ``--set`` override) into nested dicts."""
    if not isinstance(values, dict):
        return values
    out: dict[str, Any] = {}
    plain_first = sorted(values.items(), key=lambda kv: isinstance(kv[0], str) and "." in kv[0])
    for key, value in plain_first:
        parts = key.split(".") if isinstance(key, str) else [key]
        node = out
        for part in parts[:-1]:
            node[part] = dict(node.get(part, {})) if isinstance(node.get(part, {}), dict) else node[part]
            node = node[part]
            if not isinstance(node, dict):
                raise TypeError(f"parameter {key!r}: {part!r} is not a section")
        node[parts[-1]] = value
    return out


def exit_on_backend_error(main: Callable[[list[str] | None], int], prog: str) -> Callable[[list[str] | None], int]:
    """Wrap a service ``main``: a BackendError becomes one line on stderr and exit status 1."""

    def wrapped(argv: list[str] | None = None) -> int:
        try:
            return main(argv)
        except BackendError as e:
            print(f"{prog}: {e}", file=sys.stderr)
            return 1

    return wrapped
