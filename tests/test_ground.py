"""Ground plane: recovery on synthetic floors (noise, holes, people, walls), markers, maps,
files, and `frog ground-plane`."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from frogcli.config import config_to_dict, default_config_path
from frogcli.errors import ArtefactError, DataError
from frogcli.geometry.ground import (
    GroundCamera,
    GroundConfig,
    floor_axes,
    ground_from_disparity,
    ground_from_floor_points,
    ground_from_markers,
)
from frogcli.io.ground import read_ground, write_ground
from frogcli.io.rig import write_rig
from frogcli.synth.ground import (
    Box,
    FloorScene,
    degrade,
    render_disparity,
    render_pair,
    synthetic_rig,
    true_plane,
)
from tests.cli_helpers import assert_one_line_error, run

CAMERA = GroundCamera(500.0, 320.0, 240.0, 0.12, 640, 480)

POSES = [(1.2, 10.0, 0.0), (0.8, 3.0, 2.0), (2.0, 25.0, -4.0), (1.5, 15.0, 1.0)]


@pytest.mark.parametrize("height, pitch, roll", POSES)
def test_plane_from_noisy_disparity(height: float, pitch: float, roll: float) -> None:
    scene = FloorScene(height_m=height, pitch_deg=pitch, roll_deg=roll)
    rng = np.random.default_rng(int(height * 10 + pitch))
    disp = degrade(render_disparity(scene, CAMERA), noise_px=0.3, hole_share=0.15, rng=rng)
    plane = ground_from_disparity([disp], CAMERA)
    truth = true_plane(scene, CAMERA)
    assert abs(plane.camera_height - height) < 0.01 * height
    assert abs(np.degrees(plane.pitch) - pitch) < 0.2
    assert abs(np.degrees(plane.roll) - roll) < 0.2
    assert np.degrees(np.arccos(min(1.0, float(plane.normal @ truth.normal)))) < 0.2


def test_many_frames_and_crowds() -> None:
    crowd = tuple(Box(x, y) for x in (-2.0, -1.0, 0.0, 1.0, 2.0) for y in (3.0, 4.5))
    scene = FloorScene(height_m=1.1, pitch_deg=12.0, boxes=crowd, wall_y_m=8.0)
    rng = np.random.default_rng(5)
    clean = render_disparity(scene, CAMERA)
    frames = [degrade(clean, 0.4, 0.2, rng) for _ in range(3)]
    plane = ground_from_disparity(frames, CAMERA)
    assert abs(plane.camera_height - 1.1) < 0.011
    assert abs(np.degrees(plane.pitch) - 12.0) < 0.2
    assert plane.stats["frames"] == 3


def test_no_floor_visible() -> None:
    wall = FloorScene(pitch_deg=0.0, wall_y_m=2.5, boxes=())
    disp = degrade(render_disparity(wall, CAMERA), 0.3, 0.0, np.random.default_rng(0))
    with pytest.raises(DataError, match="no floor visible"):
        ground_from_disparity([disp], CAMERA)
    with pytest.raises(DataError, match="640x480"):
        ground_from_disparity([disp[:100]], CAMERA)


def _floor_markers(scene: FloorScene, noise: float, rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    truth = true_plane(scene, CAMERA)
    origin, right, forward = floor_axes(truth)
    floor = np.array([(x, y) for x in (-0.5, 0.0, 0.3) for y in (2.0, 3.5, 5.0)])
    points = origin + floor[:, :1] * right + floor[:, 1:] * forward
    u, v = truth.project(points)
    image = np.stack([u, v], axis=1) + rng.normal(0, noise, (len(floor), 2))
    return image, floor, points


@pytest.mark.parametrize("height, pitch, roll", POSES)
def test_markers_exact(height: float, pitch: float, roll: float) -> None:
    scene = FloorScene(height_m=height, pitch_deg=pitch, roll_deg=roll)
    image, floor, points = _floor_markers(scene, 0.0, np.random.default_rng(0))
    plane = ground_from_markers(image, floor, CAMERA)
    assert plane.camera_height == pytest.approx(height, abs=1e-6)
    assert np.degrees(plane.pitch) == pytest.approx(pitch, abs=1e-5)
    assert np.degrees(plane.roll) == pytest.approx(roll, abs=1e-5)
    noisy, _, _ = _floor_markers(scene, 0.3, np.random.default_rng(1))
    rough = ground_from_markers(noisy, floor, CAMERA)
    assert abs(rough.camera_height - height) < 0.01 * height
    from_points = ground_from_floor_points(points, CAMERA)
    assert from_points.camera_height == pytest.approx(height, abs=1e-9)
    with pytest.raises(DataError, match="at least 4"):
        ground_from_markers(image[:3], floor[:3], CAMERA)
    with pytest.raises(DataError, match="collinear"):
        ground_from_floor_points(points[[0, 1, 2]], CAMERA)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.5, 3.0), st.floats(-5.0, 40.0), st.floats(-10.0, 10.0),
       st.floats(-3.0, 3.0), st.floats(1.0, 20.0))
def test_maps_round_trip(height: float, pitch: float, roll: float, x: float, z: float
                         ) -> None:
    plane = true_plane(FloorScene(height_m=height, pitch_deg=pitch, roll_deg=roll), CAMERA)
    u, v = plane.ground_to_image(x, z)
    back_x, back_z = plane.foot_to_ground(u, v)
    assert back_x == pytest.approx(x, rel=1e-6, abs=1e-6)
    assert back_z == pytest.approx(z, rel=1e-6)
    foot, head = plane.row_of_person(1.75, z, x)
    assert foot == pytest.approx(v, abs=1e-6)
    origin, _, forward = floor_axes(plane)
    foot_point = np.array([x, (plane.d - plane.normal[0] * x - plane.normal[2] * z)
                           / plane.normal[1], z])
    head_point = foot_point - 1.75 * plane.normal
    # A person ahead of the camera's foot point, head in front of the image plane.
    assume((foot_point - origin) @ forward > 0.2 and head_point[2] > 0.1)
    assert head < foot
    # The floor's disparity at the foot point is f B / Z.
    assert plane.floor_disparity(u, v) == pytest.approx(CAMERA.focal_px * CAMERA.baseline_m / z,
                                                        rel=1e-6)


def test_above_horizon_has_no_ground() -> None:
    plane = true_plane(FloorScene(pitch_deg=5.0), CAMERA)
    x, z = plane.foot_to_ground(320.0, 0.0)
    assert np.isnan(x) and np.isnan(z)


def test_ground_file_round_trip(tmp_path: Path) -> None:
    plane = true_plane(FloorScene(height_m=1.3, pitch_deg=8.0, roll_deg=1.0), CAMERA)
    write_ground(tmp_path / "g.yaml", plane)
    back = read_ground(tmp_path / "g.yaml")
    np.testing.assert_allclose(back.normal, plane.normal)
    assert back.d == pytest.approx(plane.d) and back.camera == plane.camera
    data = yaml.safe_load((tmp_path / "g.yaml").read_text())
    assert data["pitch_deg"] == pytest.approx(8.0) and data["roll_deg"] == pytest.approx(1.0)
    (tmp_path / "bad.yaml").write_text("frog_format: stereo-rig\n")
    with pytest.raises(ArtefactError, match="not a ground-plane file"):
        read_ground(tmp_path / "bad.yaml")


def test_shipped_yaml_equals_dataclass_defaults() -> None:
    shipped = yaml.safe_load(default_config_path("ground").read_text())
    assert shipped == config_to_dict(GroundConfig())


# --- the command -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def rig_and_pairs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("ground")
    write_rig(root / "rig.yaml", synthetic_rig(CAMERA))
    scene = FloorScene(height_m=1.2, pitch_deg=10.0)
    pairs = root / "pairs"
    pairs.mkdir()
    left, right, _ = render_pair(scene, CAMERA, seed=0)
    cv2.imwrite(str(pairs / "left01.png"), left)
    cv2.imwrite(str(pairs / "right01.png"), right)
    wall = root / "wall"
    wall.mkdir()
    left, right, _ = render_pair(FloorScene(pitch_deg=0.0, wall_y_m=2.5, boxes=()), CAMERA)
    cv2.imwrite(str(wall / "left01.png"), left)
    cv2.imwrite(str(wall / "right01.png"), right)
    small = root / "small"
    small.mkdir()
    cv2.imwrite(str(small / "left01.png"), left[:240, :320])
    cv2.imwrite(str(small / "right01.png"), right[:240, :320])
    image, floor, _ = _floor_markers(scene, 0.0, np.random.default_rng(0))
    (root / "markers.yaml").write_text(yaml.safe_dump({"markers": [
        {"u": float(u), "v": float(v), "x": float(x), "y": float(y)}
        for (u, v), (x, y) in zip(image, floor, strict=True)]}))
    (root / "on-floor.yaml").write_text(yaml.safe_dump({"markers": [
        {"u": float(u), "v": float(v)} for u, v in image]}))
    return {"root": root, "rig": root / "rig.yaml", "pairs": pairs, "wall": wall,
            "small": small, "markers": root / "markers.yaml",
            "on_floor": root / "on-floor.yaml"}


def test_command_from_disparity(rig_and_pairs, tmp_path: Path) -> None:
    out = tmp_path / "ground.yaml"
    result = run("ground-plane", "--rig", rig_and_pairs["rig"], "--stereo-dir",
                 rig_and_pairs["pairs"], "-o", out, "--preview", "--max-disparity", 64,
                 "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["camera_height_m"] == pytest.approx(1.2, rel=0.01)
    assert data["pitch_deg"] == pytest.approx(10.0, abs=0.2)
    assert read_ground(out).source == "disparity"
    preview = cv2.imread(str(tmp_path / "ground.preview.png"))
    assert preview.shape == (480, 640, 3)
    assert_one_line_error(run("ground-plane", "--rig", rig_and_pairs["rig"], "--stereo-dir",
                              rig_and_pairs["pairs"], "-o", out), "already exists")


def test_command_from_markers(rig_and_pairs, tmp_path: Path) -> None:
    out = tmp_path / "g.yaml"
    result = run("ground-plane", "--rig", rig_and_pairs["rig"], "--markers",
                 rig_and_pairs["markers"], "-o", out, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["camera_height_m"] == pytest.approx(1.2, abs=1e-6)
    assert data["source"] == "markers"
    tri = run("ground-plane", "--rig", rig_and_pairs["rig"], "--markers",
              rig_and_pairs["on_floor"], "--stereo-dir", rig_and_pairs["pairs"],
              "--max-disparity", 64, "-o", tmp_path / "t.yaml", "--json")
    assert tri.exit_code == 0, tri.output
    assert json.loads(tri.stdout)["camera_height_m"] == pytest.approx(1.2, rel=0.01)


@pytest.mark.parametrize("case, fragments", [
    ("wall", ["no floor visible"]),
    ("small", ["320x240", "640x480"]),
    ("on_floor_alone", ["--stereo-dir"]),
    ("nothing", ["--markers", "--stereo-dir"]),
])
def test_command_bad_input(rig_and_pairs, tmp_path: Path, case: str, fragments: list[str]
                           ) -> None:
    out = tmp_path / "g.yaml"
    args: list[object] = ["ground-plane", "--rig", rig_and_pairs["rig"], "-o", out,
                          "--max-disparity", 64]
    if case in ("wall", "small"):
        args += ["--stereo-dir", rig_and_pairs[case], "--preview"]
    elif case == "on_floor_alone":
        args += ["--markers", rig_and_pairs["on_floor"]]
    assert_one_line_error(run(*args), *fragments)
    assert not list(tmp_path.iterdir())


def test_command_warns_on_unrectified_pairs(rig_and_pairs, tmp_path: Path) -> None:
    pairs = tmp_path / "pairs"
    pairs.mkdir()
    left = cv2.imread(str(rig_and_pairs["pairs"] / "left01.png"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(rig_and_pairs["pairs"] / "right01.png"), cv2.IMREAD_GRAYSCALE)
    cv2.imwrite(str(pairs / "left01.png"), left)
    cv2.imwrite(str(pairs / "right01.png"), np.roll(right, 8, axis=0))
    result = run("ground-plane", "--rig", rig_and_pairs["rig"], "--stereo-dir", pairs,
                 "--rectified", "-o", tmp_path / "g.yaml", "--max-disparity", 64)
    # the warning names the cause, then the junk disparity fails as one error line
    assert result.exit_code == 2, result.output
    stderr = " ".join(result.stderr.split())
    assert "does not look rectified" in stderr
    assert "error: no floor visible" in stderr and "Traceback" not in result.output
    assert not (tmp_path / "g.yaml").exists()


def test_demo_scene_writer(tmp_path: Path) -> None:
    from frogcli.io.ground import read_markers
    from frogcli.io.pfm import read_pfm
    from frogcli.io.rig import read_rig
    from frogcli.synth.ground import write_floor_scene

    folder = write_floor_scene(tmp_path / "floor")
    rig = read_rig(folder / "rig.yaml")
    camera = GroundCamera.from_rig(rig)
    assert camera == GroundCamera(500.0, 320.0, 240.0, 0.12, 640, 480)
    markers = read_markers(folder / "markers.yaml")
    assert markers.floor is not None
    plane = ground_from_markers(markers.image, markers.floor, camera)
    assert plane.camera_height == pytest.approx(1.2, abs=1e-6)
    assert read_pfm(folder / "disparity.pfm").shape == (480, 640)
    assert (folder / "pairs" / "left01.png").is_file()
