"""Tiny generated person windows with a known body orientation, and person-free clutter.

Not a model of real people: a figure whose silhouette says its orientation (front: wide torso
and a light face, back: wide torso and dark hair, left/right: a narrow torso with the nose
and the arms towards the facing side), on a noisy background, in the 1:2 window convention
(person 3/4 of the height, centred). Enough for tests to check that the experts learn,
separate people from clutter and read orientations, in seconds.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from frogcli.io.peds import PersonWindows


def _background(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    h, w = shape
    base = rng.integers(60, 200, 3).astype(np.float32)
    img = np.tile(base, (h, w, 1)) + rng.normal(0, 12, (h, w, 3))
    for _ in range(int(rng.integers(2, 6))):
        colour = rng.integers(0, 255, 3).tolist()
        if rng.random() < 0.5:
            p1 = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            p2 = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            cv2.line(img, p1, p2, colour, int(rng.integers(1, 4)))
        else:
            x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
            cv2.rectangle(img, (x, y), (x + int(rng.integers(4, w // 2 + 5)),
                                        y + int(rng.integers(4, h // 3 + 5))), colour, -1)
    return img


def render_person(orientation_deg: float, rng: np.random.Generator, width: int = 48,
                  height: int = 96) -> np.ndarray:
    """One 1:2 window of a figure facing ``orientation_deg`` (0, 90, 180 or 270).

    Returns
    -------
    window : (height, width, 3) uint8 BGR
    """
    img = _background((height, width), rng)
    k = round(orientation_deg / 90.0) % 4
    cx = width / 2 + rng.normal(0, 1.0)
    top = height / 8 + rng.normal(0, 1.0)
    tall = 0.75 * height
    head_r = tall / 14
    cloth = rng.integers(20, 120, 3).tolist()
    legs = rng.integers(10, 90, 3).tolist()
    half_w = tall * (0.14 if k in (0, 2) else 0.08)
    body_top, hip = top + 2 * head_r, top + 0.55 * tall
    cv2.rectangle(img, (int(cx - half_w), int(body_top)), (int(cx + half_w), int(hip)), cloth, -1)
    leg_w = max(int(half_w * 0.45), 2)
    for dx in ((-half_w * 0.5, half_w * 0.5) if k in (0, 2) else (0.0,)):
        x = int(cx + dx)
        cv2.rectangle(img, (x - leg_w // 2, int(hip)), (x + leg_w // 2, int(top + tall)), legs, -1)
    skin = [110, 150, 200]
    hair = [25, 25, 35]
    centre = (int(cx), int(top + head_r))
    cv2.circle(img, centre, int(head_r), hair if k == 2 else skin, -1)
    if k == 0:
        cv2.circle(img, (int(cx), int(top + 0.6 * head_r)), int(head_r * 0.9), hair, -1)
        cv2.circle(img, (int(cx), int(top + 1.2 * head_r)), int(head_r * 0.7), skin, -1)
    elif k in (1, 3):
        side = 1 if k == 1 else -1
        nose = (int(cx + side * head_r * 1.3), int(top + head_r * 1.1))
        cv2.circle(img, nose, max(int(head_r * 0.35), 1), skin, -1)
        arm_x = int(cx + side * half_w * 1.8)
        cv2.line(img, (int(cx), int(body_top + 3)), (arm_x, int(body_top + tall * 0.25)),
                 cloth, max(leg_w - 1, 2))
    img += rng.normal(0, 4, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def person_windows(n_per_orientation: int, seed: int, width: int = 48,
                   height: int = 96) -> PersonWindows:
    """``4 × n_per_orientation`` figures at 0, 90, 180, 270° (each its own group)."""
    rng = np.random.default_rng(seed)
    angles = np.repeat([0.0, 90.0, 180.0, 270.0], n_per_orientation)
    windows = np.stack([render_person(a, rng, width, height) for a in angles])
    names = np.asarray([f"synth-{i:04d}" for i in range(len(angles))])
    return PersonWindows(windows, names.copy(), angles, names)


def clutter_images(count: int, seed: int, size: tuple[int, int] = (160, 240)) -> list[np.ndarray]:
    """Person-free clutter images ``(H, W, 3)`` uint8 of ``size = (W, H)`` px."""
    rng = np.random.default_rng(seed)
    w, h = size
    return [np.clip(_background((h, w), rng), 0, 255).astype(np.uint8) for _ in range(count)]


def write_peds_folders(root: Path, n_per_orientation: int = 12, n_negatives: int = 8,
                       seed: int = 0) -> dict[str, Path]:
    """Write a tiny pedestrian data set in the layout ``frog train-experts`` reads.

    ``root/inria-pos/cropNNNNNNa.png`` (96×160: a 64×128 window with a 16 px border),
    ``root/viper-orientation/`` (tight 27×72 crops and ``labels.csv``, orientations
    0/90/180/270), ``root/negatives/`` (clutter images).

    Returns
    -------
    dict of the three folders by name (``inria``, ``viper``, ``negatives``)
    """
    root = Path(root)
    rng = np.random.default_rng(seed)
    folders = {"inria": root / "inria-pos", "viper": root / "viper-orientation",
               "negatives": root / "negatives"}
    for folder in folders.values():
        folder.mkdir(parents=True, exist_ok=True)
    for i in range(4 * n_per_orientation):
        window = render_person(90.0 * (i % 4), rng, 64, 128)
        crop = cv2.copyMakeBorder(window, 16, 16, 16, 16, cv2.BORDER_REPLICATE)
        cv2.imwrite(str(folders["inria"] / f"crop{i // 2:06d}{'ab'[i % 2]}.png"), crop)
    rows = ["file,person_id,camera,orientation_deg"]
    for i in range(4 * n_per_orientation):
        angle = 90.0 * (i % 4)
        window = render_person(angle, rng, 48, 96)
        tight = window[12:84, 10:37]
        name = f"{i // 2:03d}_{int(angle)}_{i % 2 + 1}.png"
        cv2.imwrite(str(folders["viper"] / name), tight)
        rows.append(f"{name},{i // 2:03d},{i % 2 + 1},{int(angle)}")
    (folders["viper"] / "labels.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    for i, image in enumerate(clutter_images(n_negatives, seed + 1)):
        cv2.imwrite(str(folders["negatives"] / f"clutter{i:02d}.png"), image)
    return folders
