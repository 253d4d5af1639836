"""Annotated frames: the facing direction on the floor, what draw_frame puts where (boxes,
arrows, compass, inset, errors, status) at two image sizes, and the MP4 sink."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from frogcli.errors import ConfigError, DataError, OutputExistsError
from frogcli.geometry.ground import GroundCamera, GroundPlane
from frogcli.pipelines.annotate import (
    DETECTION_COLOUR,
    VideoSink,
    birdseye,
    draw_frame,
    facing_vector,
    track_colour,
)
from frogcli.synth.ground import DEMO_CAMERA, FloorScene, true_plane

BIG_CAMERA = GroundCamera(1000.0, 700.0, 512.0, 0.12, 1400, 1024)
GREY = 100


def plane_of(camera: GroundCamera = DEMO_CAMERA) -> GroundPlane:
    return true_plane(FloorScene(boxes=()), camera)


def person(plane: GroundPlane, track_id: int, x: float, z: float, deg: float,
           with_ground: bool = True, width_share: float = 0.3) -> dict:
    """A track standing at ground (x, z): its box from the plane (1.75 m tall)."""
    foot, head = plane.row_of_person(1.75, z, x)
    u, _ = plane.ground_to_image(x, z)
    h = float(foot - head)
    w = width_share * h
    a = np.radians(np.arange(360.0) - deg)
    pdf = np.exp(4.0 * np.cos(a))
    return {"id": track_id, "box": [float(u) - w / 2, float(head), w, h],
            "ground": [x, z] if with_ground else None,
            "ground_stereo": [x, z] if with_ground else None, "depth_m": z,
            "probability": 0.93, "orientation_deg": float(deg),
            "orientation_pdf": (pdf / pdf.sum()).tolist(), "velocity": None, "age": 4}


def record(tracks: list[dict], camera: GroundCamera = DEMO_CAMERA, **extra) -> dict:
    return {"frame": 6, "frame_number": 7, "image": "left/000007.png", "timestamp": 0.6,
            "width": camera.width, "height": camera.height, "tracks": tracks,
            "detections": [], "timings_ms": {"total": 41.5}, **extra}


def grey(camera: GroundCamera = DEMO_CAMERA) -> np.ndarray:
    return np.full((camera.height, camera.width, 3), GREY, np.uint8)


def near_colour(image: np.ndarray, colour: tuple[int, int, int], tol: int = 40) -> np.ndarray:
    return np.abs(image.astype(int) - np.array(colour)).max(axis=-1) <= tol


# --- the facing direction -------------------------------------------------------------------

@pytest.mark.parametrize("deg, expected", [(0, (0, -1)), (90, (1, 0)), (180, (0, 1)),
                                           (270, (-1, 0)), (45, (0.7071068, -0.7071068))])
def test_facing_straight_ahead(deg: float, expected: tuple[float, float]) -> None:
    assert np.allclose(facing_vector(np.array([0.0, 6.0]), deg), expected, atol=1e-7)


@pytest.mark.parametrize("ground", [(3.0, 4.0), (-2.0, 1.5), (7.0, 20.0), (-0.5, 12.0)])
def test_facing_off_axis(ground: tuple[float, float]) -> None:
    g = np.array(ground)
    to_camera = -g / np.linalg.norm(g)
    assert np.allclose(facing_vector(g, 0.0), to_camera)
    assert np.allclose(facing_vector(g, 180.0), -to_camera)
    right = facing_vector(g, 90.0)
    # 90: perpendicular to the line of sight, turned counter-clockwise seen from above
    # (cross product +1), which for a person ahead is the +X side.
    assert abs(right @ to_camera) < 1e-12
    assert np.isclose(to_camera[0] * right[1] - to_camera[1] * right[0], 1.0)
    assert np.allclose(facing_vector(g, 270.0), -right)


def test_facing_vectorised_and_mirrored() -> None:
    g = np.array([0.0, 5.0])
    degs = np.arange(360.0)
    dirs = facing_vector(g, degs)
    assert dirs.shape == (360, 2)
    assert np.allclose(np.linalg.norm(dirs, axis=1), 1.0)
    # Mirroring a crop maps angle -> 360 - angle: for a person ahead, X changes sign.
    mirrored = facing_vector(g, (360.0 - degs) % 360.0)
    assert np.allclose(mirrored, dirs * np.array([-1.0, 1.0]))
    assert np.allclose(facing_vector(np.zeros(2), 90.0), (1.0, 0.0))


# --- draw_frame -----------------------------------------------------------------------------

def test_box_in_track_colour_and_nothing_far_away() -> None:
    plane = plane_of()
    track = person(plane, 4, 0.0, 5.0, 90.0)
    out = draw_frame(grey(), record([track]), plane)
    colour = track_colour(4)
    x, y, w, h = (round(v) for v in track["box"])
    assert tuple(out[y + h // 2, x]) == colour  # left edge
    assert tuple(out[y + h // 2, x + w]) == colour  # right edge
    assert tuple(out[y + h // 2, x + w // 2]) == (GREY,) * 3  # inside, away from the edges
    for py, px in ((200, 20), (470, 630), (30, 30), (300, 150)):
        assert tuple(out[py, px]) == (GREY,) * 3, (py, px)
    label_rows = near_colour(out[:y, x:x + w], colour, 0).any(axis=1)
    assert label_rows[-20:].sum() >= 10  # the tag sits on the box's top edge


def test_distinct_colours_per_id() -> None:
    colours = {track_colour(i) for i in range(12)}
    assert len(colours) == 12
    assert track_colour(3) == track_colour(15)
    assert DETECTION_COLOUR not in colours


@pytest.mark.parametrize("deg, side", [(90.0, 1), (270.0, -1)])
def test_floor_arrow_points_the_right_way(deg: float, side: int) -> None:
    plane = plane_of()
    track = person(plane, 2, 0.0, 4.0, deg)
    out = draw_frame(grey(), record([track]), plane, inset=False)
    u_foot, v_foot = plane.ground_to_image(0.0, 4.0)
    u_tip, _ = plane.ground_to_image(0.6, 4.0)
    reach = 0.8 * (float(u_tip) - float(u_foot))  # 0.6 m on the floor, px
    assert reach > track["box"][2] / 2 + 10  # the probe lies beyond the box and foot ring
    rows = slice(round(float(v_foot)) - 3, round(float(v_foot)) + 4)
    ahead = out[rows, round(float(u_foot) + side * reach)]
    behind = out[rows, round(float(u_foot) - side * reach)]
    assert near_colour(ahead, track_colour(2)).any()
    assert (behind == GREY).all()


@pytest.mark.parametrize("deg, down", [(0.0, True), (180.0, False)])
def test_arrow_along_the_line_of_sight(deg: float, down: bool) -> None:
    plane = plane_of()
    track = person(plane, 1, 0.0, 4.0, deg)
    out = draw_frame(grey(), record([track]), plane, inset=False)
    x, y, w, h = track["box"]
    foot, cols = round(y + h), slice(round(x + 4), round(x + w - 4))  # inside the box edges
    below = near_colour(out[foot + 14:foot + 60, cols], track_colour(1)).sum()
    above = near_colour(out[foot - 60:foot - 14, cols], track_colour(1)).sum()
    # Towards the camera (0) is down in the image, away (180) up; the foot ring is nearer.
    assert (below, above) > (20, 0) if down else (above, below) > (20, 0)
    assert min(below, above) == 0


@pytest.mark.parametrize("deg, direction", [(0.0, (0, 1)), (90.0, (1, 0)), (180.0, (0, -1)),
                                            (270.0, (-1, 0))])
def test_compass_without_plane(deg: float, direction: tuple[int, int]) -> None:
    track = person(plane_of(), 0, 0.0, 5.0, deg)  # colour 0 has white ink: dark = the disc
    out = draw_frame(grey(), record([track]), None, inset=False)
    top = out[:round(track["box"][1]) + 40]
    dark = np.all(top < 60, axis=-1)
    ys, xs = np.nonzero(dark)
    assert xs.size > 50
    centre = np.array([(xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2])
    radius = (xs.max() - xs.min()) / 2
    assert centre[0] > track["box"][0] + track["box"][2] / 2  # after the tag, not on the box
    cy, cx = np.mgrid[:top.shape[0], :top.shape[1]]
    inner = np.hypot(cx - centre[0], cy - centre[1]) < 0.7 * radius
    arrow = inner & near_colour(top, track_colour(0), 60)
    offset = np.array([cx[arrow].mean(), cy[arrow].mean()]) - centre
    assert offset @ np.array(direction) > 0.12 * radius
    assert abs(offset @ np.array(direction[::-1])) < 0.15 * radius


def test_inset_only_with_ground_positions() -> None:
    plane = plane_of()
    corner = (slice(10, 120), slice(540, 630))  # the inset's, clear of the track's tag
    with_ground = draw_frame(grey(), record([person(plane, 1, 1.0, 6.0, 45.0)]), plane)
    without = draw_frame(grey(), record([person(plane, 1, 1.0, 6.0, 45.0, False)]), plane)
    off = draw_frame(grey(), record([person(plane, 1, 1.0, 6.0, 45.0)]), plane, inset=False)
    assert (with_ground[corner] != GREY).mean() > 0.9  # dark background over the whole corner
    assert (without[corner] == GREY).all()
    assert (off[corner] == GREY).all()


def test_birdseye_places_tracks() -> None:
    tracks = [{"id": 1, "ground": [5.0, 10.0], "orientation_deg": 0.0},
              {"id": 2, "ground": None, "ground_stereo": [-5.0, 20.0], "orientation_deg": 90.0}]
    view = birdseye({"tracks": tracks}, (200, 180))
    assert view.shape == (180, 200, 3)
    ys1, xs1 = np.nonzero(near_colour(view, track_colour(1), 10))
    ys2, xs2 = np.nonzero(near_colour(view, track_colour(2), 10))
    assert xs1.mean() > 100 > xs2.mean()  # +X right of the camera, -X left
    assert ys1.mean() > ys2.mean()  # nearer lower
    # Forward range: 10 m is half way from the camera row to 20 m.
    half = (np.median(ys1) - np.median(ys2))
    assert half > 30
    bad = [{"id": 1, "ground": [0.0, 5.0], "orientation_pdf": [1.0] * 36}]
    with pytest.raises(DataError, match="36 bins, expected 360"):
        birdseye({"tracks": bad}, (200, 180))


def test_birdseye_field_of_view() -> None:
    plain = birdseye({"tracks": []}, (200, 200))
    with_fov = birdseye({"tracks": []}, (200, 200), plane=plane_of())
    changed = np.any(plain != with_fov, axis=-1)
    assert changed.sum() > 1000
    cols = np.nonzero(changed.any(axis=0))[0]
    assert abs((cols.min() + cols.max()) / 2 - 100) < 3  # DEMO_CAMERA's cx is the centre
    assert not changed[150:, :40].any() and not changed[150:, 160:].any()  # beside the camera


def test_detections_drawn_grey() -> None:
    det = {"box": [100.0, 120.0, 40.0, 90.0], "probability": 0.7}
    rec = record([], detections=[det])
    assert (draw_frame(grey(), rec)[150, 100] == GREY).all()
    drawn = draw_frame(grey(), rec, detections=True)
    assert near_colour(drawn[150:152, 99:102], DETECTION_COLOUR, 15).any()


def test_error_record_drawn() -> None:
    rec = {"frame": 3, "frame_number": 4, "timestamp": 0.3, "tracks": [], "detections": [],
           "error": "left/000004.png cannot be read: check the sequence folder"}
    out = draw_frame(grey(), rec)
    band = out[200:280].astype(int)
    red = (band[..., 2] > band[..., 0] + 40)
    white = np.all(band > 200, axis=-1)
    assert red.sum() > 2000 and white.sum() > 200
    assert (out[20:180] == GREY).all()


def test_status_line() -> None:
    out = draw_frame(grey(), record([]))
    assert (out[465:478, 4:150] < GREY).mean() > 0.5  # dark strip with text, bottom left
    assert (out[465:478, 400:] == GREY).all()


def test_grey_input_like_bgr() -> None:
    plane = plane_of()
    rec = record([person(plane, 3, -1.0, 5.0, 135.0)])
    image = np.random.default_rng(0).integers(0, 255, (480, 640), np.uint8)
    out = draw_frame(image, rec, plane)
    assert out.shape == (480, 640, 3) and out.dtype == np.uint8
    assert np.array_equal(out, draw_frame(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR), rec, plane))
    assert out[0, 0, 0] == image[0, 0]  # a new image: the input is kept
    with pytest.raises(DataError, match="uint8 grey or BGR"):
        draw_frame(image.astype(np.float32), rec)
    with pytest.raises(DataError, match="640x480 image but the image is 320x240"):
        draw_frame(image[:240, :320], rec)


@pytest.mark.parametrize("camera", [DEMO_CAMERA, BIG_CAMERA], ids=["640x480", "1400x1024"])
def test_sizes(camera: GroundCamera) -> None:
    plane = plane_of(camera)
    tracks = [person(plane, i, x, z, d) for i, (x, z, d) in
              enumerate([(-2.0, 5.0, 90.0), (1.0, 4.0, 0.0), (2.5, 9.0, 225.0),
                         (-0.8, 12.0, 180.0), (-3.0, 8.0, 315.0), (0.5, 16.0, 45.0)])]
    out = draw_frame(grey(camera), record(tracks, camera), plane, detections=True)
    assert out.shape == (camera.height, camera.width, 3)
    # The tag above track 1 (alone at the front) grows with the image: its height in the
    # column of the box's left edge.
    x, y = round(tracks[1]["box"][0]), round(tracks[1]["box"][1])
    rows = int((out[:y, x] == track_colour(1)).all(axis=1).sum())
    scale = min(camera.width / 640, camera.height / 480)
    assert 10 * scale < rows < 20 * scale


# --- VideoSink ------------------------------------------------------------------------------

def frames(n: int, w: int = 64, h: int = 48) -> list[np.ndarray]:
    return [np.full((h, w, 3), 20 + 30 * i, np.uint8) for i in range(n)]


def read_video(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        out.append(frame)
    cap.release()
    return out


def test_video_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "out" / "run.mp4"
    with VideoSink(path, 10.0) as sink:
        for frame in frames(7):
            sink.write(frame)
        assert not path.exists()  # written beside it until closed
        assert [p.suffix for p in path.parent.iterdir()] == [".mp4"]
    assert sink.close() == path  # idempotent
    back = read_video(path)
    assert len(back) == 7
    assert back[0].shape == (48, 64, 3)
    assert np.allclose([f.mean() for f in back], [20 + 30 * i for i in range(7)], atol=4)
    assert sorted(p.name for p in path.parent.iterdir()) == ["run.mp4"]
    cap = cv2.VideoCapture(str(path))
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(10.0)
    cap.release()


def test_video_odd_size_and_grey(tmp_path: Path) -> None:
    path = tmp_path / "odd.mp4"
    with VideoSink(path, 5.0) as sink:
        for frame in frames(3, 65, 49):
            sink.write(frame[..., 0])
    back = read_video(path)
    assert len(back) == 3 and back[0].shape == (50, 66, 3)
    assert back[2][:48, :64].mean() == pytest.approx(80, abs=4)


def test_video_abort_and_exception_leave_nothing(tmp_path: Path) -> None:
    sink = VideoSink(tmp_path / "a.mp4", 10.0)
    for frame in frames(3):
        sink.write(frame)
    sink.abort()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(KeyboardInterrupt), VideoSink(tmp_path / "b.mp4", 10.0) as sink:
        sink.write(frames(1)[0])
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    empty = VideoSink(tmp_path / "c.mp4", 10.0)
    assert empty.close() is None
    assert list(tmp_path.iterdir()) == []


def test_video_refuses_and_replaces(tmp_path: Path) -> None:
    path = tmp_path / "v.mp4"
    path.write_bytes(b"old")
    with pytest.raises(OutputExistsError, match="--force"):
        VideoSink(path, 10.0)
    with VideoSink(path, 10.0, force=True) as sink:
        sink.write(frames(1)[0])
    assert len(read_video(path)) == 1
    with pytest.raises(ConfigError, match=r"\.mp4"):
        VideoSink(tmp_path / "v.avi", 10.0)
    with pytest.raises(ConfigError, match="frame rate"):
        VideoSink(tmp_path / "w.mp4", 0.0)


def test_video_other_size_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "s.mp4"
    with pytest.raises(DataError, match="frame 1 is 32x24 but the video is 64x48"), \
            VideoSink(path, 10.0) as sink:
        sink.write(frames(1)[0])
        sink.write(frames(1, 32, 24)[0])
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(DataError, match="already closed"):
        sink.write(frames(1)[0])
