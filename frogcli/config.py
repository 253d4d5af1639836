"""Configuration as data: frozen dataclasses filled from YAML files and ``--set`` overrides.

Precedence, lowest first: the dataclass defaults, ``configs/<name>.yaml`` of the repository
(the documented defaults, kept equal to the dataclasses by a test), ``--config FILE``, then
each ``--set key.sub=value``. An unknown key is an error that names the closest valid key.
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml

from frogcli.errors import ConfigError

T = TypeVar("T")

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


def default_config_path(name: str) -> Path:
    """Path of the repository's default YAML for config ``name`` (may not exist when installed)."""
    return CONFIG_DIR / f"{name}.yaml"


def load_config(
    cls: type[T],
    name: str,
    config_file: Path | None = None,
    overrides: Sequence[str] = (),
) -> T:
    """Build a frozen config dataclass from defaults, YAML files and ``key=value`` overrides.

    Parameters
    ----------
    cls : dataclass type
        The root config dataclass; nested dataclass fields are sections.
    name : str
        Name of the default file ``configs/<name>.yaml``.
    config_file : Path, optional
        A user YAML file whose keys override the defaults.
    overrides : sequence of str
        ``"section.key=value"`` strings; values are parsed as YAML scalars or lists.

    Returns
    -------
    An instance of ``cls``.

    Raises
    ------
    ConfigError
        Unreadable file, unknown key (with the closest valid key), or a value of the wrong type.
    """
    data: dict[str, Any] = {}
    default_file = default_config_path(name)
    if default_file.is_file():
        _merge(data, _read_yaml(default_file), cls, str(default_file))
    if config_file is not None:
        _merge(data, _read_yaml(Path(config_file)), cls, str(config_file))
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {item!r}: expected key=value, e.g. --set rectify.alpha=0")
        try:
            value = yaml.safe_load(raw) if raw.strip() else None
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {item!r}: value is not valid YAML ({exc})") from None
        nested: dict[str, Any] = {}
        cursor = nested
        parts = key.strip().split(".")
        for part in parts[:-1]:
            cursor = cursor.setdefault(part, {})
        cursor[parts[-1]] = value
        _merge(data, nested, cls, f"--set {key.strip()}")
    return _build(cls, data, source="config")


def config_to_dict(config: Any) -> dict[str, Any]:
    """A plain ``dict`` (JSON/YAML-ready) of a config dataclass, tuples as lists."""
    def plain(value: Any) -> Any:
        if isinstance(value, tuple | list):
            return [plain(v) for v in value]
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        return value

    return plain(dataclasses.asdict(config))


def _read_yaml(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist: check the path given to --config")
    try:
        loaded = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"config file {path} is not valid YAML: {first}") from None
    if loaded is None:
        return {}
    if not isinstance(loaded, dict):
        raise ConfigError(f"config file {path} must be a mapping of keys, "
                          f"got {type(loaded).__name__}")
    return loaded


def _fields(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def _unknown_key(key: str, valid: Sequence[str], where: str, source: str) -> ConfigError:
    close = difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
    hint = f"did you mean '{where}{close[0]}'?" if close else f"valid keys: {', '.join(valid)}"
    return ConfigError(f"{source}: unknown config key '{where}{key}' ({hint})")


def _merge(data: dict[str, Any], new: Mapping[str, Any], cls: type, source: str,
           where: str = "") -> None:
    fields = _fields(cls)
    for key, value in new.items():
        if key not in fields:
            raise _unknown_key(str(key), list(fields), where, source)
        sub = _dataclass_of(fields[key])
        if sub is not None:
            if not isinstance(value, Mapping):
                raise ConfigError(f"{source}: '{where}{key}' is a section; give its keys, "
                                  f"e.g. {where}{key}.{next(iter(_fields(sub)))}=...")
            _merge(data.setdefault(key, {}), value, sub, source, f"{where}{key}.")
        else:
            data[key] = value


def _dataclass_of(tp: Any) -> type | None:
    return tp if isinstance(tp, type) and dataclasses.is_dataclass(tp) else None


def _build(cls: type[T], data: Mapping[str, Any], source: str, where: str = "") -> T:
    kwargs: dict[str, Any] = {}
    for key, tp in _fields(cls).items():
        if key not in data:
            continue
        sub = _dataclass_of(tp)
        if sub is not None:
            kwargs[key] = _build(sub, data[key], source, f"{where}{key}.")
        else:
            kwargs[key] = _coerce(data[key], tp, f"{where}{key}")
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _coerce(value: Any, tp: Any, key: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, key)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"config key '{key}': bad value {value!r}")
    if origin is typing.Literal:
        if value not in args:
            choices = ", ".join(repr(a) for a in args)
            raise ConfigError(f"config key '{key}': {value!r} is not one of {choices}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            value = [value]
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], key) for v in value)
        if len(value) != len(args):
            raise ConfigError(f"config key '{key}': expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, key) for v, a in zip(value, args, strict=True))
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"config key '{key}': expected true or false, got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"config key '{key}': expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        raise ConfigError(f"config key '{key}': expected a number, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"config key '{key}': expected a string, got {value!r}")
    return value
