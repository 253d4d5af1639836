"""The registry of the dataset kinds ``frog eval --dataset`` recognises, and how a folder is
recognised.

Each kind says how to recognise its folders from their content and how to evaluate one.
Kinds are tried in registration order; ``--kind`` skips recognition. The registry knows no
kind itself: each kind's module (faces, person windows, orientation labels, depth frames,
sequences, disparity scenes, ...) defines its :class:`DatasetKind` on top of this module, and
:mod:`frogcli.evaluation.kinds` registers the shipped ones with :func:`register_kind`, in
recognition order. Import that module before recognising or evaluating (``frog eval`` does).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from frogcli.errors import ConfigError, DataError


@dataclass(frozen=True)
class EvalOptions:
    """Options of one ``frog eval`` run; a kind uses the ones it needs.

    Attributes
    ----------
    rig : Path, optional
        Rig file (stereo kinds).
    output : Path, optional
        Folder for reports (CSV, PNG); nothing is written when ``None``.
    force : bool
        Overwrite an existing report folder.
    extra : dict
        Options of later kinds, by name.
    """

    rig: Path | None = None
    output: Path | None = None
    force: bool = False
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class EvalReport:
    """What evaluating one dataset produced.

    Attributes
    ----------
    kind, dataset : str
    summary : dict or list
        JSON-ready numbers (printed by ``--json``); a kind whose folder holds several
        datasets (e.g. a folder of stereo scenes) may give a list of dicts.
    rows : list of (str, str)
        Lines of the human-readable table.
    files : list of Path
        Reports written.
    """

    kind: str
    dataset: str
    summary: dict[str, Any] | list[Any]
    rows: list[tuple[str, str]]
    files: list[Path] = field(default_factory=list)


@dataclass(frozen=True)
class DatasetKind:
    """A kind of dataset folder.

    Attributes
    ----------
    name : str
        What ``--kind`` takes.
    description : str
        What such a folder holds (shown when nothing matches).
    recognise : callable
        ``recognise(path) -> bool`` from the folder's content, cheaply.
    evaluate : callable
        ``evaluate(path, options) -> EvalReport``.
    evaluate_many : callable, optional
        ``evaluate_many(paths, options) -> EvalReport`` for kinds whose folders are pooled
        into one report when several ``--dataset`` are given (e.g. face sets: one CED over
        all faces); without it each folder gets its own report.
    """

    name: str
    description: str
    recognise: Callable[[Path], bool]
    evaluate: Callable[[Path, EvalOptions], EvalReport]
    evaluate_many: Callable[[list[Path], EvalOptions], EvalReport] | None = None


_KINDS: dict[str, DatasetKind] = {}


def register_kind(kind: DatasetKind) -> None:
    """Add a dataset kind (later registrations are tried after earlier ones)."""
    if kind.name in _KINDS:
        raise ValueError(f"dataset kind {kind.name!r} is already registered")
    _KINDS[kind.name] = kind


def kinds() -> list[DatasetKind]:
    """All registered kinds, in recognition order.

    Raises
    ------
    RuntimeError
        No kind is registered: the caller did not import :mod:`frogcli.evaluation.kinds`
        (a programming error, never a user's).
    """
    if not _KINDS:
        raise RuntimeError("no dataset kind is registered: import frogcli.evaluation.kinds "
                           "(it registers the shipped kinds) before recognising a dataset")
    return list(_KINDS.values())


def recognise_kind(path: Path, kind: str | None = None) -> DatasetKind:
    """The kind of dataset at ``path`` (or the one named by ``kind``).

    Raises
    ------
    DataError
        ``path`` does not exist, or no kind recognises it.
    ConfigError
        ``kind`` is not a known kind.
    """
    known = {k.name: k for k in kinds()}
    if kind is not None:
        if kind not in known:
            import difflib

            close = difflib.get_close_matches(kind, list(known), n=1)
            hint = f"did you mean '{close[0]}'?" if close else f"known: {', '.join(known)}"
            raise ConfigError(f"--kind {kind!r} is not a dataset kind ({hint})")
        if not Path(path).exists():
            raise DataError(f"dataset {path} does not exist: check --dataset")
        return known[kind]
    path = Path(path)
    if not path.exists():
        raise DataError(f"dataset {path} does not exist: check --dataset")
    for candidate in known.values():
        if candidate.recognise(path):
            return candidate
    looked_for = "; ".join(f"{k.name}: {k.description}" for k in known.values())
    raise DataError(f"{path} is no dataset kind frog knows (looked for {looked_for}): "
                    "pass --kind NAME if it is one of these")


def evaluate_dataset(path: Path, options: EvalOptions, kind: str | None = None) -> EvalReport:
    """Recognise the kind of ``path`` and evaluate it."""
    return recognise_kind(path, kind).evaluate(Path(path), options)


def evaluate_datasets(paths: list[Path], options: EvalOptions,
                      kind: str | None = None) -> list[EvalReport]:
    """Evaluate several dataset folders.

    Folders of one kind that pools (``evaluate_many``) give one report together; otherwise
    each folder gets its own, written under ``options.output / NN-NAME`` when there are
    several.
    """
    found = [recognise_kind(Path(p), kind) for p in paths]
    if len(paths) > 1 and len({k.name for k in found}) == 1 and found[0].evaluate_many:
        return [found[0].evaluate_many([Path(p) for p in paths], options)]
    reports = []
    for i, (path, k) in enumerate(zip(paths, found, strict=True)):
        opts = options
        if options.output is not None and len(paths) > 1:
            opts = replace(options, output=options.output / f"{i:02d}-{Path(path).name}")
        reports.append(k.evaluate(Path(path), opts))
    return reports

