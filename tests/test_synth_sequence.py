"""Generated stereo pedestrian sequences: layout, geometry, disparity, masks, visibility,
determinism, orientations and `frog synth stereo-sequence`."""

from __future__ import annotations

import configparser
import csv
import itertools
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import typer
import yaml
from typer.testing import CliRunner

from frogcli.commands import synth as synth_cmd
from frogcli.config import config_to_dict, default_config_path, load_config
from frogcli.geometry.disparity import compute_disparity
from frogcli.io.ground import read_ground
from frogcli.io.rig import read_rig
from frogcli.synth.people import write_peds_folders
from frogcli.synth.sequence import (
    StaticView,
    StereoSequenceConfig,
    Walker,
    person_mask,
    render_people,
    rig_pose,
    sequence_camera,
    write_stereo_sequence,
)
from tests.cli_helpers import assert_one_line_error

SIZE = (320, 240)
FRAMES = 6


@pytest.fixture(scope="module")
def people(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_peds_folders(tmp_path_factory.mktemp("peds"), 6, 1, seed=0)["viper"]


@pytest.fixture(scope="module")
def seq(people: Path, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("seq") / "seq01"
    return write_stereo_sequence(people, out, FRAMES, 3, SIZE)


def _frames(path: Path) -> list[dict]:
    return [json.loads(line) for line in (path / "gt" / "people.jsonl").read_text().splitlines()]


def _labels(people: Path) -> dict[str, float]:
    with open(people / "labels.csv", newline="") as fh:
        return {row["file"]: float(row["orientation_deg"]) for row in csv.DictReader(fh)}


def test_layout_and_formats(seq) -> None:
    path = seq.path
    names = [f"{i:06d}.png" for i in range(1, FRAMES + 1)]
    assert sorted(p.name for p in (path / "left").iterdir()) == names
    assert sorted(p.name for p in (path / "right").iterdir()) == names
    image = cv2.imread(str(path / "left" / names[0]))
    assert image.shape == (SIZE[1], SIZE[0], 3)
    rig = read_rig(path / "rig.yaml")
    assert rig.width == SIZE[0] and rig.height == SIZE[1]
    focal = 1000.0 * SIZE[0] / 1400
    assert rig.P1[0, 0] == pytest.approx(focal)
    assert -rig.P2[0, 3] / rig.P2[0, 0] == pytest.approx(0.2)
    plane = read_ground(path / "ground.yaml")
    assert plane.camera_height == pytest.approx(1.2)
    assert np.degrees(plane.pitch) == pytest.approx(4.0)
    assert np.degrees(plane.roll) == pytest.approx(0.0, abs=1e-9)
    ini = configparser.ConfigParser()
    ini.read(path / "seqinfo.ini")
    s = ini["Sequence"]
    assert (s["name"], s["imDir"], s["frameRate"], s["seqLength"], s["imWidth"], s["imHeight"],
            s["imExt"]) == ("seq01", "left", "10", str(FRAMES), "320", "240", ".png")
    rows = [line.split(",") for line in (path / "gt" / "gt.txt").read_text().splitlines()]
    assert rows and all(len(r) == 9 for r in rows)
    assert len(rows) == seq.boxes
    frames = _frames(path)
    assert [f["frame"] for f in frames] == list(range(1, FRAMES + 1))
    listed = {(f["frame"], p["id"]): p for f in frames for p in f["people"]}
    counted = 0
    for r in rows:
        frame, pid, conf, cls, vis = int(r[0]), int(r[1]), int(r[6]), int(r[7]), float(r[8])
        person = listed[(frame, pid)]
        assert [float(v) for v in r[2:6]] == pytest.approx(person["box"], abs=0.006)
        assert vis == pytest.approx(person["visibility"], abs=1e-4) and 0 <= vis <= 1
        assert cls == 1
        x, _, w, _ = person["box"]
        expected = int(vis >= 0.25 and 2.0 <= person["ground"][1] <= 25.0)
        assert conf <= expected  # conf 1 needs all three; mostly outside also gives 0
        if not (x >= 0 and x + w <= SIZE[0]):
            continue
        assert conf == expected  # fully inside horizontally: the rule is vis and depth only
        counted += conf
    assert counted > 0
    prov = json.loads((path / "gt" / "provenance.json").read_text())
    assert prov["seed"] == 3 and prov["counts"]["tracks"] == seq.tracks
    assert 0.2 <= prov["counts"]["occlusion_frame_share"] <= 1.0
    assert {c["id"] for c in prov["crops_used"]} == {p["id"] for f in frames for p in f["people"]}
    sources = [c["source"] for c in prov["crops_used"]]
    assert len(sources) == len(set(sources))  # one track per crop


def test_boxes_stand_on_the_plane(seq) -> None:
    plane = read_ground(seq.path / "ground.yaml")
    cam = plane.camera
    f = cam.focal_px
    checked = 0
    for frame in _frames(seq.path):
        for p in frame["people"]:
            x, y, w, h = p["box"]
            gx, gz = p["ground"]
            u, v = plane.ground_to_image(gx, gz)
            assert abs(float(v) - (y + h)) < 1.0
            # the upright billboard (crop aspect 27:72, no roll: along the camera's x axis)
            foot = cam.backproject(np.atleast_1d(u), np.atleast_1d(v),
                                   np.atleast_1d(plane.floor_disparity(u, v)))[0]
            half = np.array([p["height_m"] * 27 / 72 / 2, 0.0, 0.0])
            head = foot - p["height_m"] * plane.normal
            corners = np.stack([foot - half, foot + half, head - half, head + half])
            cu, _ = plane.project(corners)
            assert x == pytest.approx(cu.min(), abs=1.0)
            assert x + w == pytest.approx(cu.max(), abs=1.0)
            foot_row, head_row = plane.row_of_person(p["height_m"], gz, gx)
            assert abs(float(foot_row - head_row) - h) < 1.0
            if gz >= 3.0:  # nearer, the pitch makes the feet-to-head rows differ more
                assert h == pytest.approx(f * p["height_m"] / gz, rel=0.03)
            checked += 1
    assert checked >= FRAMES * 3


def _clear_person(seq) -> tuple[int, dict]:
    """The largest person fully inside the left image and not occluded."""
    best = None
    for frame in _frames(seq.path):
        for p in frame["people"]:
            x, y, w, h = p["box"]
            disparity = 228.57 * 0.2 / p["ground"][1]
            if (p["visibility"] > 0.97 and x - disparity > 2 and x + w < SIZE[0] - 2 and y > 2
                    and y + h < SIZE[1] - 2 and (best is None or h > best[1]["box"][3])):
                best = (frame["frame"], p)
    assert best is not None, "no unoccluded person inside the image"
    return best


def _torso_disparity(seq, person: dict) -> float:
    """f B / Z of the person's torso centre, from the plane (not from the renderer)."""
    plane = read_ground(seq.path / "ground.yaml")
    gx, gz = person["ground"]
    u, v = plane.ground_to_image(gx, gz)
    foot = plane.camera.backproject(np.atleast_1d(u), np.atleast_1d(v),
                                    np.atleast_1d(plane.floor_disparity(u, v)))[0]
    mid = foot - 0.45 * person["height_m"] * plane.normal
    return plane.camera.focal_px * plane.camera.baseline_m / mid[2]


def test_right_view_is_shifted_by_the_disparity(seq) -> None:
    frame, person = _clear_person(seq)
    left = cv2.imread(str(seq.path / "left" / f"{frame:06d}.png"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(seq.path / "right" / f"{frame:06d}.png"), cv2.IMREAD_GRAYSCALE)
    x, y, w, h = person["box"]
    expected = _torso_disparity(seq, person)
    r0, r1 = int(y + 0.3 * h), int(y + 0.6 * h)
    c0, c1 = int(x + 0.3 * w), int(np.ceil(x + 0.7 * w))
    patch = left[r0:r1, c0:c1].astype(np.float64)
    patch = (patch - patch.mean()) / patch.std()
    shifts = np.arange(0, int(expected) + 6)
    scores = []
    for s in shifts:
        other = right[r0:r1, c0 - s:c1 - s].astype(np.float64)
        scores.append(np.mean(patch * (other - other.mean()) / other.std()))
    k = int(np.argmax(scores))
    assert 0 < k < len(shifts) - 1
    a, b, c = scores[k - 1], scores[k], scores[k + 1]
    found = shifts[k] + 0.5 * (a - c) / (a - 2 * b + c)
    assert abs(found - expected) < 0.5
    assert scores[k] > 0.8


def test_disparity_of_a_person_agrees_with_compute_disparity(seq) -> None:
    frame, person = _clear_person(seq)
    left = cv2.imread(str(seq.path / "left" / f"{frame:06d}.png"))
    right = cv2.imread(str(seq.path / "right" / f"{frame:06d}.png"))
    disparity = compute_disparity(left, right)
    x, y, w, h = person["box"]
    core = disparity[int(y + 0.3 * h):int(y + 0.6 * h), int(x + 0.35 * w):int(x + 0.65 * w)]
    assert np.isfinite(core).mean() > 0.5
    assert abs(float(np.median(core[np.isfinite(core)])) - _torso_disparity(seq, person)) < 1.0


def _walker(crop: np.ndarray, x: float, y: float, height: float = 1.75) -> Walker:
    return Walker(1, crop.astype(np.float32), person_mask(crop), "c.png", False, 0.0, 0.0,
                  height, 1.0, np.array([x, y]))


def _blank_views(camera) -> tuple[StaticView, StaticView]:
    shape = (camera.height, camera.width)
    image = np.full((*shape, 3), 100.0, np.float32)
    depth = np.full(shape, np.inf, np.float32)
    return StaticView(image, depth), StaticView(image.copy(), depth.copy())


def test_mask_hides_the_crop_rectangle(people: Path) -> None:
    crop = cv2.imread(str(sorted(people.glob("*.png"))[0]))
    mask = person_mask(crop)
    h, w = mask.shape
    assert max(mask[0, 0], mask[0, -1], mask[-1, 0], mask[-1, -1]) < 0.01
    assert mask[int(0.35 * h), w // 2] > 0.99 and mask[int(0.8 * h), int(0.3 * w)] > 0.9
    assert 0.35 < mask.mean() < 0.8
    # drawn large on a flat grey: around the box corners only the background remains
    camera = sequence_camera(SIZE, StereoSequenceConfig().rig)
    bright = np.full_like(crop, 250)
    walker = _walker(bright, 0.0, 3.0)
    left, right = _blank_views(camera)
    img, _, truth = render_people(left, right, [walker], camera, rig_pose(
        StereoSequenceConfig().rig))
    x, y, bw, bh = truth[0].box
    for cx, cy in ((x + 1, y + 1), (x + bw - 2, y + 1), (x + 1, y + bh - 2),
                   (x + bw - 2, y + bh - 2)):
        assert img[int(cy), int(cx)] == pytest.approx([100, 100, 100], abs=1.0)
    assert img[int(y + 0.35 * bh), int(x + bw / 2)] == pytest.approx([250] * 3, abs=1.0)


def test_visibility_counts_occlusion_and_the_image_border(people: Path) -> None:
    crop = cv2.imread(str(sorted(people.glob("*.png"))[0]))
    rig = StereoSequenceConfig().rig
    camera = sequence_camera(SIZE, rig)
    pose = rig_pose(rig)
    left, right = _blank_views(camera)
    near, far = _walker(crop, 0.0, 5.0), _walker(crop, 0.05, 10.0)
    far.id = 2
    _, _, truth = render_people(left, right, [far, near], camera, pose)
    by_id = {t.walker.id: t for t in truth}
    assert by_id[1].visibility == pytest.approx(1.0)
    assert by_id[2].inside == pytest.approx(1.0)
    assert by_id[2].visibility < 0.2  # mostly behind the nearer person
    assert by_id[2].occluded == pytest.approx(1 - by_id[2].visibility, abs=1e-9)
    # feet on the left image edge: about half of the (symmetric) person is outside
    edge_x = -(camera.cx) * 6.0 / camera.focal_px
    _, _, truth = render_people(left, right, [_walker(crop, edge_x, 6.0)], camera, pose)
    assert truth[0].box[0] < 0 < truth[0].box[0] + truth[0].box[2]
    assert 0.4 < truth[0].visibility < 0.6
    assert truth[0].visibility == pytest.approx(truth[0].inside)


def test_same_seed_same_sequence(people: Path, tmp_path: Path) -> None:
    a = write_stereo_sequence(people, tmp_path / "a", 3, 11, (96, 72))
    b = write_stereo_sequence(people, tmp_path / "b", 3, 11, (96, 72))
    c = write_stereo_sequence(people, tmp_path / "c", 3, 12, (96, 72))
    for sub in ("left", "right"):
        for name in ("000001.png", "000003.png"):
            ia, ib, ic = (cv2.imread(str(x.path / sub / name)) for x in (a, b, c))
            assert np.array_equal(ia, ib)
            assert not np.array_equal(ia, ic)
    for name in ("gt/gt.txt", "gt/people.jsonl"):
        assert (a.path / name).read_text() == (b.path / name).read_text()
    assert (a.path / "gt/people.jsonl").read_text() != (c.path / "gt/people.jsonl").read_text()


def test_orientations_mirroring_and_walking(seq, people: Path) -> None:
    labels = _labels(people)
    prov = json.loads((seq.path / "gt" / "provenance.json").read_text())
    mirrored = 0
    for used in prov["crops_used"]:
        angle = labels[used["source"]]
        expected = (360.0 - angle) % 360.0 if used["mirrored"] else angle
        assert used["orientation_deg"] == pytest.approx(expected)
        mirrored += used["mirrored"]
    assert 0 < mirrored < len(prov["crops_used"])
    tracks: dict[int, list[tuple[int, dict]]] = {}
    for frame in _frames(seq.path):
        for p in frame["people"]:
            tracks.setdefault(p["id"], []).append((frame["frame"], p))
    speeds = []
    for steps in tracks.values():
        for (f0, p0), (f1, p1) in itertools.pairwise(steps):
            if f1 != f0 + 1:
                continue
            step = np.subtract(p1["ground"], p0["ground"])
            speeds.append(np.hypot(*step) * 10.0)
            # the walking direction keeps the orientation to the viewing ray
            phi = np.arctan2(*p0["ground"])
            rel = np.radians(p0["orientation_deg"]) - phi
            expected = np.array([np.sin(rel), -np.cos(rel)])
            assert step @ expected / np.hypot(*step) > np.cos(np.radians(4.0))
    assert speeds and 0.75 <= min(speeds) and max(speeds) <= 1.65


def test_config_file_matches_the_defaults() -> None:
    assert load_config(StereoSequenceConfig, "synth") == StereoSequenceConfig()
    data = yaml.safe_load(default_config_path("synth").read_text())
    assert data == config_to_dict(StereoSequenceConfig())


def _app() -> typer.Typer:
    app = typer.Typer()

    @app.callback()
    def _root() -> None:
        """frog (test app)"""

    synth_cmd.register(app)
    return app


def test_cli_writes_refuses_and_reports(people: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    app = _app()
    plain = tmp_path / "plain"
    plain.mkdir()
    for src in sorted(people.glob("*.png"))[:8]:
        shutil.copy(src, plain / src.name)
    out = tmp_path / "seq"
    args = ["synth", "stereo-sequence", "--people", str(plain), "-o", str(out), "--frames", "2",
            "--seed", "5", "--size", "96x72", "--people-count", "3-4", "--fps", "5"]
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    info = json.loads(result.stdout)
    assert info["frames"] == 2 and info["size"] == [96, 72] and info["tracks"] >= 3
    assert "frameRate=5" in (out / "seqinfo.ini").read_text()
    people_out = [p for f in _frames(out) for p in f["people"]]
    assert people_out and all(p["orientation_deg"] is None for p in people_out)
    assert_one_line_error(runner.invoke(app, args), str(out), "--force")
    assert runner.invoke(app, [*args, "--force", "--quiet"]).exit_code == 0
    empty = tmp_path / "empty"
    empty.mkdir()
    result = runner.invoke(app, ["synth", "stereo-sequence", "--people", str(empty), "-o",
                                 str(tmp_path / "x"), "--frames", "2", "--seed", "1"])
    assert_one_line_error(result, str(empty), "no image")
    assert not (tmp_path / "x").exists()
    result = runner.invoke(app, [*args[:-4], "--size", "96by72", "-o", str(tmp_path / "y")])
    assert_one_line_error(result, "--size", "WIDTHxHEIGHT")


def test_viper_crops(shared_data: Path, tmp_path: Path) -> None:
    viper = shared_data / "peds" / "viper-orientation"
    if not viper.is_dir():
        pytest.skip(f"{viper} not found")
    info = write_stereo_sequence(viper, tmp_path / "v", 4, 1, SIZE)
    assert info.crops_available == len(_labels(viper))
    assert 6 <= info.people_in_view[0] and info.people_in_view[2] <= 10
    labels = _labels(viper)
    for frame in _frames(info.path):
        for p in frame["people"]:
            angle = labels[p["source"]]
            assert p["orientation_deg"] == ((360 - angle) % 360 if p["mirrored"] else angle)
