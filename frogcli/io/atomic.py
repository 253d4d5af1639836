"""Atomic outputs: write to a temporary file beside the target, then rename.

A crash or Ctrl-C leaves either the old file or nothing, never a half-written one, and an
existing output is only replaced with ``force=True``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from frogcli.errors import OutputExistsError


def check_writable(path: Path, force: bool) -> None:
    """Raise :class:`OutputExistsError` when ``path`` exists and ``force`` is false."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} already exists: pass --force to overwrite it")


@contextmanager
def atomic_path(path: Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path in the same folder; on success it is renamed to ``path``.

    The temporary name keeps the suffix of ``path`` so that writers which choose their format
    by extension (OpenCV's FileStorage, imwrite) behave as for the final name.
    """
    path = Path(path)
    check_writable(path, force)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}",
                                    dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if tmp.exists():
            os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def check_dir_writable(path: Path, force: bool) -> None:
    """Raise unless ``path`` may become an output folder: absent, empty, or ``force``.

    Commands call it before long work so that a refusal comes first, not after the work.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputExistsError(f"{path} exists and is not a folder: choose another -o")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise OutputExistsError(f"{path} already exists and is not empty: pass --force to "
                                "replace it")


@contextmanager
def atomic_dir(path: Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; on success it replaces ``path``.

    An existing non-empty output folder is only replaced with ``force``.
    """
    path = Path(path)
    check_dir_writable(path, force)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())
        if path.exists():
            shutil.rmtree(path)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _umask() -> int:
    # mkstemp/mkdtemp create private (0600/0700) entries; the outputs get the modes a plain
    # open() would give them. os.umask can only be read by setting it.
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
