"""Self-describing HDF5 artefacts.

Every file frog trains or computes is an HDF5 file whose root attributes say what it is:

``frog_format`` (e.g. ``"stereo-rig"``), ``frog_format_version`` (int), ``frog_version``,
``created`` (ISO 8601, UTC), ``config`` (the JSON of the configuration that made it),
``provenance`` (JSON: data paths, counts, seed) and ``metrics`` (JSON). Arrays are datasets
(``/`` in a name makes groups) with their unit in a ``units`` attribute. No pickle anywhere.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from frogcli import __version__
from frogcli.errors import ArtefactError
from frogcli.io.atomic import atomic_path

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_JSON_ATTRS = ("config", "provenance", "metrics")
_RESERVED = ("frog_format", "frog_format_version", "frog_version", "created", *_JSON_ATTRS)


@dataclass
class Artefact:
    """The content of an artefact file.

    Attributes
    ----------
    format, format_version : str, int
        What the file is and the version of its layout.
    frog_version, created : str
        The frog that wrote it and when (ISO 8601, UTC).
    config, provenance, metrics : dict
        The training/run configuration, where the data came from, and what was measured.
    arrays : dict of str to ndarray
        Datasets by path (``"group/name"``).
    units : dict of str to str
        Unit of each dataset that has one.
    attrs : dict
        Other root attributes (scalars and strings).
    """

    format: str
    format_version: int
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    frog_version: str = __version__
    created: str = ""


def write_artefact(path: Path, artefact: Artefact, force: bool = False) -> None:
    """Write ``artefact`` to ``path`` atomically (temp file in the same folder, then rename).

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``force`` is false.
    """
    created = datetime.now(UTC).isoformat(timespec="seconds")
    with atomic_path(Path(path), force) as tmp, h5py.File(tmp, "w") as h5:
        h5.attrs["frog_format"] = artefact.format
        h5.attrs["frog_format_version"] = int(artefact.format_version)
        h5.attrs["frog_version"] = __version__
        h5.attrs["created"] = created
        for name in _JSON_ATTRS:
            h5.attrs[name] = json.dumps(getattr(artefact, name), sort_keys=True,
                                        default=_json_default)
        for key, value in artefact.attrs.items():
            if key in _RESERVED:
                raise ValueError(f"attribute {key!r} is reserved")
            h5.attrs[key] = value
        for name, array in artefact.arrays.items():
            array = np.asarray(array)
            if array.dtype.kind in "UO":
                data = h5.create_dataset(name, data=array.astype(object),
                                         dtype=h5py.string_dtype("utf-8"))
            else:
                data = h5.create_dataset(name, data=array)
            if name in artefact.units:
                data.attrs["units"] = artefact.units[name]


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot store {type(obj).__name__} in an artefact's JSON attributes")


def is_hdf5(path: Path) -> bool:
    """Whether ``path`` starts with the HDF5 signature."""
    try:
        with open(path, "rb") as fh:
            return fh.read(8) == HDF5_SIGNATURE
    except OSError:
        return False


def read_artefact(path: Path, expected_format: str | None = None,
                  max_version: int | None = None, hint: str = "",
                  min_version: int | None = None) -> Artefact:
    """Read and check an artefact.

    Parameters
    ----------
    path : Path
        The HDF5 file.
    expected_format : str, optional
        Required ``frog_format``; another format is an error.
    max_version : int, optional
        Newest ``frog_format_version`` this code reads; a newer file is an error.
    hint : str
        How to make a right file, appended to the error (e.g. ``"run frog calibrate"``).
    min_version : int, optional
        Oldest ``frog_format_version`` this code reads; an older file is an error that names
        both versions and ends with ``hint`` (until there are released files, each kind reads
        one version: ``min_version == max_version``).

    Raises
    ------
    ArtefactError
        Missing, not HDF5, truncated, not a frog artefact, other format, newer or older
        version than this code reads.
    """
    path = Path(path)
    fix = f": {hint}" if hint else ""
    if not path.is_file():
        raise ArtefactError(f"artefact {path} does not exist{fix}")
    if not is_hdf5(path):
        raise ArtefactError(f"{path} is not an HDF5 artefact (no HDF5 signature){fix}")
    try:
        with h5py.File(path, "r") as h5:
            attrs = {k: _plain(v) for k, v in h5.attrs.items()}
            if "frog_format" not in attrs:
                raise ArtefactError(f"{path} is an HDF5 file but not a frog artefact "
                                    f"(no frog_format attribute){fix}")
            fmt = str(attrs.pop("frog_format"))
            version = int(attrs.pop("frog_format_version", 0))
            if expected_format is not None and fmt != expected_format:
                raise ArtefactError(f"{path} is a '{fmt}' artefact, expected "
                                    f"'{expected_format}'{fix}")
            if max_version is not None and version > max_version:
                raise ArtefactError(f"{path} has '{fmt}' format version {version}, this frog "
                                    f"{__version__} reads up to {max_version}: upgrade frog")
            if min_version is not None and version < min_version:
                reads = (f"version {min_version}" if min_version == max_version
                         else f"versions {min_version} and newer")
                raise ArtefactError(f"{path} has '{fmt}' format version {version}, this frog "
                                    f"{__version__} reads {reads}{fix}")
            arrays: dict[str, np.ndarray] = {}
            units: dict[str, str] = {}

            def visit(name: str, obj: Any) -> None:
                if isinstance(obj, h5py.Dataset):
                    value = obj[()]
                    if obj.dtype.kind == "O" or h5py.check_string_dtype(obj.dtype):
                        value = np.asarray(obj.asstr()[()], dtype=object)
                    arrays[name] = np.asarray(value)
                    if "units" in obj.attrs:
                        units[name] = str(_plain(obj.attrs["units"]))

            h5.visititems(visit)
    except ArtefactError:
        raise
    except (OSError, KeyError, ValueError) as exc:
        raise ArtefactError(f"{path} is truncated or corrupt ({type(exc).__name__}): "
                            f"re-create it{fix}") from None
    loaded = {}
    for name in _JSON_ATTRS:
        raw = attrs.pop(name, "{}")
        try:
            loaded[name] = json.loads(raw) if raw else {}
        except json.JSONDecodeError:
            raise ArtefactError(f"{path}: attribute '{name}' is not valid JSON: "
                                f"re-create the file{fix}") from None
    return Artefact(format=fmt, format_version=version, arrays=arrays, units=units,
                    frog_version=str(attrs.pop("frog_version", "")),
                    created=str(attrs.pop("created", "")), attrs=attrs, **loaded)


def _plain(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


#: Folder of the default models shipped with the package (``--model default`` and the like).
SHIPPED_MODELS = Path(__file__).resolve().parent.parent / "resources" / "models"


def resolve_model_path(path: str | Path, file_name: str, what: str, build: str) -> Path:
    """``path`` as a Path, or for ``"default"`` the shipped model ``SHIPPED_MODELS/file_name``.

    Raises
    ------
    ArtefactError
        ``"default"`` was asked for and the shipped file is not built; the message names the
        model (``what``) and ``build``, the command that builds it.
    """
    if str(path) != "default":
        return Path(path)
    shipped = SHIPPED_MODELS / file_name
    if not shipped.is_file():
        raise ArtefactError(f"the default {what} model {shipped} is not built: run make "
                            f"models ({build} -o {shipped})")
    return shipped
