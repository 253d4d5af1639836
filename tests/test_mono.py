"""A single camera: `frog calibrate --mono-dir`, camera files, the raw <-> pinhole maps, and
`frog ground-plane --camera` with the lens section of ground.yaml."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from frogcli.errors import ArtefactError, DataError
from frogcli.geometry.calibration import CalibrateConfig, pinhole_camera
from frogcli.geometry.camera import MonoCamera
from frogcli.geometry.ground import floor_axes
from frogcli.geometry.rig import DISTORTIONS
from frogcli.io.camera import read_camera, write_camera
from frogcli.io.ground import ground_to_dict, read_ground, write_ground
from frogcli.pipelines.calibrate import calibrate_camera_folder
from frogcli.synth.chessboard import default_rig, random_board_poses, render_view
from frogcli.synth.ground import FloorScene, true_plane
from tests.cli_helpers import assert_one_line_error, run

BOARD = (9, 6)
SQUARE = 0.025
# A wide-angle lens with the rational model (k1, k2, p1, p2, k3, k4, k5, k6), 640x480.
RATIONAL_K = np.array([[420.0, 0.0, 318.0], [0.0, 421.0, 243.0], [0.0, 0.0, 1.0]])
RATIONAL_D = np.array([-0.25, 0.08, 0.0008, -0.0005, -0.01, 0.05, -0.02, 0.005])


def _camera(distortion: str) -> MonoCamera:
    """A known camera of each lens model (the synthetic rigs' left cameras, and RATIONAL_*)."""
    if distortion == "rational":
        K, D = RATIONAL_K, RATIONAL_D
    else:
        truth = default_rig("fisheye" if distortion == "equidistant" else "pinhole")
        K, D = truth.K1, truth.D1
    size = (640, 480)
    return MonoCamera(DISTORTIONS[distortion][0], distortion, K, D, size,
                      pinhole_camera(distortion, K, D, size))


def _render_mono_set(model: str, n: int, folder: Path, seed: int) -> None:
    """``n`` chessboard views of the left camera of ``default_rig(model)``."""
    truth = default_rig(model)
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True)
    for i, (rvec, tvec) in enumerate(random_board_poses(n, truth, BOARD, SQUARE, rng)):
        image = render_view(truth.K1, truth.D1, truth.model, truth.image_size, BOARD, SQUARE,
                            rvec, tvec, noise_sigma=2.0, rng=rng)
        cv2.imwrite(str(folder / f"view{i:02d}.png"), image)


# --- calibration -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pinhole_set(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("mono")
    _render_mono_set("pinhole", 12, root / "views", seed=3)
    out = root / "camera.yaml"
    result = run("calibrate", "--mono-dir", root / "views", "--board", "9x6", "-o", out,
                 "--json")
    assert result.exit_code == 0, result.output
    return {"root": root, "views": root / "views", "out": out,
            "json": json.loads(result.stdout)}


def test_mono_calibration_recovers_the_camera(pinhole_set: dict) -> None:
    truth = default_rig("pinhole")
    data = pinhole_set["json"]
    assert data["model"] == "pinhole" and data["distortion"] == "plumb_bob"
    assert data["n_views_used"] == 12 and data["views_rejected"] == []
    assert set(data["cv_errors"]) == {"plumb_bob", "rational", "equidistant"}
    assert data["rms"] < 0.05
    assert data["image_size"] == [640, 480]
    K = np.array(data["K"])
    # Measured: fx, fy within 0.1 px (0.02 %), cx, cy within 0.13 px of the truth.
    assert K[0, 0] == pytest.approx(truth.K1[0, 0], rel=1e-3)
    assert K[1, 1] == pytest.approx(truth.K1[1, 1], rel=1e-3)
    assert K[0, 2] == pytest.approx(truth.K1[0, 2], abs=0.5)
    assert K[1, 2] == pytest.approx(truth.K1[1, 2], abs=0.5)
    # The lens itself: raw pixels over the image undistort where the true lens puts them.
    fitted = read_camera(pinhole_set["out"])
    true_lens = MonoCamera("pinhole", "plumb_bob", truth.K1, truth.D1, (640, 480),
                           fitted.pinhole)
    grid = np.stack(np.meshgrid(np.linspace(20, 620, 13), np.linspace(20, 460, 9)),
                    axis=-1).reshape(-1, 2)
    error = np.linalg.norm(fitted.undistort_points(grid) - true_lens.undistort_points(grid),
                           axis=1)
    assert error.max() < 0.5


def test_camera_file_reads_back(pinhole_set: dict, tmp_path: Path) -> None:
    data = pinhole_set["json"]
    camera = read_camera(pinhole_set["out"])
    np.testing.assert_allclose(camera.K, data["K"], rtol=1e-12)
    np.testing.assert_allclose(camera.D, data["D"], rtol=1e-12)
    assert camera.image_size == (640, 480) and camera.distortion == "plumb_bob"
    assert camera.pinhole.focal_px == pytest.approx(data["pinhole"]["focal_px"], rel=1e-12)
    assert camera.pinhole.baseline_m == 0.0
    assert camera.rms == pytest.approx(data["rms"])
    assert len(camera.views_used) == 12 and camera.board == BOARD
    assert camera.square_size == SQUARE
    fs = cv2.FileStorage(str(pinhole_set["out"]), cv2.FILE_STORAGE_READ)
    assert fs.getNode("frog_format").string() == "camera"
    np.testing.assert_allclose(fs.getNode("K").mat(), camera.K)
    fs.release()
    write_camera(tmp_path / "again.yaml", camera)
    again = read_camera(tmp_path / "again.yaml")
    assert again.pinhole == camera.pinhole
    np.testing.assert_array_equal(again.per_view_rms, camera.per_view_rms)
    assert_one_line_error(run("calibrate", "--mono-dir", pinhole_set["views"], "--board",
                              "9x6", "-o", pinhole_set["out"]), "already exists")


def test_pinhole_camera_sees_only_the_raw_image(pinhole_set: dict) -> None:
    """alpha 0: every pinhole pixel maps inside the raw image, and the pinhole image is as
    large as that allows (a border pixel lands on the raw border)."""
    camera = read_camera(pinhole_set["out"])
    w, h = camera.image_size
    t = np.linspace(0.0, 1.0, 200)
    border = np.vstack([np.c_[t * (w - 1), np.zeros_like(t)], np.c_[t * (w - 1), np.full_like(
        t, h - 1)], np.c_[np.zeros_like(t), t * (h - 1)], np.c_[np.full_like(t, w - 1),
                                                              t * (h - 1)]])
    raw = camera.distort_points(border)
    assert raw[:, 0].min() > -0.05 and raw[:, 0].max() < w - 1 + 0.05
    assert raw[:, 1].min() > -0.05 and raw[:, 1].max() < h - 1 + 0.05
    slack = min(raw[:, 0].min(), raw[:, 1].min(), w - 1 - raw[:, 0].max(),
                h - 1 - raw[:, 1].max())
    assert slack < 0.5


def test_mono_calibration_picks_fisheye(tmp_path: Path) -> None:
    truth = default_rig("fisheye")
    _render_mono_set("fisheye", 10, tmp_path / "views", seed=4)
    result = calibrate_camera_folder(tmp_path / "views", BOARD, SQUARE, CalibrateConfig())
    camera = result.camera
    assert camera.distortion == "equidistant" and camera.model == "fisheye"
    # Measured: fx, fy within 0.03 %, principal point within 0.04 px; held-out error 0.0155
    # px (rational 0.0155, within the tolerance, so the simpler fisheye wins; plumb_bob 0.30).
    assert camera.K[0, 0] == pytest.approx(truth.K1[0, 0], rel=1e-3)
    assert camera.K[1, 1] == pytest.approx(truth.K1[1, 1], rel=1e-3)
    assert np.abs(camera.K[:2, 2] - truth.K1[:2, 2]).max() < 0.3
    assert result.cv_errors["equidistant"] < 0.1 * result.cv_errors["plumb_bob"]


@pytest.fixture(scope="module")
def sample_left(tmp_path_factory: pytest.TempPathFactory, sample_pairs: Path) -> Path:
    """The left images of the shipped OpenCV sample pairs (real, 640x480) as a mono set."""
    folder = tmp_path_factory.mktemp("sample-left")
    for path in sorted(sample_pairs.glob("left*.jpg")):
        shutil.copy(path, folder / path.name)
    return folder


def test_real_left_camera_agrees_with_the_stereo_calibration(sample_left: Path,
                                                             sample_calibration) -> None:
    mono = calibrate_camera_folder(sample_left, BOARD, SQUARE, CalibrateConfig()).camera
    rig = sample_calibration.result.rig
    assert mono.distortion == rig.distortion
    # Measured: focal lengths within 0.1 % (533.45 / 534.00 px), principal point within
    # 0.55 px; the two lenses undistort the image's pixels within 0.85 px of each other
    # (median 0.58); RMS 0.164 px over all 13 views.
    assert mono.K[0, 0] == pytest.approx(rig.K1[0, 0], rel=3e-3)
    assert mono.K[1, 1] == pytest.approx(rig.K1[1, 1], rel=3e-3)
    assert np.abs(mono.K[:2, 2] - rig.K1[:2, 2]).max() < 1.5
    stereo_left = MonoCamera(rig.model, rig.distortion, rig.K1, rig.D1, rig.image_size,
                             mono.pinhole)
    grid = np.stack(np.meshgrid(np.linspace(40, 600, 8), np.linspace(40, 440, 6)),
                    axis=-1).reshape(-1, 2)
    error = np.linalg.norm(mono.undistort_points(grid) - stereo_left.undistort_points(grid),
                           axis=1)
    assert error.max() < 1.5
    assert mono.rms < 0.25 and not mono.views_rejected


# --- camera files from elsewhere ---------------------------------------------------------


def test_opencv_sample_camera_file(tmp_path: Path) -> None:
    """The names OpenCV's calibration sample writes: camera_matrix, distortion_coefficients."""
    truth = default_rig("pinhole")
    path = tmp_path / "out_camera_data.yml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("calibration_time", "Thu Dec 17 2026")
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", truth.K1)
    fs.write("distortion_coefficients", truth.D1.reshape(5, 1))
    fs.write("avg_reprojection_error", 0.21)
    fs.release()
    camera = read_camera(path)
    np.testing.assert_allclose(camera.K, truth.K1)
    np.testing.assert_allclose(camera.D, truth.D1)
    assert camera.distortion == "plumb_bob" and camera.rms == pytest.approx(0.21)
    assert camera.pinhole == pinhole_camera("plumb_bob", truth.K1, truth.D1, (640, 480))

    fisheye = default_rig("fisheye")
    path = tmp_path / "fisheye.yml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("fisheye_model", 1)
    fs.write("camera_matrix", fisheye.K1)
    fs.write("distortion_coefficients", fisheye.D1.reshape(4, 1))
    fs.release()
    assert read_camera(path).distortion == "equidistant"


def test_ros_camera_info_file(tmp_path: Path) -> None:
    path = tmp_path / "ros.yaml"
    path.write_text(yaml.safe_dump({
        "image_width": 640, "image_height": 480, "camera_name": "front",
        "camera_matrix": {"rows": 3, "cols": 3, "data": RATIONAL_K.ravel().tolist()},
        "distortion_model": "rational_polynomial",
        "distortion_coefficients": {"rows": 1, "cols": 8, "data": RATIONAL_D.tolist()},
        "projection_matrix": {"rows": 3, "cols": 4, "data": [0.0] * 12}}))
    camera = read_camera(path)
    assert camera.distortion == "rational"
    np.testing.assert_allclose(camera.K, RATIONAL_K)
    np.testing.assert_allclose(camera.D, RATIONAL_D)
    bad = tmp_path / "bad.yaml"
    bad.write_text(path.read_text().replace("rational_polynomial", "plumb_bob"))
    with pytest.raises(DataError, match="5 distortion coefficients, D has 8"):
        read_camera(bad)
    rig = tmp_path / "rig.yaml"
    rig.write_text("%YAML:1.0\n---\nfrog_format: stereo-rig\nfrog_format_version: 1\n")
    with pytest.raises(ArtefactError, match="not a camera"):
        read_camera(rig)


# --- raw <-> pinhole maps ----------------------------------------------------------------


@pytest.mark.parametrize("distortion", ["plumb_bob", "rational", "equidistant"])
def test_distort_inverts_undistort(distortion: str) -> None:
    camera = _camera(distortion)
    w, h = camera.image_size
    raw = np.stack(np.meshgrid(np.linspace(0, w - 1, 33), np.linspace(0, h - 1, 25)),
                   axis=-1).reshape(-1, 2)
    back = camera.distort_points(camera.undistort_points(raw))
    assert np.abs(back - raw).max() < 1e-3
    pinhole = camera.undistort_points(raw) * 0.9 + [0.05 * w, 0.05 * h]
    again = camera.undistort_points(camera.distort_points(pinhole))
    assert np.abs(again - pinhole).max() < 1e-3
    assert camera.undistort_points(np.zeros((0, 2))).shape == (0, 2)
    assert camera.distort_points(np.zeros((0, 2))).shape == (0, 2)


@pytest.mark.parametrize("distortion", ["plumb_bob", "rational", "equidistant"])
def test_undistortion_maps_agree_with_the_points(distortion: str) -> None:
    camera = _camera(distortion)
    map_x, map_y = camera.undistortion_maps(cv2.CV_32FC1)
    assert map_x.shape == (480, 640)
    v, u = np.mgrid[0:480:23, 0:640:29]
    pinhole = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)
    raw = np.stack([map_x[v, u].ravel(), map_y[v, u].ravel()], axis=1).astype(np.float64)
    # The map says where each pinhole pixel samples the raw image: distort_points's answer.
    assert np.abs(camera.distort_points(pinhole) - raw).max() < 1e-3
    assert np.abs(camera.undistort_points(raw) - pinhole).max() < 1e-3
    # A bright dot at a raw pixel lands, through the fixed-point maps, where
    # undistort_points says. Measured: 0.015-0.036 px (1/32 px fixed-point steps and bilinear
    # sampling) for plumb_bob and rational, up to 0.097 px in the fisheye's corner, where the
    # lens also stretches the dot unevenly and so moves its centroid.
    fixed = camera.undistortion_maps()
    assert fixed[0].dtype == np.int16
    yy, xx = np.mgrid[0:480, 0:640].astype(np.float64)
    for dot in ([100.3, 80.6], [320.0, 240.0], [560.7, 410.2]):
        image = 200.0 * np.exp(-((xx - dot[0]) ** 2 + (yy - dot[1]) ** 2) / (2 * 1.5**2))
        moved = cv2.remap(image.astype(np.float32), *fixed, cv2.INTER_LINEAR)
        where = camera.undistort_points(np.array([dot]))[0]
        r = 8
        cx, cy = np.rint(where).astype(int)
        patch = moved[cy - r:cy + r + 1, cx - r:cx + r + 1].astype(np.float64)
        py, px = np.mgrid[cy - r:cy + r + 1, cx - r:cx + r + 1]
        centroid = np.array([(patch * px).sum(), (patch * py).sum()]) / patch.sum()
        assert np.linalg.norm(centroid - where) < (0.15 if camera.model == "fisheye" else 0.05)


# --- the ground plane of a single camera -------------------------------------------------


def _raw_markers(camera: MonoCamera, scene: FloorScene, noise: float, seed: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Raw-image pixels of floor points of ``scene`` (projected through the true lens by
    OpenCV, independently of MonoCamera), and their floor positions (m)."""
    truth = true_plane(scene, camera.pinhole)
    origin, right, forward = floor_axes(truth)
    floor = np.array([(x, y) for x in (-1.0, 0.0, 0.8) for y in (2.0, 3.5, 6.0)])
    points = origin + floor[:, :1] * right + floor[:, 1:] * forward
    if camera.model == "fisheye":
        raw, _ = cv2.fisheye.projectPoints(points.reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                           camera.K, camera.D)
    else:
        raw, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), camera.K, camera.D)
    rng = np.random.default_rng(seed)
    return raw.reshape(-1, 2) + rng.normal(0.0, noise, (len(floor), 2)), floor


def _write_markers(path: Path, raw: np.ndarray, floor: np.ndarray | None) -> Path:
    items = [{"u": float(u), "v": float(v)} for u, v in raw]
    if floor is not None:
        for item, (x, y) in zip(items, floor, strict=True):
            item.update(x=float(x), y=float(y))
    path.write_text(yaml.safe_dump({"markers": items}))
    return path


@pytest.mark.parametrize("distortion, height, pitch, roll", [
    ("plumb_bob", 1.3, 12.0, 2.0), ("rational", 2.5, 25.0, -3.0), ("equidistant", 0.9, 5.0, 1.0)])
def test_ground_from_raw_markers(tmp_path: Path, distortion: str, height: float, pitch: float,
                                 roll: float) -> None:
    camera = _camera(distortion)
    write_camera(tmp_path / "camera.yaml", camera)
    scene = FloorScene(height_m=height, pitch_deg=pitch, roll_deg=roll)
    raw, floor = _raw_markers(camera, scene, 0.0, 0)
    markers = _write_markers(tmp_path / "markers.yaml", raw, floor)
    out = tmp_path / "ground.yaml"
    result = run("ground-plane", "--camera", tmp_path / "camera.yaml", "--markers", markers,
                 "-o", out, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["camera_height_m"] == pytest.approx(height, abs=1e-6)
    assert data["pitch_deg"] == pytest.approx(pitch, abs=1e-4)
    assert data["roll_deg"] == pytest.approx(roll, abs=1e-4)
    assert data["lens"]["distortion"] == distortion and data["camera"]["baseline_m"] == 0.0
    plane = read_ground(out)
    assert plane.lens is not None and plane.lens.pinhole == plane.camera
    # The plane maps the markers back: floor -> pinhole image -> raw image, and raw -> floor.
    origin, right, forward = floor_axes(plane)
    points = origin + floor[:, :1] * right + floor[:, 1:] * forward
    u, v = plane.ground_to_image(points[:, 0], points[:, 2])
    assert np.abs(plane.lens.distort_points(np.stack([u, v], axis=1)) - raw).max() < 1e-3
    x, z = plane.foot_to_ground(*plane.lens.undistort_points(raw).T)
    assert np.abs(x - points[:, 0]).max() < 1e-6 and np.abs(z - points[:, 2]).max() < 1e-6
    # Markers clicked with 0.3 px noise: the height within 1 %, the pitch within 0.3 deg.
    noisy, _ = _raw_markers(camera, scene, 0.3, 1)
    rough = run("ground-plane", "--camera", tmp_path / "camera.yaml", "--markers",
                _write_markers(tmp_path / "noisy.yaml", noisy, floor), "-o",
                tmp_path / "rough.yaml", "--json")
    rough_data = json.loads(rough.stdout)
    assert rough_data["camera_height_m"] == pytest.approx(height, rel=0.01)
    assert rough_data["pitch_deg"] == pytest.approx(pitch, abs=0.3)


def test_ground_preview_on_the_undistorted_image(pinhole_set: dict, tmp_path: Path) -> None:
    camera = read_camera(pinhole_set["out"])
    scene = FloorScene(height_m=1.3, pitch_deg=12.0)
    raw, floor = _raw_markers(camera, scene, 0.0, 0)
    markers = _write_markers(tmp_path / "markers.yaml", raw, floor)
    frame = pinhole_set["views"] / "view00.png"
    out = tmp_path / "ground.yaml"
    result = run("ground-plane", "--camera", pinhole_set["out"], "--markers", markers,
                 "--image", frame, "--preview", "-o", out)
    assert result.exit_code == 0, result.output
    preview = cv2.imread(str(tmp_path / "ground.preview.png"))
    undistorted = cv2.remap(cv2.imread(str(frame)), *camera.undistortion_maps(),
                            cv2.INTER_LINEAR)
    drawn = np.any(preview != undistorted, axis=2)
    assert preview.shape == (480, 640, 3) and 0.005 < drawn.mean() < 0.2
    # The grid is yellow (0, 255, 255) where drawn, the frame elsewhere.
    assert np.median(preview[drawn][:, 2]) > 150 and np.median(preview[drawn][:, 0]) < 100


def test_ground_file_with_lens_round_trips(tmp_path: Path) -> None:
    camera = _camera("rational")
    plane = replace(true_plane(FloorScene(height_m=1.4, pitch_deg=9.0), camera.pinhole),
                    lens=camera)
    write_ground(tmp_path / "g.yaml", plane)
    back = read_ground(tmp_path / "g.yaml")
    assert back.camera == plane.camera and back.d == pytest.approx(plane.d)
    np.testing.assert_allclose(back.normal, plane.normal)
    lens = back.lens
    assert lens is not None and lens.distortion == "rational" and lens.image_size == (640, 480)
    np.testing.assert_array_equal(lens.K, camera.K)
    np.testing.assert_array_equal(lens.D, camera.D)
    assert lens.pinhole == camera.pinhole
    data = yaml.safe_load((tmp_path / "g.yaml").read_text())
    assert data["frog_format_version"] == 2 and data["lens"]["image_width"] == 640
    assert data["frame"].startswith("pinhole camera")
    # A rig's plane has no lens section, and reads back without one.
    rig_plane = replace(plane, lens=None)
    assert "lens" not in ground_to_dict(rig_plane)
    write_ground(tmp_path / "rig.yaml", rig_plane)
    assert read_ground(tmp_path / "rig.yaml").lens is None


def test_version_1_ground_file_is_refused(tmp_path: Path) -> None:
    camera = _camera("plumb_bob")
    data = ground_to_dict(true_plane(FloorScene(), camera.pinhole))
    data["frog_format_version"] = 1
    (tmp_path / "old.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ArtefactError) as info:
        read_ground(tmp_path / "old.yaml")
    message = str(info.value)
    assert "\n" not in message
    for fragment in ("version 1", "version 2", "re-create it with frog ground-plane"):
        assert fragment in message
    data["frog_format_version"] = 3
    (tmp_path / "new.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ArtefactError, match=r"version 3.*upgrade frog"):
        read_ground(tmp_path / "new.yaml")


# --- command-line errors -----------------------------------------------------------------


def test_calibrate_errors(tmp_path: Path) -> None:
    out = tmp_path / "camera.yaml"
    (tmp_path / "empty").mkdir()
    assert_one_line_error(run("calibrate", "--stereo-dir", tmp_path, "--mono-dir", tmp_path,
                              "--board", "9x6", "-o", out), "--stereo-dir", "--mono-dir",
                          "not both")
    assert_one_line_error(run("calibrate", "--board", "9x6", "-o", out), "--stereo-dir",
                          "--mono-dir")
    assert_one_line_error(run("calibrate", "--mono-dir", tmp_path / "empty", "--board", "9x6",
                              "-o", out), "no images found")
    assert_one_line_error(run("calibrate", "--mono-dir", tmp_path / "nope", "--board", "9x6",
                              "-o", out), "does not exist")
    noise = np.random.default_rng(0).integers(0, 255, (120, 160), dtype=np.uint8)
    (tmp_path / "noise").mkdir()
    for i in range(3):
        cv2.imwrite(str(tmp_path / "noise" / f"n{i}.png"), noise)
    assert_one_line_error(run("calibrate", "--mono-dir", tmp_path / "noise", "--board", "9x6",
                              "-o", out), "no 9x6 chessboard found", "3 images")
    assert_one_line_error(run("calibrate", "--mono-dir", tmp_path / "noise", "--board", "9x6",
                              "-o", tmp_path / "camera.h5"), ".yaml")
    assert not out.exists()


def test_ground_plane_errors(tmp_path: Path) -> None:
    camera = _camera("plumb_bob")
    write_camera(tmp_path / "camera.yaml", camera)
    raw, floor = _raw_markers(camera, FloorScene(), 0.0, 0)
    full = _write_markers(tmp_path / "full.yaml", raw, floor)
    no_xy = _write_markers(tmp_path / "no-xy.yaml", raw, None)
    few = _write_markers(tmp_path / "few.yaml", raw[:3], floor[:3])
    cam = tmp_path / "camera.yaml"
    out = tmp_path / "out" / "ground.yaml"
    cases = [
        (["--rig", cam, "--camera", cam, "--markers", full], ["--rig", "--camera", "not both"]),
        (["--markers", full], ["--rig", "--camera"]),
        (["--camera", cam], ["--camera needs --markers", "x, y"]),
        (["--camera", cam, "--markers", no_xy], ["no-xy.yaml", "x and y"]),
        (["--camera", cam, "--markers", few], ["at least 4", "got 3"]),
        (["--camera", cam, "--markers", full, "--stereo-dir", tmp_path], ["--stereo-dir",
                                                                          "--rig"]),
        (["--camera", cam, "--markers", full, "--preview"], ["--preview needs --image"]),
        (["--camera", tmp_path / "nope.yaml", "--markers", full], ["nope.yaml",
                                                                   "does not exist"]),
    ]
    for args, fragments in cases:
        assert_one_line_error(run("ground-plane", *args, "-o", out), *fragments)
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((240, 320, 3), np.uint8))
    assert_one_line_error(run("ground-plane", "--camera", cam, "--markers", full, "--image",
                              small, "--preview", "-o", out), "320x240", "640x480")
    assert not (tmp_path / "out").exists()
