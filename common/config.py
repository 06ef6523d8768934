"""Parameters: one pydantic model per service, loaded from TOML and overridden by flags.

A service declares ``class XParams(BaseModel)`` with units in the field names; the CLI calls
:func:`load_params` with the TOML path (optional) and ``--set name=value`` overrides.
"""

from __future__ import annotations

import argparse
import json
import os
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

import zgrasp

CONFIG_ENV = "ZGRASP_CONFIG_DIR"
# The default parameter files: `config/` of the source tree, shipped in the wheel as package data
# `zgrasp/config` (in the tree a link to `config/`); $ZGRASP_CONFIG_DIR names a directory to use instead.
_DEFAULTS = Path(zgrasp.__file__).resolve().parent / "config"
CONFIG_DIR = Path(os.environ.get(CONFIG_ENV) or _DEFAULTS.resolve())

M = TypeVar("M", bound=BaseModel)


class ConfigError(ValueError):
    """A parameter file or override that cannot be used."""


def load_toml(path: Path) -> dict[str, Any]:
    """Read a TOML file into a dict, with a clear error for a missing or malformed file."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError as e:
        raise ConfigError(f"parameter file not found: {path}") from e
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"parameter file {path} is not valid TOML: {e}") from e


def parse_override(text: str) -> tuple[str, Any]:
    """Parse one ``name=value`` flag; the value is read as JSON when it can be, else a string."""
    name, sep, raw = text.partition("=")
    if not sep or not name.strip():
        raise ConfigError(f"override must look like name=value, got {text!r}")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return name.strip(), value


def load_params(
    model: type[M],
    toml_path: str | Path | None = None,
    overrides: list[str] | dict[str, Any] | None = None,
    section: str | None = None,
) -> M:
    """Build ``model`` from defaults, then a TOML file (optionally one ``[section]``), then overrides."""
    values: dict[str, Any] = {}
    if toml_path is not None:
        data = load_toml(Path(toml_path))
        values.update(data.get(section, {}) if section else data)
    if isinstance(overrides, dict):
        values.update(overrides)
    elif overrides:
        values.update(dict(parse_override(o) for o in overrides))
    try:
        return model(**values)
    except ValidationError as e:
        problems = "; ".join(f"{'.'.join(map(str, x['loc'])) or '(all)'}: {x['msg']}" for x in e.errors())
        raise ConfigError(f"bad parameters for {model.__name__}: {problems}") from e


def service_params(model: type[M], service: str, args: argparse.Namespace) -> M:
    """A service's parameters: ``--params`` or else ``config/<service>.toml`` if present, then ``--set``."""
    path = args.params or (CONFIG_DIR / f"{service}.toml")
    return load_params(model, path if Path(path).exists() or args.params else None, args.overrides)


def add_param_flags(parser: argparse.ArgumentParser) -> None:
    """Add the common ``--params FILE`` and repeatable ``--set name=value`` flags."""
    parser.add_argument("--params", metavar="PARAMS.toml", help="parameter file (TOML)")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
        help="override one parameter (repeatable), e.g. --set grasp_range_m=0.08",
    )
