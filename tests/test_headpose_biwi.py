"""Biwi formats: depth .bin / PNG, poses (.txt, .bin), depth.cal, intrinsics YAML; the angle
convention; one-line errors on bad input."""

from __future__ import annotations

import struct
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frogcli.errors import DataError, OutputExistsError
from frogcli.io.biwi import (
    KINECT,
    HeadPose,
    angles_to_rotation,
    find_biwi_frames,
    read_depth_bin,
    read_depth_cal,
    read_depth_png,
    read_intrinsics,
    read_pose_bin,
    read_pose_txt,
    rotation_to_angles,
    write_depth_bin,
    write_depth_cal,
    write_depth_png,
    write_intrinsics,
    write_pose_bin,
    write_pose_txt,
)


def _depth(seed: int, shape: tuple[int, int] = (48, 64)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    depth = rng.integers(400, 2000, size=shape).astype(np.uint16)
    depth[rng.random(shape) < 0.4] = 0
    depth[:3] = 0            # empty rows first, as a cut background gives
    depth[-1, -5:] = 0       # and an empty tail
    return depth


def _encode(width: int, height: int, runs: list[tuple[int, list[int]]]) -> bytes:
    out = struct.pack("<ii", width, height)
    for empty, values in runs:
        out += struct.pack("<ii", empty, len(values)) + np.array(values, "<i2").tobytes()
    return out


def test_depth_bin_decodes_hand_made_runs(tmp_path: Path) -> None:
    path = tmp_path / "frame_00001_depth.bin"
    path.write_bytes(_encode(4, 2, [(1, [700, 701]), (3, [900, 901])]))
    depth = read_depth_bin(path)
    assert depth.dtype == np.uint16
    np.testing.assert_array_equal(depth, [[0, 700, 701, 0], [0, 0, 900, 901]])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_depth_bin_round_trip(tmp_path: Path, seed: int) -> None:
    depth = _depth(seed)
    write_depth_bin(tmp_path / "d.bin", depth)
    np.testing.assert_array_equal(read_depth_bin(tmp_path / "d.bin"), depth)
    with pytest.raises(OutputExistsError):
        write_depth_bin(tmp_path / "d.bin", depth)


def test_depth_bin_all_full_and_all_empty(tmp_path: Path) -> None:
    for depth in (np.full((3, 5), 812, np.uint16), np.zeros((3, 5), np.uint16)):
        write_depth_bin(tmp_path / "d.bin", depth, force=True)
        np.testing.assert_array_equal(read_depth_bin(tmp_path / "d.bin"), depth)


def test_depth_bin_truncated_names_the_byte(tmp_path: Path) -> None:
    data = _encode(4, 2, [(1, [700, 701]), (3, [900, 901])])
    path = tmp_path / "frame_00002_depth.bin"
    path.write_bytes(data[:-3])  # inside the last run's depths
    with pytest.raises(DataError, match=r"truncated at byte 29: the run at byte 20 needs 2 "
                                         r"depths up to byte 32"):
        read_depth_bin(path)
    path.write_bytes(data[:20])  # inside the second run header
    with pytest.raises(DataError, match="truncated at byte 20: a run header was expected at "
                                        "byte 20"):
        read_depth_bin(path)
    path.write_bytes(data[:5])
    with pytest.raises(DataError, match="truncated at byte 5"):
        read_depth_bin(path)


def test_depth_bin_overfull_and_trailing(tmp_path: Path) -> None:
    path = tmp_path / "d.bin"
    path.write_bytes(_encode(2, 2, [(3, [1, 2])]))
    with pytest.raises(DataError, match="overfills the 2x2 image"):
        read_depth_bin(path)
    path.write_bytes(_encode(2, 1, [(0, [5, 6])]) + b"\0\0")
    with pytest.raises(DataError, match="2 bytes after the last run"):
        read_depth_bin(path)


def test_depth_png_round_trip_and_wrong_types(tmp_path: Path) -> None:
    depth = _depth(3)
    write_depth_png(tmp_path / "d.png", depth)
    np.testing.assert_array_equal(read_depth_png(tmp_path / "d.png"), depth)
    cv2.imwrite(str(tmp_path / "grey.png"), (depth // 8).astype(np.uint8))
    with pytest.raises(DataError, match="1-channel uint8 image: a depth image must be a "
                                        "one-channel 16-bit PNG"):
        read_depth_png(tmp_path / "grey.png")
    cv2.imwrite(str(tmp_path / "colour.png"), np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(DataError, match="3-channel uint8"):
        read_depth_png(tmp_path / "colour.png")
    with pytest.raises(DataError, match="expected integer depth in mm"):
        write_depth_png(tmp_path / "f.png", depth.astype(np.float32))


def test_angle_convention_is_rz_ry_rx() -> None:
    """pitch about x, then yaw about y, then roll about z; the issue's formulas invert it."""
    p, y, r = np.radians([-26.45, 19.15, 6.16])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    rot = angles_to_rotation(p, y, r)
    np.testing.assert_allclose(rot, rz @ ry @ rx, atol=1e-12)
    # the formulas, written out on the matrix read row by row
    assert np.isclose(np.arctan2(rot[2, 1], rot[2, 2]), p)
    assert np.isclose(np.arctan2(-rot[2, 0], np.hypot(rot[2, 1], rot[2, 2])), y)
    assert np.isclose(np.arctan2(rot[1, 0], rot[0, 0]), r)
    # a pure yaw turns the nose (-z in the head frame) towards -x: the head's right
    nose = angles_to_rotation(0.0, np.radians(30), 0.0) @ np.array([0.0, 0.0, -1.0])
    np.testing.assert_allclose(nose, [-0.5, 0.0, -np.sqrt(3) / 2], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.floats(-85, 85), st.floats(-85, 85), st.floats(-85, 85))
def test_angles_rotation_round_trip(pitch: float, yaw: float, roll: float) -> None:
    angles = np.radians([pitch, yaw, roll])
    np.testing.assert_allclose(rotation_to_angles(angles_to_rotation(*angles)), angles,
                               atol=1e-9)


def test_pose_txt_and_bin_round_trip(tmp_path: Path) -> None:
    pose = HeadPose.from_angles_deg(np.array([74.08, -83.64, 913.94]), -26.45, 19.15, 6.16)
    write_pose_txt(tmp_path / "frame_00001_pose.txt", pose)
    back = read_pose_txt(tmp_path / "frame_00001_pose.txt")
    np.testing.assert_allclose(back.rotation, pose.rotation, atol=1e-7)
    np.testing.assert_allclose(back.center_mm, pose.center_mm, atol=1e-5)
    text = (tmp_path / "frame_00001_pose.txt").read_text().split("\n")
    assert len(text[0].split()) == 3 and text[3] == ""  # 3 rows, blank line, centre
    write_pose_bin(tmp_path / "frame_00001_pose.bin", pose)
    back = read_pose_bin(tmp_path / "frame_00001_pose.bin")
    np.testing.assert_allclose(back.angles_deg, [-26.45, 19.15, 6.16], atol=1e-4)
    np.testing.assert_allclose(back.center_mm, pose.center_mm, atol=1e-3)


def test_pose_txt_non_rotation(tmp_path: Path) -> None:
    path = tmp_path / "frame_00007_pose.txt"
    path.write_text("1 0 0\n0 2 0\n0 0 1\n\n10 20 900\n")
    with pytest.raises(DataError, match=r"frame_00007_pose.txt: the 3x3 matrix is not a "
                                        r"rotation \(max \|R\^T R - I\| = 3"):
        read_pose_txt(path)
    path.write_text("-1 0 0\n0 1 0\n0 0 1\n\n10 20 900\n")
    with pytest.raises(DataError, match="det = -1"):
        read_pose_txt(path)
    path.write_text("1 0 0\n0 1 0\n0 0 1\n\n10 20\n")
    with pytest.raises(DataError, match="expected 12 numbers"):
        read_pose_txt(path)
    (tmp_path / "p.bin").write_bytes(b"\0" * 20)
    with pytest.raises(DataError, match="24 bytes"):
        read_pose_bin(tmp_path / "p.bin")


def test_calibration_files(tmp_path: Path) -> None:
    write_depth_cal(tmp_path / "depth.cal", KINECT)
    assert read_depth_cal(tmp_path / "depth.cal") == KINECT
    assert read_intrinsics(tmp_path / "depth.cal") == KINECT
    write_intrinsics(tmp_path / "intrinsics.yaml", KINECT)
    assert read_intrinsics(tmp_path / "intrinsics.yaml") == KINECT
    (tmp_path / "bad.yaml").write_text("fx: 500\nfy: 500\n")
    with pytest.raises(DataError, match="missing cx, cy, width, height"):
        read_intrinsics(tmp_path / "bad.yaml")


def test_find_frames(tmp_path: Path) -> None:
    for seq in ("01", "02"):
        folder = tmp_path / seq
        write_depth_cal(folder / "depth.cal", KINECT)
        for i in (3, 4):
            write_depth_bin(folder / f"frame_{i:05d}_depth.bin", _depth(i))
            write_pose_txt(folder / f"frame_{i:05d}_pose.txt",
                           HeadPose(np.eye(3), np.array([0.0, 0.0, 900.0])))
    write_depth_bin(tmp_path / "02" / "frame_00009_depth.bin", _depth(9))
    frames = find_biwi_frames(tmp_path)
    assert [f.name for f in frames] == ["01/frame_00003", "01/frame_00004",
                                        "02/frame_00003", "02/frame_00004", "02/frame_00009"]
    assert frames[-1].pose is None and frames[0].calibration == tmp_path / "01" / "depth.cal"


@pytest.mark.shared_data
def test_fanelli_frame_reads_and_rewrites_identically(shared_data: Path, tmp_path: Path) -> None:
    folder = shared_data / "headpose" / "fanelli-frames"
    depth = read_depth_bin(folder / "frame_00100_depth.bin")
    assert depth.shape == (480, 640) and int((depth > 0).sum()) == 72690
    write_depth_bin(tmp_path / "d.bin", depth)
    assert (tmp_path / "d.bin").read_bytes() == (folder / "frame_00100_depth.bin").read_bytes()
    pose = read_pose_bin(folder / "frame_00100_pose.bin")
    np.testing.assert_allclose(pose.angles_deg, [-26.4547, 19.1479, 6.1573], atol=1e-3)
    assert read_depth_cal(folder / "depth.cal") == KINECT
    # the centre projects onto the head (depth present there, ~1 cm in front of the centre)
    u = KINECT.fx * pose.center_mm[0] / pose.center_mm[2] + KINECT.cx
    v = KINECT.fy * pose.center_mm[1] / pose.center_mm[2] + KINECT.cy
    surface = float(depth[round(v), round(u)])
    assert 0 < pose.center_mm[2] - surface < 150
