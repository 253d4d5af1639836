"""The floor of one camera from the people walking on it (``frog ground-plane --people``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from frogcli.errors import DataError
from frogcli.geometry.calibration import pinhole_camera
from frogcli.geometry.camera import MonoCamera
from frogcli.geometry.ground import GroundCamera, plane_from_normal
from frogcli.geometry.ground_people import ground_from_people, head_points, normal_from_angles
from frogcli.io.camera import write_camera
from frogcli.io.ground import read_ground
from tests.cli_helpers import assert_one_line_error, run

CAMERA = GroundCamera(600.0, 330.0, 235.0, 0.0, 640, 480)


def _people(pitch_deg: float, roll_deg: float, d: float, n: int, seed: int,
            height_sd: float = 0.07) -> tuple[np.ndarray, np.ndarray]:
    """Feet and heads of people on a known floor, heads from GroundPlane.row_of_person
    (independent of head_points), heights 1.7 m +- height_sd, inside the image."""
    rng = np.random.default_rng(seed)
    plane = plane_from_normal(normal_from_angles(np.radians(pitch_deg), np.radians(roll_deg)),
                              d, CAMERA, "truth")
    x, z = rng.uniform(-5, 5, 4 * n), rng.uniform(2.5, 22, 4 * n)
    heights = rng.normal(1.7, height_sd, 4 * n)
    u, v = plane.ground_to_image(x, z)
    _, head_v = plane.row_of_person(heights, z, x)
    # An upright person's head is on the line from the feet along the image of the up axis.
    head_u = plane.project(np.stack([x, (d - plane.normal[0] * x - plane.normal[2] * z)
                                     / plane.normal[1], z], axis=1)
                           - heights[:, None] * plane.normal)[0]
    ok = (u > 0) & (u < 640) & (v < 480) & (head_v > 0) & (v - head_v > 20)
    keep = np.flatnonzero(ok)[:n]
    return np.column_stack([u, v])[keep], np.column_stack([head_u, head_v])[keep]


def test_head_points_agree_with_row_of_person() -> None:
    normal = normal_from_angles(np.radians(20.0), np.radians(-4.0))
    plane = plane_from_normal(normal, 3.0, CAMERA, "t")
    u, v = plane.ground_to_image(np.array([-1.0, 0.5, 2.0]), np.array([4.0, 9.0, 15.0]))
    heads = head_points(np.column_stack([u, v]), plane.normal, plane.d, 1.8, CAMERA)
    _, head_rows = plane.row_of_person(1.8, np.array([4.0, 9.0, 15.0]),
                                       np.array([-1.0, 0.5, 2.0]))
    np.testing.assert_allclose(heads[:, 1], head_rows, atol=1e-9)
    assert np.degrees(plane.pitch) == pytest.approx(20.0) and \
        np.degrees(plane.roll) == pytest.approx(-4.0)


@pytest.mark.parametrize("pitch, roll, d", [(-1.0, 0.5, 1.2), (18.0, 3.0, 3.5),
                                            (50.0, -2.0, 8.0)])
def test_the_floor_is_recovered_from_people(pitch: float, roll: float, d: float) -> None:
    feet, heads = _people(pitch, roll, d, 150, seed=int(d * 10))
    plane = ground_from_people(feet, heads, CAMERA)
    # 150 people of 1.7 +- 0.07 m: pitch and roll within 1 deg, the height within 5 %.
    assert np.degrees(plane.pitch) == pytest.approx(pitch, abs=1.0)
    assert np.degrees(plane.roll) == pytest.approx(roll, abs=1.0)
    assert plane.d == pytest.approx(d, rel=0.05)
    assert plane.source == "people" and plane.stats["people"] == len(feet)
    # Exact heights give the exact floor.
    feet, heads = _people(pitch, roll, d, 40, seed=1, height_sd=0.0)
    exact = ground_from_people(feet, heads, CAMERA)
    assert exact.d == pytest.approx(d, rel=1e-5)
    assert np.degrees(exact.pitch) == pytest.approx(pitch, abs=1e-3)


def test_cut_boxes_do_not_move_the_floor() -> None:
    feet, heads = _people(12.0, 0.0, 2.5, 120, seed=3)
    cut = heads.copy()
    cut[:20, 1] += 0.5 * (feet[:20, 1] - heads[:20, 1])   # a sixth occluded to half height
    plane = ground_from_people(feet, cut, CAMERA)
    assert np.degrees(plane.pitch) == pytest.approx(12.0, abs=1.0)
    assert plane.d == pytest.approx(2.5, rel=0.06)


def test_too_few_or_impossible_people() -> None:
    feet, heads = _people(10.0, 0.0, 2.0, 9, seed=0)
    with pytest.raises(DataError, match="at least 10 people"):
        ground_from_people(feet, heads, CAMERA)
    feet, heads = _people(10.0, 0.0, 2.0, 30, seed=0)
    with pytest.raises(DataError, match=r"\(feet below heads\).*got 0"):
        ground_from_people(heads, feet, CAMERA)   # upside down: heads below the feet


def _write_tracks(path: Path, camera: MonoCamera, feet: np.ndarray, heads: np.ndarray) -> Path:
    """Boxes in the raw (distorted) image, as a MOTChallenge file."""
    def raw(points: np.ndarray) -> np.ndarray:
        return camera.distort_points(points)
    f, h = raw(feet), raw(heads)
    height = f[:, 1] - h[:, 1]
    lines = [f"{k // 10 + 1},{k % 10 + 1},{x - 0.2 * s:.3f},{y:.3f},{0.4 * s:.3f},{s:.3f},"
             "1,-1,-1,-1" for k, ((x, y), s) in enumerate(zip(h, height, strict=True))]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_frog_ground_plane_from_people(tmp_path: Path) -> None:
    K = np.array([[CAMERA.focal_px, 0, CAMERA.cx], [0, CAMERA.focal_px, CAMERA.cy], [0, 0, 1]])
    D = np.array([-0.12, 0.03, 0.0, 0.0, 0.0])
    camera = MonoCamera("pinhole", "plumb_bob", K, D, (640, 480),
                        pinhole_camera("plumb_bob", K, D, (640, 480)))
    write_camera(tmp_path / "camera.yaml", camera)
    feet, heads = _people(15.0, 1.0, 2.8, 80, seed=5, height_sd=0.0)
    # The boxes' points in the camera's pinhole image, through the pinhole camera
    # of this lens (its new K may differ from K).
    pin = camera.pinhole
    scale = np.array([pin.focal_px / CAMERA.focal_px] * 2)
    to_pin = lambda p: (p - [CAMERA.cx, CAMERA.cy]) * scale + [pin.cx, pin.cy]  # noqa: E731
    feet_p, heads_p = to_pin(feet), to_pin(heads)
    # The boxes' tops and bottoms are the raw head and feet points, their centre column the
    # raw head's (the lens bends the person's vertical a little): the floor still comes out.
    tracks = _write_tracks(tmp_path / "tracks.txt", camera, feet_p, heads_p)
    out = tmp_path / "ground.yaml"
    result = run("ground-plane", "--camera", tmp_path / "camera.yaml", "--people", tracks,
                 "-o", out, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["source"] == "people" and data["stats"]["people"] > 40
    # The pinhole camera's pitch equals the scene's up to the K change (a few tenths).
    assert data["pitch_deg"] == pytest.approx(15.0, abs=1.5)
    assert data["camera_height_m"] == pytest.approx(2.8, rel=0.08)
    plane = read_ground(out)
    assert plane.lens is not None and plane.source == "people"
    # Refused: both sources, a rig with --people, a bad height, boxes of another camera.
    assert_one_line_error(run("ground-plane", "--camera", tmp_path / "camera.yaml", "--people",
                              tracks, "--markers", tracks, "-o", tmp_path / "g2.yaml"),
                          "not both")
    assert_one_line_error(run("ground-plane", "--camera", tmp_path / "camera.yaml", "--people",
                              tracks, "--person-height", "170", "-o", tmp_path / "g3.yaml"),
                          "--person-height")
    far = tmp_path / "far.txt"
    far.write_text("1,1,5000,5000,40,100,1,-1,-1,-1\n")
    assert_one_line_error(run("ground-plane", "--camera", tmp_path / "camera.yaml", "--people",
                              far, "-o", tmp_path / "g4.yaml"), str(far), "no box")
    assert not (tmp_path / "g4.yaml").exists()
