"""The dataset kinds frog ships, registered with the ``frog eval`` registry in recognition order.

Importing this module registers them. It is the one place that knows every kind, so that the
registry (:mod:`frogcli.evaluation.datasets`) imports none of the modules that build on it;
it is imported only where a dataset is recognised (``frog eval`` imports it when it runs, so
``frog --help`` stays fast).

Order matters: tracking sequences before chessboard pairs (a generated sequence has left/ +
right/ like chessboard pairs), face folders (images with landmark files) before bare person
window folders.
"""

from __future__ import annotations

from frogcli.evaluation import calibration, faces, headpose, stereo, tracking, windows
from frogcli.evaluation.datasets import DatasetKind, register_kind

BUILTIN_KINDS: tuple[DatasetKind, ...] = (
    headpose.DATASET_KIND,
    tracking.DATASET_KIND,
    calibration.DATASET_KIND,
    faces.DATASET_KIND,
    stereo.DATASET_KIND,
    windows.ORIENTATION_DATASET_KIND,
    windows.WINDOWS_DATASET_KIND,
)

for _kind in BUILTIN_KINDS:
    register_kind(_kind)
