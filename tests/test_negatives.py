"""Negative sources of the orientation experts (folders, person-free strips of annotated
sequences, generated streets), people pasted onto backgrounds, and the per-source miss rates
of `frog eval` and of the training's validation."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from frogcli.config import load_config
from frogcli.errors import DataError
from frogcli.features.hog import WindowConvention
from frogcli.pipelines.train_experts import (
    CompositeSection,
    DataSection,
    ExpertsConfig,
    SplitSection,
    composite_people,
    is_grey,
    load_negative_sources,
    paste_person,
    person_free_strips,
    street_backgrounds,
)
from frogcli.synth.people import clutter_images, person_windows, write_peds_folders
from tests.cli_helpers import assert_one_line_error, run


def _mot_sequence(root: Path, frames: dict[int, list[tuple[float, float, float, float]]],
                  size: tuple[int, int] = (200, 100)) -> Path:
    """A MOTChallenge folder whose frame k has pixel value k (every channel), and ``frames``'
    boxes in its gt.txt (frame numbers from the file names, img1/ as seqinfo.ini says)."""
    (root / "img1").mkdir(parents=True)
    (root / "gt").mkdir()
    (root / "seqinfo.ini").write_text("[Sequence]\nname=t\nimDir=img1\nseqLength=3\n")
    lines = []
    for number, boxes in frames.items():
        cv2.imwrite(str(root / "img1" / f"{number:06d}.png"),
                    np.full((size[1], size[0], 3), number, np.uint8))
        lines += [f"{number},{i + 1},{x},{y},{w},{h},1,1,1" for i, (x, y, w, h) in
                  enumerate(boxes)]
    (root / "gt" / "gt.txt").write_text("\n".join(lines) + "\n")
    return root


def test_person_free_strips_by_hand(tmp_path: Path) -> None:
    """Frame 1: a box at x 60..80 widened by 0.25 * 20 = 5 px -> columns 55..85 taken:
    strips 0..55 and 85..200. Frame 2: boxes at 10..30 (-> 5..35) and 100..140 (-> 90..150):
    free 0..5 (too narrow), 35..90 and 150..200 (50 >= 48). Frame 3 has no box: the whole
    frame. A box reaching past the image takes the columns inside it only."""
    seq = _mot_sequence(tmp_path / "seq", {1: [(60, 10, 20, 60)],
                                           2: [(10, 0, 20, 50), (100, 5, 40, 80)],
                                           3: [], 4: [(-30, 0, 20, 90)]})
    strips, frames = person_free_strips(seq, dilation=0.25, min_width=48)
    widths = [s.shape[1] for s in strips]
    assert frames == ["000001.png", "000001.png", "000002.png", "000002.png", "000003.png",
                      "000004.png"]
    assert widths == [55, 115, 55, 50, 200, 200 - 0]
    assert [int(s[0, 0, 0]) for s in strips] == [1, 1, 2, 2, 3, 4]
    assert all(s.shape[0] == 100 for s in strips)
    # the box at x -30..-10 widened to -35..-5 covers no column: frame 4 whole
    strips, _ = person_free_strips(seq, dilation=1.0, min_width=48)
    # frame 1: 60 - 20 = 40 .. 80 + 20 = 100 -> 0..40 (too narrow) and 100..200
    assert [s.shape[1] for s in strips][:1] == [100]


def test_person_free_strips_needs_ground_truth(tmp_path: Path) -> None:
    seq = _mot_sequence(tmp_path / "seq", {1: []})
    (seq / "gt" / "gt.txt").unlink()
    with pytest.raises(DataError, match=r"gt\.txt"):
        person_free_strips(seq)


def _config(root: Path, *sets: str) -> ExpertsConfig:
    return load_config(ExpertsConfig, "experts", None, [f"data.root={root}", *sets])


def test_sources_split_by_image_and_missing_extras_skipped(tmp_path: Path) -> None:
    """Each source is split alone with the same rule, so the primary folder's split does
    not change when sources are added; an absent extra source is skipped; frames of a
    sequence stay together."""
    write_peds_folders(tmp_path, n_per_orientation=2, n_negatives=8, seed=0)
    grey = tmp_path / "grey"
    grey.mkdir()
    for i, image in enumerate(clutter_images(12, 5)):
        cv2.imwrite(str(grey / f"g{i:02d}.png"), cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
    _mot_sequence(tmp_path / "seq", {k: [(60, 10, 20, 60)] for k in range(1, 9)})
    alone = load_negative_sources(_config(tmp_path, "data.extra_negatives=[]",
                                          "data.street_negatives=0"))
    both = load_negative_sources(_config(tmp_path, "data.extra_negatives=[grey,seq,absent]",
                                         "data.street_negatives=0"))
    assert [s.name for s in alone] == ["negatives"]
    assert [s.name for s in both] == ["negatives", "grey", "seq"]
    for part in ("fit", "calib", "val"):
        a, b = getattr(alone[0], part), getattr(both[0], part)
        assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    split = SplitSection()
    grey_source, seq_source = both[1], both[2]
    assert (len(grey_source.fit), len(grey_source.calib), len(grey_source.val)) == (
        12 - round(12 * split.neg_val_fraction) - round(12 * split.neg_calib_fraction),
        round(12 * split.neg_calib_fraction), round(12 * split.neg_val_fraction))
    assert all(is_grey(image) for image in grey_source.fit)
    # 8 frames x 2 strips; a frame's two strips are in the same part
    frames = [[int(s[0, 0, 0]) for s in getattr(seq_source, part)]
              for part in ("fit", "calib", "val")]
    for values in frames:
        assert all(values.count(v) == 2 for v in values)
    assert sorted(v for values in frames for v in set(values)) == list(range(1, 9))


def test_street_backgrounds_same_seed_same_images() -> None:
    a = street_backgrounds(2, seed=3, size=(160, 120))
    b = street_backgrounds(2, seed=3, size=(160, 120))
    c = street_backgrounds(1, seed=4, size=(160, 120))
    assert all(x.shape == (120, 160, 3) and x.dtype == np.uint8 for x in a)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], a[1]) and not np.array_equal(a[0], c[0])
    assert not is_grey(a[0])


def test_paste_person_by_hand() -> None:
    """A 30×80 crop with a mask that is 1 inside rows 10..70, columns 5..25 and 0 elsewhere,
    pasted without jitter onto a uniform background: the window is 106 = 2 * 53 px high
    (80 / 0.75 = 106.7 -> 53 wide); outside the pasted person it is the background, in the
    middle of it the crop's colour."""
    crop = np.full((80, 30, 3), (10, 200, 30), np.uint8)
    mask = np.zeros((80, 30), np.float32)
    mask[10:70, 5:25] = 1.0
    background = np.full((400, 300, 3), 120, np.uint8)
    rng = np.random.default_rng(0)
    window = paste_person(crop, mask, background, 0.75, CompositeSection(0, 0.0, 0.0), rng)
    assert window.shape == (106, 53, 3)
    scale = 106 * 0.75 / 80
    top = 53 - scale * 40
    left = 26.5 - scale * 15
    assert tuple(window[53, 26]) == (10, 200, 30)
    assert tuple(window[int(top + scale * 5), 26]) == (120, 120, 120)  # masked-out rows
    assert tuple(window[53, int(left + scale * 2)]) == (120, 120, 120)  # masked-out columns
    assert tuple(window[2, 2]) == (120, 120, 120)
    # jitter moves and scales the person, within its bounds
    moved = paste_person(crop, mask, background, 0.75, CompositeSection(0, 0.08, 0.04),
                         np.random.default_rng(1))
    rows = np.flatnonzero((moved != 120).any(axis=(1, 2)))
    height = rows[-1] - rows[0] + 1
    assert 60 * scale * 0.92 - 2 <= height <= 60 * scale * 1.08 + 2


def test_composite_people_labelled_tight_crops_on_colour_backgrounds(tmp_path: Path) -> None:
    """Only the labelled tight crops are pasted, ``copies`` times, flips added with their
    mirrored angles; grey backgrounds are not used (no colour one: nothing)."""
    from frogcli.pipelines.train_experts import load_experts_data

    write_peds_folders(tmp_path, n_per_orientation=3, n_negatives=4, seed=0)
    config = _config(tmp_path, "data.extra_negatives=[]", "data.street_negatives=0",
                     "split.calib_fraction=0.3")
    data = load_experts_data(config)
    colour = clutter_images(3, 7)
    out = composite_people(config, data.fit, colour, 2, np.random.default_rng(0))
    viper = ~np.char.startswith(data.fit.groups.astype(str), "inria:")
    n = int(viper[: len(data.fit) // 2].sum())
    assert len(out) == 2 * 2 * n
    assert out.windows.shape[1:] == (96, 48, 3)
    assert out.detail is not None and out.detail.shape[1:] == (192, 96, 3)
    half = len(out) // 2
    np.testing.assert_allclose(out.angles_deg[half:], np.mod(360 - out.angles_deg[:half], 360))
    np.testing.assert_array_equal(out.windows[half:], out.windows[:half, :, ::-1])
    grey = [cv2.cvtColor(cv2.cvtColor(c, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)
            for c in colour]
    assert len(composite_people(config, data.fit, grey, 2, np.random.default_rng(0))) == 0
    again = composite_people(config, data.fit, colour, 2, np.random.default_rng(0))
    np.testing.assert_array_equal(out.windows, again.windows)


def test_validate_reports_every_source(tmp_path: Path) -> None:
    """The validation's per-source numbers are each source's own: a stand-in model whose
    P(person) is the window's mean blue against two sources, one dark and one bright."""
    from frogcli.pipelines.train_experts import NegativeSource, _miss_rates

    class Mean:
        window = WindowConvention(48, 96)

        def person_probability(self, windows: np.ndarray) -> np.ndarray:
            return windows[..., 0].mean(axis=(1, 2)) / 255.0

    people = np.full(10, 0.5)
    dark = [np.full((200, 200, 3), 20, np.uint8)]
    bright = [np.full((200, 200, 3), 240, np.uint8)]
    assert _miss_rates(Mean(), people, None, dark, 500, 0)["miss_rate_fppw_1e-3"] == 0.0
    assert _miss_rates(Mean(), people, None, bright, 500, 0)["miss_rate_fppw_1e-3"] == 1.0
    assert NegativeSource("x", dark, [], bright).val is bright


@pytest.fixture(scope="module")
def tiny_experts(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("peds")
    write_peds_folders(root, n_per_orientation=12, n_negatives=8, seed=0)
    out = root / "experts.h5"
    result = run("train-experts", "-o", out, "--set", f"data.root={root}",
                 "--set", "train.random_negatives=600", "--set", "train.max_rounds=1",
                 "--set", "calibration.random_negatives=400", "--set",
                 "split.val_negatives=2000", "--set", "split.calib_fraction=0.3",
                 "--set", "train.orientation_learned_samples=20000",
                 "--set", "train.orientation_learned_centroids=32",
                 "--set", "data.street_negatives=2", "--set", "composite.copies=1",
                 "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    sources = report["validation"]["sources"]
    assert set(sources) <= {"negatives", "street"} and "negatives" in sources
    assert report["provenance"]["pasted_people"] > 0
    assert "composite_orientation_mae_deg" in report["validation"]
    return out


def test_eval_several_negative_folders(tiny_experts: Path, tmp_path: Path) -> None:
    """Each --negatives folder is reported alone and all of them pooled: the pooled count is
    the folders' sum, and with one folder twice its miss rates are that folder's."""
    people = tmp_path / "people"
    people.mkdir()
    for i, window in enumerate(person_windows(4, 11).windows):
        cv2.imwrite(str(people / f"p{i:02d}.png"), window)
    folders = []
    for name, seed in (("clutter", 21), ("grey", 22)):
        folder = tmp_path / name
        folder.mkdir()
        for i, image in enumerate(clutter_images(3, seed)):
            if name == "grey":
                image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
            cv2.imwrite(str(folder / f"n{i}.png"), image)
        folders.append(folder)
    out = tmp_path / "report"
    result = run("eval", "--dataset", people, "--negatives", folders[0], "--negatives",
                 folders[1], "--experts", tiny_experts, "-o", out, "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert set(summary["sources"]) == {"clutter", "grey"}
    assert summary["n_negatives"] == sum(s["n_negatives"] for s in summary["sources"].values())
    single = json.loads(run("eval", "--dataset", people, "--negatives", folders[0],
                            "--experts", tiny_experts, "--json").stdout)
    assert "sources" not in single
    for key in ("miss_rate_fppw_1e-3", "miss_rate_fppw_1e-2", "auc"):
        assert summary["sources"]["clutter"][key] == single[key]
        assert min(s[key] for s in summary["sources"].values()) - 1e-9 <= summary[key] \
            <= max(s[key] for s in summary["sources"].values()) + 1e-9
    sources = {line.split(",")[-1] for line in
               (out / "miss_rate_fppw.csv").read_text().splitlines()[1:]}
    assert sources == {"all", "clutter", "grey"}
    assert_one_line_error(run("eval", "--dataset", people, "--negatives", folders[0],
                              "--negatives", tmp_path / "none", "--experts", tiny_experts),
                          "none")


def test_data_section_checks() -> None:
    from frogcli.errors import ConfigError

    with pytest.raises(ConfigError, match="frame_dilation"):
        DataSection(frame_dilation=-1)
    with pytest.raises(ConfigError, match="composite"):
        CompositeSection(copies=-1)
