"""Fanelli's trained trees (``PREFIX000.tree`` ... text files and ``config.txt``), read into
the arrays of :class:`~frogcli.models.headpose.forest.HeadPoseForest`, so his forest runs
through the same inference as ours. His files are non-commercial: read from where they lie,
never copied into the package.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from frogcli.errors import DataError


def read_fanelli_trees(folder: Path, n_trees: int | None = None, prefix: str = "new_"
                       ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray,
                                  tuple[int, int]]:
    """Nodes, leaves, roots and patch size of Fanelli's trees in ``folder``.

    Parameters
    ----------
    folder : Path
        Holds the trees (and ``config.txt``, whose ``#Trees_no`` is used when
        ``n_trees`` is not given).

    Returns
    -------
    nodes, leaves : dict of arrays
        As :meth:`HeadPoseForest._set_arrays` takes them (no covariances: NaN).
    roots : (T,) int
    patch_size : (width, height) px

    Raises
    ------
    DataError
        No trees, a malformed tree (the file and line), or trees of different sizes.
    """
    folder = Path(folder)
    if n_trees is None:
        n_trees = _fanelli_tree_count(folder, prefix)
    nodes: dict[str, list] = {k: [] for k in ("rects", "threshold", "left", "right", "leaf")}
    leaves: dict[str, list] = {k: [] for k in ("p_head", "trace", "mean", "n_samples")}
    roots: list[int] = []
    size = None
    for t in range(n_trees):
        path = folder / f"{prefix}{t:03d}.tree"
        tree_size = _read_fanelli_tree(path, nodes, leaves, roots)
        if size is not None and tree_size != size:
            raise DataError(f"{path}: patch {tree_size} differs from the first tree's "
                            f"{size}")
        size = tree_size
    n_leaves = len(leaves["p_head"])
    return ({k: np.array(v) for k, v in nodes.items()},
            {"p_head": np.array(leaves["p_head"]), "trace": np.array(leaves["trace"]),
             "mean": np.array(leaves["mean"]), "n_samples": np.zeros(n_leaves, np.int32),
             "cov": np.full((n_leaves, 2, 3, 3), np.nan, np.float32)},
            np.array(roots), size)


def _fanelli_tree_count(folder: Path, prefix: str) -> int:
    cfg = folder / "config.txt"
    if cfg.is_file():
        lines = [line.strip() for line in cfg.read_text().splitlines()]
        for i, line in enumerate(lines[:-1]):
            if line.lower().startswith("#trees_no"):
                try:
                    return int(lines[i + 1])
                except ValueError:
                    break
    count = len(list(folder.glob(f"{prefix}*.tree")))
    if count == 0:
        raise DataError(f"{folder} holds no {prefix}NNN.tree files: pass the folder of "
                        "Fanelli's trees")
    return count


def _read_fanelli_tree(path: Path, nodes: dict[str, list], leaves: dict[str, list],
                       roots: list[int]) -> tuple[int, int]:
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise DataError(f"cannot read tree {path}: {exc.strerror}") from None
    try:
        width, height = (int(v) for v in lines[0].split()[:2])
    except (IndexError, ValueError):
        raise DataError(f"{path}:1: expected 'patch_width patch_height'") from None
    base = len(nodes["left"])
    roots.append(base)
    stack: list[int] = []   # split nodes waiting for their right child
    pending_left: list[bool] = []
    for number, line in enumerate(lines[1:], start=2):
        tokens = line.split()
        if not tokens:
            continue
        index = len(nodes["left"])
        try:
            is_split, is_leaf = int(tokens[1]), int(tokens[2])
            if is_split:
                th = float(tokens[3])
                channel = int(tokens[4])
                rect = [int(v) for v in tokens[5:13]]
                if channel != 0 or len(rect) != 8:
                    raise ValueError
            elif is_leaf:
                values = [float(v) for v in tokens[3:11]]
                if len(values) != 8:
                    raise ValueError
            else:
                raise ValueError
        except (IndexError, ValueError):
            raise DataError(f"{path}:{number}: not a split 'depth 1 0 th 0 x1 y1 w1 h1 x2 y2 "
                            "w2 h2' nor a leaf 'depth 0 1 p trace m0..m5'") from None
        if stack:
            parent = stack[-1]
            if pending_left[-1]:
                nodes["left"][parent] = index
                pending_left[-1] = False
            else:
                nodes["right"][parent] = index
                stack.pop()
                pending_left.pop()
        elif index != base:
            raise DataError(f"{path}:{number}: a node after the tree is complete")
        nodes["left"].append(-1)
        nodes["right"].append(-1)
        if is_split:
            nodes["rects"].append(rect)
            nodes["threshold"].append(th)
            nodes["leaf"].append(-1)
            stack.append(index)
            pending_left.append(True)
        else:
            nodes["rects"].append([0] * 8)
            nodes["threshold"].append(0.0)
            nodes["leaf"].append(len(leaves["p_head"]))
            leaves["p_head"].append(values[0])
            leaves["trace"].append(values[1])
            leaves["mean"].append(values[2:8])
    if stack or len(nodes["left"]) == base:
        raise DataError(f"{path}: the tree ends before all its nodes are read (truncated)")
    return width, height
