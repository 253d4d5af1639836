"""OpenCV FileStorage files (YAML/XML) read into plain values, for the rig and camera readers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2


def read_file_storage(path: Path) -> dict[str, Any] | None:
    """Top-level keys of an OpenCV FileStorage file: sequences as lists of strings, strings,
    ints, reals and matrices (``ndarray``); None when OpenCV cannot open it as one."""
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        opened = fs.isOpened()
    except cv2.error:
        opened = False
    if not opened:
        return None
    values: dict[str, Any] = {}
    for key in fs.root().keys():
        node = fs.getNode(key)
        if node.isSeq():
            values[key] = [node.at(i).string() for i in range(node.size())]
        elif node.isString():
            values[key] = node.string()
        elif node.isInt():
            values[key] = int(node.real())
        elif node.isReal():
            values[key] = node.real()
        else:
            values[key] = node.mat()
    fs.release()
    return values
