"""Annotated frames of ``frog run``: the tracks drawn on the left image, a bird's-eye inset
of the floor, and an MP4 sink.

:func:`draw_frame` turns one ``detections.jsonl`` record (see the run's frame record) and its
left image into the picture the PNGs, the video and the live page show: each track's box in a
colour fixed by its id, a label ``id  P=0.93  90°``, the facing direction (an arrow on the
floor with a ground plane, else a compass glyph), the bird's-eye inset (:func:`birdseye`) and
a status line. Sizes follow the image, so 640x480 and 1400x1024 frames read alike.

Orientation as everywhere in the pipeline: 0° faces the camera, 90° the image's right edge,
180° shows the back, 270° faces the left edge. On the floor (camera frame ``X`` right, ``Z``
forward, seen from above with ``Z`` up) the facing direction is the direction from the person
to the camera turned counter-clockwise by the angle (:func:`facing_vector`).
"""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np

from frogcli.errors import ConfigError, DataError
from frogcli.geometry.ground import GroundPlane
from frogcli.io.atomic import atomic_path, check_writable

# Distinct colours that read on dark and on textured images (BGR); a track's is fixed by its
# id, so it keeps it over the whole video.
PALETTE: tuple[tuple[int, int, int], ...] = (
    (75, 25, 230), (75, 200, 60), (25, 225, 255), (240, 150, 20), (48, 130, 245),
    (255, 110, 170), (240, 240, 70), (230, 70, 240), (60, 245, 210), (160, 160, 255),
    (180, 200, 0), (255, 200, 150),
)
DETECTION_COLOUR = (150, 150, 150)
ARROW_M = 0.6  # length of the facing arrow on the floor
# Shortest facing arrow in the image, as a share of the box width: an arrow along the line of
# sight is foreshortened to a few pixels; it keeps its direction and gets this length.
MIN_ARROW_SHARE = 0.45
FOOT_RADIUS_M = 0.25  # the circle drawn on the floor around the feet
INSET_WIDTH_SHARE = 0.28
INSET_ALPHA = 0.72  # opacity of the inset's dark background
GRID_M = 5.0
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_AA = cv2.LINE_AA
_BG = (34, 30, 28)
_FOV_BG = (74, 66, 58)
_GRID = (92, 88, 84)
_TEXT = (235, 235, 235)
_DIM_TEXT = (170, 170, 170)


def track_colour(track_id: int) -> tuple[int, int, int]:
    """The BGR colour of track ``track_id`` (the same in every frame)."""
    return PALETTE[int(track_id) % len(PALETTE)]


def facing_vector(ground_xz: np.ndarray, orientation_deg: float | np.ndarray) -> np.ndarray:
    """Ground direction a person faces.

    Parameters
    ----------
    ground_xz : (2,) float
        The person's ground position ``(X, Z)`` (m, camera frame).
    orientation_deg : float or (N,) float
        Orientation (degrees): 0 faces the camera, 90 the image's right edge, 180 away,
        270 the left edge.

    Returns
    -------
    (2,) or (N, 2) float64
        Unit ``(dX, dZ)``: the direction to the camera turned counter-clockwise (seen from
        above, ``Z`` up) by the angle, so a person straight ahead faces ``-Z`` at 0 and ``+X``
        at 90. A person at the camera's foot (no direction to it) is taken as straight ahead.
    """
    g = np.asarray(ground_xz, np.float64).reshape(2)
    norm = float(np.hypot(g[0], g[1]))
    to_camera = -g / norm if norm > 1e-9 else np.array([0.0, -1.0])
    a = np.radians(np.asarray(orientation_deg, np.float64))
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * to_camera[0] - s * to_camera[1],
                     s * to_camera[0] + c * to_camera[1]], axis=-1)


def draw_frame(image: np.ndarray, record: dict, plane: GroundPlane | None = None,
               detections: bool = False, inset: bool = True,
               max_range_m: float = 25.0) -> np.ndarray:
    """The annotated picture of one frame.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) uint8
        The left image (BGR or grey).
    record : dict
        The frame's ``detections.jsonl`` record.
    plane : GroundPlane, optional
        Draws the facing arrows on the floor and the field of view in the inset; without it
        each track gets a compass glyph.
    detections : bool
        Also draw the frame's detections (before tracking) as thin grey boxes.
    inset : bool
        Draw the bird's-eye inset (top right) when a track has a ground position (and the
        image is at least 121x62 px).
    max_range_m : float
        Forward range of the inset (m).

    Returns
    -------
    (H, W, 3) uint8
        A new BGR image.

    Raises
    ------
    DataError
        An image that is not uint8 grey or BGR, a record of another image size, or an
        orientation pdf without 360 bins.
    """
    out = _as_bgr(image)
    h, w = out.shape[:2]
    frame = record.get("frame_number", record.get("frame", "?"))
    if "error" in record:
        _draw_error(out, f"frame {frame}: {record['error']}")
        _draw_status(out, record)
        return out
    size = (record.get("width"), record.get("height"))
    if all(size) and tuple(size) != (w, h):
        raise DataError(f"frame {frame}'s record is for a {size[0]}x{size[1]} image but the "
                        f"image is {w}x{h}: annotate the record's own image")
    scale = _scale(w, h)
    if detections:
        for det in record.get("detections", []):
            x, y, bw, bh = (round(float(v)) for v in det["box"])
            cv2.rectangle(out, (x, y), (x + bw, y + bh), DETECTION_COLOUR, 1, _AA)
    tracks = sorted(record.get("tracks", []), key=lambda t: float(t["box"][1] + t["box"][3]))
    # Far people (feet higher) first, so nearer ones are drawn over them; the labels last, so
    # no box crosses a label.
    arrows_on_floor = [_draw_track(out, track, plane, scale) for track in tracks]
    for track, on_floor in zip(tracks, arrows_on_floor, strict=True):
        _draw_label(out, track, on_floor, scale)
    iw = max(120, round(INSET_WIDTH_SHARE * w))
    ih = min(iw, h - 2)
    if inset and ih >= 60 and iw < w and any(_ground_of(t) is not None for t in tracks):
        view, drawn = _birdseye(record, (iw, ih), max_range_m, plane)
        margin = max(1, round(6 * scale))
        x0, y0 = max(0, w - iw - margin), min(margin, h - ih)
        roi = out[y0:y0 + ih, x0:x0 + iw]
        blended = cv2.addWeighted(view, INSET_ALPHA, roi, 1 - INSET_ALPHA, 0)
        np.copyto(blended, view, where=drawn[..., None])
        roi[:] = blended
    _draw_status(out, record)
    return out


def birdseye(record: dict, size: tuple[int, int], max_range_m: float = 25.0,
             plane: GroundPlane | None = None) -> np.ndarray:
    """The floor seen from above: the camera at the bottom centre, ``X`` lateral, ``Z``
    forward up to ``max_range_m``, a grid with labels, the field of view (with a plane),
    and each track with a ground position as a dot with its id, its orientation pdf as a
    polar curve (radius proportional to the pdf over its maximum) and an arrow at its
    orientation.

    Parameters
    ----------
    record : dict
        A ``detections.jsonl`` record; a track's position is its ``ground``, else its
        ``ground_stereo``.
    size : (int, int)
        ``(width, height)`` of the inset (px).
    max_range_m : float
    plane : GroundPlane, optional

    Returns
    -------
    (height, width, 3) uint8
        BGR, on an opaque dark background.
    """
    return _birdseye(record, size, max_range_m, plane)[0]


def _birdseye(record: dict, size: tuple[int, int], max_range_m: float,
              plane: GroundPlane | None) -> tuple[np.ndarray, np.ndarray]:
    """The inset and where it is drawn on (opaque there; its background is translucent)."""
    w, h = int(size[0]), int(size[1])
    if w < 40 or h < 40 or not max_range_m > 0:
        raise ConfigError(f"the bird's-eye view needs at least 40x40 px and a positive range, "
                          f"got {w}x{h} and {max_range_m} m")
    k = w / 180.0  # drawing scale: 1 for the inset of a 640 px wide frame
    view = np.empty((h, w, 3), np.uint8)
    view[:] = _BG
    font = 0.33 * k
    text_h = cv2.getTextSize("0", _FONT, font, 1)[0][1]
    top, bottom = text_h + round(9 * k), text_h + round(8 * k)
    px_per_m = (h - top - bottom) / max_range_m
    cam = np.array([w / 2.0, h - bottom])

    def to_px(xz: np.ndarray) -> np.ndarray:
        xz = np.asarray(xz, np.float64)
        return np.stack([cam[0] + xz[..., 0] * px_per_m, cam[1] - xz[..., 1] * px_per_m], -1)

    def pts(xz: np.ndarray) -> np.ndarray:
        return np.round(to_px(xz) * 16).astype(np.int32).reshape(-1, 1, 2)

    fov = _field_of_view(plane, max_range_m) if plane is not None else None
    if fov is not None:
        cv2.fillPoly(view, [pts(fov)], _FOV_BG, _AA, shift=4)
    base = view.copy()
    if fov is not None:
        for corner in (fov[-2], fov[-1]):
            cv2.line(view, _pt(cam), _pt(to_px(corner)), (120, 110, 100), 1, _AA)
    step = GRID_M
    while max_range_m / step > 8:
        step *= 2
    half_x = (w / 2) / px_per_m
    lw = max(1, round(k * 0.8))
    for z in np.arange(step, max_range_m + 1e-9, step):
        y = _pt(to_px(np.array([0.0, z])))[1]
        cv2.line(view, (0, y), (w - 1, y), _GRID, lw, _AA)
        cv2.putText(view, f"{z:g}", (round(3 * k), y + text_h + round(3 * k)), _FONT, font,
                    _DIM_TEXT, 1, _AA)
    for x in np.arange(-np.floor(half_x / step) * step, half_x + 1e-9, step):
        xp = _pt(to_px(np.array([x, 0.0])))[0]
        cv2.line(view, (xp, top), (xp, round(cam[1])), _GRID, lw, _AA)
        label = f"{x:g}"
        tw = cv2.getTextSize(label, _FONT, font, 1)[0][0]
        if tw / 2 + 2 < xp < w - tw / 2 - 2:  # no label cut by the edge
            cv2.putText(view, label, (round(xp - tw / 2), h - round(4 * k)), _FONT, font,
                        _DIM_TEXT, 1, _AA)
    cv2.putText(view, "top view (m)", (round(4 * k), text_h + round(4 * k)), _FONT, font,
                _TEXT, 1, _AA)
    tri = cam + np.array([[0, -5.0], [-4.5, 3.0], [4.5, 3.0]]) * k
    cv2.fillPoly(view, [np.round(tri * 16).astype(np.int32)], _TEXT, _AA, shift=4)
    radius_px = 15.0 * k
    dot = max(2, round(2.8 * k))
    for track in record.get("tracks", []):
        ground = _ground_of(track)
        if ground is None:
            continue
        colour = track_colour(track["id"])
        centre = to_px(ground)
        pdf = track.get("orientation_pdf")
        if pdf is not None:
            pdf = np.asarray(pdf, np.float64)
            if pdf.shape != (360,):
                raise DataError(f"track {track['id']}'s orientation_pdf has {pdf.size} bins, "
                                "expected 360: write records with the run's format")
            # At 3° steps (each the largest of its 3 bins, so no peak is lost): a third of
            # the segments to draw, no visible difference at this size.
            pooled = pdf.reshape(120, 3).max(axis=1)
            top_p = float(pooled.max())
            if top_p > 0:
                dirs = facing_vector(ground, np.arange(1.0, 360.0, 3.0)) * np.array([1.0, -1.0])
                curve = centre + dirs * (radius_px * pooled / top_p)[:, None]
                cv2.polylines(view, [np.round(curve * 16).astype(np.int32)], True, colour,
                              max(1, round(0.8 * k)), _AA, shift=4)
        if track.get("orientation_deg") is not None:
            d = facing_vector(ground, float(track["orientation_deg"])) * np.array([1.0, -1.0])
            _arrow(view, centre, centre + d * radius_px * 1.15, colour, max(1, round(k)),
                   4.0 * k)
        cv2.circle(view, _pt(centre), dot + 1, (0, 0, 0), -1, _AA)
        cv2.circle(view, _pt(centre), dot, colour, -1, _AA)
        at = _pt(centre + np.array([dot + 2 * k, -dot - k]))
        cv2.putText(view, str(track["id"]), at, _FONT, font * 1.1, (0, 0, 0),
                    max(2, round(2.5 * k)), _AA)
        cv2.putText(view, str(track["id"]), at, _FONT, font * 1.1, colour, max(1, round(k)),
                    _AA)
    b, g, r = cv2.split(cv2.absdiff(view, base))
    return view, cv2.bitwise_or(cv2.bitwise_or(b, g), r) > 0


def _field_of_view(plane: GroundPlane, max_range_m: float) -> np.ndarray | None:
    """(4, 2) ground polygon ``(X, Z)`` of the visible floor up to ``max_range_m``: the image's
    bottom corners on the floor, then the far ends of the image's side edges."""
    cam = plane.camera
    near_x, near_z = plane.foot_to_ground(np.array([cam.width, 0.0]),
                                          np.array([cam.height, cam.height]))
    near = np.stack([near_x, near_z], axis=1)
    if not np.all(np.isfinite(near)) or np.any(near[:, 1] >= max_range_m):
        near = np.zeros((2, 2))  # the floor is not in view below: draw the wedge from the camera
    far_x = max_range_m * (np.array([0.0, cam.width]) - cam.cx) / cam.focal_px
    far = np.stack([far_x, np.full(2, max_range_m)], axis=1)
    return np.array([near[1], near[0], far[0], far[1]])


def _as_bgr(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8 or not (image.ndim == 2 or (image.ndim == 3
                                                           and image.shape[2] == 3)):
        raise DataError(f"annotate needs a uint8 grey or BGR image, got {image.dtype} of shape "
                        f"{image.shape}")
    return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()


def _scale(w: int, h: int) -> float:
    """Drawing scale: 1 at 640x480, about 2 at 1400x1024."""
    return max(0.5, min(w / 640.0, h / 480.0))


def _pt(p: np.ndarray) -> tuple[int, int]:
    return round(float(p[0])), round(float(p[1]))


def _ground_of(track: dict) -> np.ndarray | None:
    for key in ("ground", "ground_stereo"):
        g = track.get(key)
        if g is not None and np.all(np.isfinite(np.asarray(g, np.float64))):
            return np.asarray(g, np.float64)
    return None


def _arrow(image: np.ndarray, start: np.ndarray, end: np.ndarray, colour: tuple[int, int, int],
           thickness: int, head_px: float, outline: bool = False) -> None:
    length = float(np.hypot(*(np.asarray(end) - np.asarray(start))))
    if length < 1:
        return
    tip = min(0.6, head_px / length)
    if outline:  # a dark rim keeps the arrow visible on any floor
        cv2.arrowedLine(image, _pt(start), _pt(end), (0, 0, 0), thickness + 2, _AA,
                        tipLength=tip)
    cv2.arrowedLine(image, _pt(start), _pt(end), colour, thickness, _AA, tipLength=tip)


def _box_width(scale: float) -> int:
    return max(2, round(1.5 * scale))


def _draw_track(out: np.ndarray, track: dict, plane: GroundPlane | None, scale: float) -> bool:
    """The box and, when it can be placed, the facing arrow on the floor (then True)."""
    colour = track_colour(track["id"])
    x, y, bw, bh = (float(v) for v in track["box"])
    cv2.rectangle(out, (round(x), round(y)), (round(x + bw), round(y + bh)), colour,
                  _box_width(scale), _AA)
    deg = track.get("orientation_deg")
    return deg is not None and _floor_arrow(out, track, plane, float(deg), colour, scale)


def _draw_label(out: np.ndarray, track: dict, on_floor: bool, scale: float) -> None:
    """The tag ``id  P=0.93  90°`` on the box's top-left corner, and the compass glyph after
    it when the facing direction is not on the floor."""
    colour = track_colour(track["id"])
    deg = track.get("orientation_deg")
    label = f"{track['id']}  P={float(track.get('probability', 0.0)):.2f}"
    if deg is not None:
        label += f"  {float(deg):.0f}°"
    half = _box_width(scale) // 2
    tag = _label(out, label, (round(float(track["box"][0])) - half,
                              round(float(track["box"][1])) - half), colour, scale)
    if deg is not None and not on_floor:
        _compass(out, tag, float(deg), colour, scale)


def _floor_arrow(out: np.ndarray, track: dict, plane: GroundPlane | None, deg: float,
                 colour: tuple[int, int, int], scale: float) -> bool:
    """Draw the foot circle and the facing arrow on the floor; False when it cannot be."""
    if plane is None:
        return False
    x, y, bw, bh = (float(v) for v in track["box"])
    gx, gz = plane.foot_to_ground(x + bw / 2, y + bh)
    ground = np.array([float(gx), float(gz)])
    if not np.all(np.isfinite(ground)) or ground[1] <= 0.1:
        return False
    circle = np.radians(np.arange(0, 360, 10.0))
    ring = ground + FOOT_RADIUS_M * np.stack([np.cos(circle), np.sin(circle)], axis=1)
    tip = ground + ARROW_M * facing_vector(ground, deg)
    ends = np.vstack([ground, tip, ring])
    u, v = plane.ground_to_image(ends[:, 0], ends[:, 1])
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(v))):
        return False
    uv = np.stack([u, v], axis=1)
    shaft = uv[1] - uv[0]
    length = float(np.hypot(*shaft))
    if 0 < length < MIN_ARROW_SHARE * bw:
        uv[1] = uv[0] + shaft * (MIN_ARROW_SHARE * bw / length)
    thick = max(1, round(1.2 * scale))
    cv2.polylines(out, [np.round(uv[2:] * 16).astype(np.int32)], True, colour, thick, _AA,
                  shift=4)
    _arrow(out, uv[0], uv[1], colour, max(2, round(1.6 * scale)), 9 * scale, outline=True)
    return True


def _compass(out: np.ndarray, tag: tuple[int, int, int, int], deg: float,
             colour: tuple[int, int, int], scale: float) -> None:
    """A circle with an arrow at the end of the label ``tag`` (x0, y0, x1, y1), on the box's
    top corner: 0 points down (towards the viewer), 90 right, 180 up, 270 left."""
    x0, y0, x1, y1 = tag
    r = max(4.0, (y1 - y0) / 2 + 2 * scale)
    cx = x1 + r if x1 + 2 * r < out.shape[1] else x0 - r
    centre = np.array([cx, (y0 + y1) / 2])
    cv2.circle(out, _pt(centre), round(r), (25, 25, 25), -1, _AA)
    cv2.circle(out, _pt(centre), round(r), colour, max(1, round(scale)), _AA)
    a = np.radians(deg)
    tip = centre + 0.8 * r * np.array([np.sin(a), np.cos(a)])
    tail = centre - 0.3 * r * np.array([np.sin(a), np.cos(a)])
    _arrow(out, tail, tip, colour, max(1, round(1.3 * scale)), 0.6 * r)


def _label(out: np.ndarray, text: str, corner: tuple[int, int], colour: tuple[int, int, int],
           scale: float) -> tuple[int, int, int, int]:
    """``text`` on a filled tag in ``colour`` above ``corner`` (inside the image); a "°" is
    drawn as a small ring (the Hershey fonts have no degree sign). Returns the tag's
    ``(x0, y0, x1, y1)``."""
    font = 0.38 * scale
    thick = max(1, round(scale))
    parts = text.split("°")
    widths = [cv2.getTextSize(p, _FONT, font, thick)[0][0] for p in parts]
    th = cv2.getTextSize("0", _FONT, font, thick)[0][1]
    ring = max(1.5, 0.2 * th)
    pad = max(2, round(3 * scale))
    total = sum(widths) + (len(parts) - 1) * round(2 * ring + 2 * scale)
    h, w = out.shape[:2]
    x = int(np.clip(corner[0], 0, max(0, w - total - 2 * pad)))
    y_top = corner[1] - th - 2 * pad
    if y_top < 0:  # no room above the box: inside it, below its top edge
        y_top = corner[1] + 2 * thick
    y_top = int(np.clip(y_top, 0, max(0, h - th - 2 * pad)))
    tag = (x, y_top, x + total + 2 * pad, y_top + th + 2 * pad)
    cv2.rectangle(out, tag[:2], tag[2:], colour, -1)
    luma = 0.114 * colour[0] + 0.587 * colour[1] + 0.299 * colour[2]
    ink = (0, 0, 0) if luma > 110 else (255, 255, 255)
    cx = x + pad
    base = y_top + pad + th
    for i, (part, pw) in enumerate(zip(parts, widths, strict=True)):
        cv2.putText(out, part, (cx, base), _FONT, font, ink, thick, _AA)
        cx += pw
        if i < len(parts) - 1:
            cv2.circle(out, (round(cx + scale + ring), round(base - th + ring)), round(ring),
                       ink, max(1, round(0.8 * scale)), _AA)
            cx += round(2 * ring + 2 * scale)
    return tag


def _draw_status(out: np.ndarray, record: dict) -> None:
    """Frame number, timestamp, track count and total time on a dark strip, bottom left."""
    h, w = out.shape[:2]
    scale = _scale(w, h)
    parts = [f"frame {record.get('frame_number', record.get('frame', '?'))}"]
    if record.get("timestamp") is not None:
        parts.append(f"t={float(record['timestamp']):.2f} s")
    n = len(record.get("tracks", []))
    parts.append(f"{n} track{'s' if n != 1 else ''}")
    total = (record.get("timings_ms") or {}).get("total")
    if total is not None:
        parts.append(f"{float(total):.1f} ms")
    _text_box(out, "   ".join(parts), (0, h), 0.42 * scale, _TEXT, scale, anchor="bottom")


def _text_box(out: np.ndarray, text: str, corner: tuple[int, int], font: float,
              colour: tuple[int, int, int], scale: float, anchor: str = "top",
              bg: tuple[int, int, int] = (0, 0, 0), alpha: float = 0.6) -> int:
    """Text on a translucent strip with its left edge at ``corner[0]`` and its top (or
    bottom) at ``corner[1]``; returns the strip's height (px)."""
    thick = max(1, round(scale))
    (tw, th), base = cv2.getTextSize(text, _FONT, font, thick)
    pad = max(2, round(4 * scale))
    bh = th + base + 2 * pad
    h, w = out.shape[:2]
    x0 = max(0, corner[0])
    y0 = corner[1] - bh if anchor == "bottom" else corner[1]
    y0 = int(np.clip(y0, 0, max(0, h - bh)))
    x1, y1 = min(w, x0 + tw + 2 * pad), min(h, y0 + bh)
    roi = out[y0:y1, x0:x1]
    roi[:] = cv2.addWeighted(np.full_like(roi, bg), alpha, roi, 1 - alpha, 0)
    cv2.putText(out, text, (x0 + pad, y0 + pad + th), _FONT, font, colour, thick, _AA)
    return bh


def _draw_error(out: np.ndarray, message: str) -> None:
    """The error message, wrapped to the image width, on a dark red band in the middle."""
    h, w = out.shape[:2]
    scale = _scale(w, h)
    font = 0.55 * scale
    thick = max(1, round(scale))
    lines: list[str] = []
    for word in message.split():
        trial = f"{lines[-1]} {word}" if lines else word
        if lines and cv2.getTextSize(trial, _FONT, font, thick)[0][0] <= 0.9 * w:
            lines[-1] = trial
        else:
            lines.append(word)
    line_h = cv2.getTextSize("Ag", _FONT, font, thick)[0][1] + round(10 * scale)
    y = max(0, h // 2 - len(lines) * line_h // 2)
    for line in lines:
        tw = cv2.getTextSize(line, _FONT, font, thick)[0][0]
        y += _text_box(out, line, (max(0, (w - tw) // 2), y), font, (255, 255, 255), scale,
                       bg=(0, 0, 150), alpha=0.8)


class VideoSink:
    """An MP4 (``mp4v``) of annotated frames, written atomically.

    Opened at the first frame (its size is the video's), written to a temporary file beside
    ``path`` (its name keeps the ``.mp4`` suffix so OpenCV picks the container) and renamed
    to ``path`` by :meth:`close`; :meth:`abort` removes it. As a context manager it closes on
    success and aborts on an exception (Ctrl-C too).

    Parameters
    ----------
    path : Path
        Output ``.mp4``.
    fps : float
        Frame rate (frames per second), > 0.
    force : bool
        Replace an existing ``path``.

    Raises
    ------
    OutputExistsError
        ``path`` exists and not ``force`` (before any work).
    ConfigError
        Not a ``.mp4`` path, or a frame rate <= 0.
    """

    def __init__(self, path: Path, fps: float, force: bool = False) -> None:
        path = Path(path)
        if path.suffix.lower() != ".mp4":
            raise ConfigError(f"{path}: the video must be an .mp4 file")
        if not fps > 0:
            raise ConfigError(f"{path}: the video frame rate must be positive, got {fps}")
        check_writable(path, force)
        self.path = path
        self.fps = float(fps)
        self.force = force
        self.frames = 0
        self._size: tuple[int, int] | None = None
        self._writer: cv2.VideoWriter | None = None
        self._stack = ExitStack()  # holds the atomic_path of the open video
        self._result: Path | None = None
        self._closed = False

    def write(self, image: np.ndarray) -> None:
        """Append a frame (BGR or grey uint8, the first frame's size).

        The MPEG-4 encoder needs even sizes (it silently drops an odd last column or row):
        an odd width or height gets one black column or row on the right or at the bottom.

        Raises
        ------
        DataError
            A frame of another size than the first, a closed sink, or a video OpenCV cannot
            open.
        """
        if self._closed:
            raise DataError(f"{self.path}: the video is already closed")
        frame = _as_bgr(image)
        h, w = frame.shape[:2]
        if self._writer is None:
            self._open(w, h)
        elif (w, h) != self._size:
            raise DataError(f"{self.path}: frame {self.frames} is {w}x{h} but the video is "
                            f"{self._size[0]}x{self._size[1]}: annotate frames of one size")
        if w % 2 or h % 2:
            frame = cv2.copyMakeBorder(frame, 0, h % 2, 0, w % 2, cv2.BORDER_CONSTANT, value=0)
        self._writer.write(frame)
        self.frames += 1

    def _open(self, w: int, h: int) -> None:
        tmp = self._stack.enter_context(atomic_path(self.path, self.force))
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), self.fps,
                                 (w + w % 2, h + h % 2))
        if not writer.isOpened():
            self.abort()
            raise DataError(f"{self.path}: OpenCV cannot write an mp4v video of {w}x{h}: "
                            "check the OpenCV build (opencv-python-headless bundles FFmpeg)")
        self._writer = writer
        self._size = (w, h)

    def close(self) -> Path | None:
        """Finish the video and rename it to ``path``; ``None`` when no frame was written.
        Calling it again returns the same."""
        if not self._closed:
            self._closed = True
            if self._writer is not None:
                self._writer.release()
                self._writer = None
                self._stack.close()
                self._result = self.path
        return self._result

    def abort(self) -> None:
        """Stop and remove the temporary file (``path`` is left as it was)."""
        self._closed = True
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        # Unwinding atomic_path with an exception removes its temporary file, renames nothing.
        stop = DataError(f"{self.path}: video aborted")
        self._stack.__exit__(type(stop), stop, None)

    def __enter__(self) -> VideoSink:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
