"""CLI of the orientation experts: train-experts, classify, eval kinds, bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from frogcli.cli import app
from frogcli.features.hog import WindowConvention
from frogcli.models.experts import EXPERTS_FORMAT_VERSION
from frogcli.synth.people import clutter_images, person_windows, write_peds_folders
from tests.cli_helpers import assert_one_line_error, run

runner = CliRunner()
TINY_SET = ["--set", "train.random_negatives=600", "--set", "train.max_rounds=1",
            "--set", "calibration.random_negatives=400", "--set", "split.val_negatives=2000",
            "--set", "split.calib_fraction=0.3",
            "--set", "train.orientation_learned_samples=20000",
            "--set", "train.orientation_learned_centroids=32"]


def _one_line_error(result, *needles: str) -> None:
    assert result.exit_code == 2, result.output
    text = result.output.strip()
    assert "Traceback" not in text
    assert len(text.splitlines()) <= 2, text   # rich may wrap one long line
    for needle in needles:
        assert needle in " ".join(text.split()), text


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("peds")
    write_peds_folders(root, n_per_orientation=12, n_negatives=8, seed=0)
    return root


@pytest.fixture(scope="module")
def tiny_experts(tiny_data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("model") / "experts.h5"
    result = runner.invoke(app, ["train-experts", "-o", str(out), "--set",
                                 f"data.root={tiny_data}", *TINY_SET, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["validation"]["miss_rate_fppw_1e-2"] <= 0.5
    assert report["training"]["bootstrap_rounds"] == 1
    return out


@pytest.fixture
def windows_dir(tmp_path: Path) -> Path:
    folder = tmp_path / "windows"
    folder.mkdir()
    people = person_windows(4, 11)
    for i, w in enumerate(people.windows):
        big = cv2.resize(w, (64, 128)) if i % 2 else w     # any size of 1:2 window
        cv2.imwrite(str(folder / f"w{i:02d}.png"), big)
    return folder


def test_train_experts_writes_artefact(tiny_experts: Path) -> None:
    with h5py.File(tiny_experts) as h5:
        assert h5.attrs["frog_format"] == "orientation-experts"
        provenance = json.loads(h5.attrs["provenance"])
        assert provenance["fit_viper"] > 0
        assert "svm/coef" in h5


def test_train_experts_refuses_to_overwrite(tiny_experts: Path) -> None:
    before = tiny_experts.stat().st_mtime_ns
    result = runner.invoke(app, ["train-experts", "-o", str(tiny_experts)])
    _one_line_error(result, "already exists", "--force")
    assert tiny_experts.stat().st_mtime_ns == before


def test_train_experts_bad_data_root(tmp_path: Path) -> None:
    out = tmp_path / "x.h5"
    result = runner.invoke(app, ["train-experts", "-o", str(out), "--set",
                                 f"data.root={tmp_path / 'nowhere'}"])
    _one_line_error(result, "is not a folder")
    assert not out.exists()


def test_train_experts_bad_orientation_list(tiny_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "x.h5"
    listed = tmp_path / "mine.csv"
    listed.write_text("file,orientation_deg\nnot-a-crop.png,180\n", encoding="utf-8")
    for path, needle in ((tmp_path / "none.csv", "does not exist"),
                         (listed, "1 listed crop(s) are not in the set")):
        result = runner.invoke(app, ["train-experts", "-o", str(out), "--set",
                                     f"data.root={tiny_data}", "--set",
                                     f"data.inria_orientation={path}"])
        _one_line_error(result, needle)
        assert not out.exists()


def test_classify_json_and_pdf(tiny_experts: Path, windows_dir: Path) -> None:
    result = runner.invoke(app, ["classify", "--experts", str(tiny_experts), str(windows_dir),
                                 "--json", "--pdf"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert len(report["windows"]) == 16
    first = report["windows"][0]
    assert set(first["weights"]) == {"front", "right", "back", "left"}
    assert sum(first["pdf"]) == pytest.approx(1.0, abs=1e-6)
    assert first["orientation_deg"] == int(np.argmax(first["pdf"]))
    probs = [w["person_probability"] for w in report["windows"]]
    assert np.mean(np.asarray(probs) > 0.5) > 0.7


def test_classify_table(tiny_experts: Path, windows_dir: Path) -> None:
    result = runner.invoke(app, ["classify", "--experts", str(tiny_experts),
                                 str(windows_dir / "w00.png")])
    assert result.exit_code == 0, result.output
    assert "P(person)" in result.stdout


def test_classify_empty_image(tiny_experts: Path, tmp_path: Path) -> None:
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    result = runner.invoke(app, ["classify", "--experts", str(tiny_experts), str(empty)])
    _one_line_error(result, "empty.png", "0 bytes")


def test_classify_strict_rejects_wrong_aspect(tiny_experts: Path, tmp_path: Path) -> None:
    square = tmp_path / "square.png"
    cv2.imwrite(str(square), np.full((80, 80, 3), 127, np.uint8))
    result = runner.invoke(app, ["classify", "--experts", str(tiny_experts), str(square),
                                 "--strict"])
    _one_line_error(result, "square.png is 80x80, not a 1:2 window")
    relaxed = runner.invoke(app, ["classify", "--experts", str(tiny_experts), str(square)])
    assert relaxed.exit_code == 0, relaxed.output


def test_classify_other_format(tmp_path: Path, windows_dir: Path) -> None:
    other = tmp_path / "rig.h5"
    with h5py.File(other, "w") as h5:
        h5.attrs["frog_format"] = "stereo-rig"
        h5.attrs["frog_format_version"] = 1
    result = runner.invoke(app, ["classify", "--experts", str(other), str(windows_dir)])
    _one_line_error(result, "is a 'stereo-rig' artefact, expected 'orientation-experts'")
    not_h5 = tmp_path / "text.h5"
    not_h5.write_text("hello")
    result = runner.invoke(app, ["classify", "--experts", str(not_h5), str(windows_dir)])
    _one_line_error(result, "not an HDF5 artefact")


def test_classify_refuses_an_older_format(tiny_experts: Path, windows_dir: Path,
                                          tmp_path: Path) -> None:
    """One format per kind: a real artefact stamped version 4 is one line naming its
    version, the one this frog reads, and how to retrain."""
    old = tmp_path / "old.h5"
    shutil.copy(tiny_experts, old)
    with h5py.File(old, "r+") as h5:
        h5.attrs["frog_format_version"] = 4
    assert_one_line_error(run("classify", "--experts", old, windows_dir), str(old),
                          "'orientation-experts' format version 4",
                          f"reads version {EXPERTS_FORMAT_VERSION}",
                          "retrain with frog train-experts")


def test_eval_person_windows(tiny_experts: Path, windows_dir: Path, tmp_path: Path) -> None:
    negatives = tmp_path / "negs"
    negatives.mkdir()
    for i, image in enumerate(clutter_images(3, 21)):
        cv2.imwrite(str(negatives / f"n{i}.png"), image)
    out = tmp_path / "report"
    result = runner.invoke(app, ["eval", "--dataset", str(windows_dir), "--negatives",
                                 str(negatives), "--experts", str(tiny_experts), "-o", str(out),
                                 "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["kind"] == "person-windows"
    assert summary["n_positives"] == 16
    for key in ("miss_rate_fppw_1e-3", "miss_rate_fppw_1e-2", "auc",
                "daimler_miss_rate_fppw_1e-3", "daimler_miss_rate_fppw_1e-2"):
        assert 0.0 <= summary[key] <= 1.0
    assert (out / "miss_rate_fppw.png").stat().st_size > 1000
    assert (out / "miss_rate_fppw.csv").read_text().startswith("method,threshold,fppw")


class _ScoreInPixel:
    """A stand-in model whose P(person) of a window is its top-left blue value / 255."""

    window = WindowConvention(48, 96)

    def person_probability(self, windows: np.ndarray) -> np.ndarray:
        return windows[:, 0, 0, 0] / 255.0


def _hand_miss(pos: np.ndarray, neg: np.ndarray, fppw: float) -> float:
    """Miss rate at the lowest score threshold whose share of negatives at or above it
    is at most ``fppw``, counted window by window."""
    ok = [t for t in np.concatenate([pos, neg]) if np.mean(neg >= t) <= fppw]
    return float(np.mean(pos < min(ok))) if ok else 1.0


def test_evaluate_windows_known_answer() -> None:
    """Ten person windows scored 200 (six), 99, 60, 50 and 10, a hundred negatives scored
    0..99: at FPPW 1e-3 the four below 200 are missed, at 1e-2 (threshold 99, one negative
    at it) three, at 0.5 (threshold 50) one. OpenCV's Daimler detector on the same windows
    (people drawn on the positives, clutter on the negatives) gives the window-by-window
    count of its own scores."""
    from frogcli.evaluation.detection import daimler_scores
    from frogcli.evaluation.windows import evaluate_windows
    from frogcli.features.hog import HogFeatures, HogParams

    pos = person_windows(3, 5).windows[:10].copy()
    pos[:, 0, 0, 0] = [200] * 6 + [99, 60, 50, 10]
    clutter = clutter_images(4, 9, size=(240, 192))
    neg = np.stack([image[y:y + 96, x:x + 48] for image in clutter
                    for y in (0, 96) for x in range(0, 193, 16)][:100])
    neg[:, 0, 0, 0] = np.arange(100)
    ours, daimler = evaluate_windows(_ScoreInPixel(), pos, neg)
    assert ours.miss_at(1e-3) == pytest.approx(0.4)
    assert ours.miss_at(1e-2) == pytest.approx(0.3)
    assert ours.miss_at(0.5) == pytest.approx(0.1)
    hog = HogFeatures(_ScoreInPixel.window, HogParams())
    peer_pos, peer_neg = (daimler_scores(hog.compute(w)) for w in (pos, neg))
    assert daimler is not None
    for fppw in (0.01, 0.05, 0.2, 0.5):
        assert daimler.miss_at(fppw) == pytest.approx(_hand_miss(peer_pos, peer_neg, fppw))


def test_eval_person_windows_needs_negatives(tiny_experts: Path, windows_dir: Path) -> None:
    result = runner.invoke(app, ["eval", "--dataset", str(windows_dir), "--experts",
                                 str(tiny_experts)])
    _one_line_error(result, "--negatives")


def test_eval_orientation_labels(tiny_experts: Path, tiny_data: Path, tmp_path: Path) -> None:
    labelled = tmp_path / "labelled"
    shutil.copytree(tiny_data / "viper-orientation", labelled)
    out = tmp_path / "orient"
    result = runner.invoke(app, ["eval", "--dataset", str(labelled), "--experts",
                                 str(tiny_experts), "-o", str(out), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["kind"] == "orientation-labels"
    assert summary["n"] == 48
    assert summary["accuracy4"] > 0.5
    assert (out / "confusion.png").stat().st_size > 1000
    assert len((out / "orientation.csv").read_text().splitlines()) == 49


def test_eval_orientation_bad_labels(tiny_experts: Path, tiny_data: Path, tmp_path: Path) -> None:
    labelled = tmp_path / "labelled"
    shutil.copytree(tiny_data / "viper-orientation", labelled)
    labels = labelled / "labels.csv"
    lines = labels.read_text().splitlines()
    labels.write_text("\n".join([*lines[:3], "missing.png,999,1,90"]) + "\n")
    out = tmp_path / "orient"
    result = runner.invoke(app, ["eval", "--dataset", str(labelled), "--experts",
                                 str(tiny_experts), "-o", str(out)])
    _one_line_error(result, "line 4", "missing.png does not exist")
    assert not out.exists()
    labels.write_text("\n".join([lines[0], lines[1].rsplit(",", 1)[0] + ",east"]) + "\n")
    result = runner.invoke(app, ["eval", "--dataset", str(labelled), "--experts",
                                 str(tiny_experts)])
    _one_line_error(result, "orientation_deg 'east' is not a number")
