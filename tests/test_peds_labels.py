"""Orientation lists by file name (``with_orientations``), our INRIA annotation, and the
validation's orientation numbers per source."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from frogcli.errors import DataError
from frogcli.io.peds import INRIA_ORIENTATIONS, PersonWindows, inria_group, with_orientations


def _people(names: list[str]) -> PersonWindows:
    """Unlabelled INRIA-like people named ``names``."""
    n = len(names)
    return PersonWindows(np.zeros((n, 96, 48, 3), np.uint8),
                         np.asarray([inria_group(name) for name in names]), np.full(n, np.nan),
                         np.asarray(names))


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_with_orientations_sets_listed_crops_only(tmp_path: Path) -> None:
    people = _people(["crop1a.png", "crop1b.png", "crop2a.png"])
    labels = _write(tmp_path / "o.csv", "file,orientation_deg\ncrop1b.png,180\ncrop2a.png,-90\n")
    out = with_orientations(people, labels)
    np.testing.assert_array_equal(out.angles_deg[1:], [180.0, 270.0])  # angles mod 360
    assert np.isnan(out.angles_deg[0])
    assert np.isnan(people.angles_deg).all()  # the input is left as it was
    flipped = out.flipped()  # a mirror image faces the other side
    np.testing.assert_array_equal(flipped.angles_deg[1:], [180.0, 90.0])


def test_with_orientations_strict_needs_every_listed_crop(tmp_path: Path) -> None:
    people = _people(["crop1a.png"])
    labels = _write(tmp_path / "o.csv", "file,orientation_deg\ncrop1a.png,0\ncrop9z.png,90\n")
    with pytest.raises(DataError, match=r"o\.csv: 1 listed crop\(s\) are not in the set"):
        with_orientations(people, labels)
    assert with_orientations(people, labels, strict=False).angles_deg[0] == 0.0


@pytest.mark.parametrize(("text", "message"), [
    ("file,angle\ncrop1a.png,0\n", "lacks column"),
    ("file,orientation_deg\ncrop1a.png,front\n", "line 2: orientation_deg 'front'"),
    ("file,orientation_deg\n", "lists no crops"),
])
def test_with_orientations_bad_lists(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(DataError, match=message):
        with_orientations(_people(["crop1a.png"]), _write(tmp_path / "o.csv", text))
    with pytest.raises(DataError, match="does not exist"):
        with_orientations(_people(["crop1a.png"]), tmp_path / "missing.csv")


def test_shipped_inria_annotation_is_well_formed() -> None:
    with open(INRIA_ORIENTATIONS, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    names = [row["file"] for row in rows]
    angles = np.asarray([float(row["orientation_deg"]) for row in rows])
    assert len(rows) >= 300 and len(set(names)) == len(names)
    assert all(name.startswith(("crop", "person")) and name.endswith(".png") for name in names)
    assert set(np.unique(angles)) <= {0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0}
    # both faces of the body: it is there to break the orientation crops' camera confound
    assert min((angles == 0).sum(), (angles == 180).sum()) >= 100


@pytest.mark.shared_data
def test_shipped_inria_annotation_names_real_crops(shared_data: Path) -> None:
    from frogcli.features.hog import WindowConvention
    from frogcli.io.peds import read_inria_crops

    people = read_inria_crops(shared_data / "peds" / "inria-pos", WindowConvention())
    labelled = with_orientations(people, INRIA_ORIENTATIONS)  # strict: all listed exist
    assert (~np.isnan(labelled.angles_deg)).sum() >= 300


class _Fixed:
    """A model whose outputs are known: P(person) 0.9 for people, 0.1 for background, and
    every person facing the camera (0 deg)."""

    def __init__(self) -> None:
        from frogcli.features.hog import WindowConvention

        self.window = WindowConvention()

    def predict(self, windows: np.ndarray, detail: np.ndarray | None = None):
        from frogcli.models.experts import ExpertsOutput

        n = len(windows)
        return ExpertsOutput(np.full(n, 0.9), np.zeros(n), np.zeros((n, 4)), np.zeros((n, 360)))

    def person_probability(self, windows: np.ndarray) -> np.ndarray:
        return np.full(len(windows), 0.1)


def test_validation_reports_orientation_per_source() -> None:
    from frogcli.pipelines.train_experts import validate

    people = PersonWindows(np.zeros((4, 96, 48, 3), np.uint8),
                           np.asarray(["person:1", "person:2", "inria:crop1", "inria:crop2"]),
                           np.asarray([0.0, 90.0, 180.0, np.nan]),
                           np.asarray(["a.png", "b.png", "crop1a.png", "crop2a.png"]))
    val = validate(_Fixed(), people, [np.zeros((200, 200, 3), np.uint8)], 20, seed=0)
    assert val["orientation_mae_deg"] == pytest.approx(45.0)  # the two orientation crops
    assert val["inria_orientation_mae_deg"] == pytest.approx(180.0)  # the labelled INRIA one
    assert val["miss_rate_fppw_1e-3"] == 0.0
