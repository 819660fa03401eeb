"""Pictures for the explorer's panels: colour maps, the agreement colours, the stick figure, PNGs.

Everything returns uint8 RGB arrays at the network's size (the browser scales them up, pixelated),
except the stick figure, which is drawn at its display size. All of it is numpy and PIL: a few
milliseconds per change.
"""

from __future__ import annotations

import functools
import io
import itertools

import matplotlib
import numpy as np
from PIL import Image, ImageDraw

from bodyimage_lite.config import PAPER_JOINTS
from bodyimage_lite.explorer import kinematics
from bodyimage_lite.masks import AGREEMENT_COLOURS

ERROR_CMAP = "viridis"


@functools.lru_cache(maxsize=4)
def colour_table(name: str = ERROR_CMAP, n: int = 256) -> np.ndarray:
    """(n, 3) uint8: a matplotlib colour map sampled at n levels."""
    return (matplotlib.colormaps[name](np.linspace(0, 1, n))[:, :3] * 255 + 0.5).astype(np.uint8)


def colourise(values: np.ndarray, vmax: float, name: str = ERROR_CMAP) -> np.ndarray:
    """Values (h, w) >= 0 through a colour map over [0, vmax] (above vmax: the top colour) -> (h, w, 3) uint8."""
    table = colour_table(name)
    idx = np.clip(np.asarray(values, np.float64) / float(vmax), 0.0, 1.0) * (len(table) - 1)
    return table[(idx + 0.5).astype(np.intp)]


def hex_colour(rgb) -> str:
    return "#{:02x}{:02x}{:02x}".format(*(int(v) for v in rgb))


def gradient_css(
    vmax: float = 1.0, name: str = ERROR_CMAP, stops: int = 11, direction: str = "to top"
) -> str:
    """A CSS linear-gradient of the colour map (for the colour bar)."""
    table = colour_table(name)
    cols = [hex_colour(table[round(k * (len(table) - 1) / (stops - 1))]) for k in range(stops)]
    return f"linear-gradient({direction}, {', '.join(cols)})"


def agreement_colours() -> np.ndarray:
    """(4, 3) uint8: Fig. 6's agreement colours, in the order of :data:`bodyimage_lite.masks.AGREEMENT`."""
    return np.array([[int(c[i : i + 2], 16) for i in (1, 3, 5)] for c in AGREEMENT_COLOURS], np.uint8)


def agreement_image(codes: np.ndarray) -> np.ndarray:
    """Agreement codes (h, w) (:func:`bodyimage_lite.masks.pixel_agreement`) -> (h, w, 3) uint8."""
    return agreement_colours()[np.asarray(codes, np.intp)]


def to_uint8(image: np.ndarray) -> np.ndarray:
    """A float image in [0, 1] (or a bool mask) -> uint8 RGB."""
    a = np.asarray(image)
    out = a if a.dtype == np.uint8 else (np.clip(a.astype(np.float32), 0, 1) * 255 + 0.5).astype(np.uint8)
    if out.ndim == 2:
        out = np.repeat(out[..., None], 3, axis=2)
    return out


def png(image: np.ndarray) -> bytes:
    """PNG bytes of a uint8 (h, w, 3) image (fast settings: low compression)."""
    buf = io.BytesIO()
    Image.fromarray(to_uint8(image)).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


# --- the stick figure ----------------------------------------------------------------------------
# Three orthographic views of the upper body, torso frame (x forward, y left, z up), metres.
# Each view: (title, horizontal axis, its sign, vertical axis, its sign, (h range), (v range)).
VIEWS = (
    ("front", 1, 1.0, 2, 1.0, (-0.62, 0.38), (-0.42, 0.58)),  # facing Pepper: its right arm on the left
    ("right side", 0, 1.0, 2, 1.0, (-0.38, 0.62), (-0.42, 0.58)),  # Pepper faces right
    ("top", 1, -1.0, 0, 1.0, (-0.38, 0.62), (-0.42, 0.58)),  # from above, forward up
)
ARM_COLOURS = ("#2f6fd6", "#e08a1e", "#303030")  # upper arm, forearm, hand
BODY_COLOUR = "#b9bec6"
GHOST_COLOUR = "#9fd39a"


def _project(point, view, size: int, pad: int) -> tuple[float, float]:
    _, ha, hs, va, vs, (h0, h1), (v0, v1) = view
    h = hs * point[ha]
    x = pad + (h - h0) / (h1 - h0) * (size - 2 * pad)
    y = size - pad - (vs * point[va] - v0) / (v1 - v0) * (size - 2 * pad)
    return x, y


def _box(x, y, z) -> np.ndarray:
    """The 8 corners of an axis-aligned box, torso frame."""
    return np.array([[a, b, c] for a in x for b in y for c in z], np.float64)


# Torso and the leg/base below it, as boxes (roughly Pepper's, for orientation only).
TORSO_BOX = _box((-0.11, 0.05), (-0.12, 0.12), (-0.1, 0.25))
LEG_BOX = _box((-0.13, 0.08), (-0.1, 0.1), (-0.6, -0.1))


def _hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The convex hull of 2-D points (Andrew's monotone chain), counter-clockwise."""
    pts = sorted(set(points))
    if len(pts) < 3:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for q in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return lower[:-1] + upper[:-1]


def _view_projector(v: int, big: int, k: int):
    view = VIEWS[v]

    def p(point):
        x, y = _project(point, view, big, 6 * k)
        return (x + v * big, y)

    return p


CAMERA_COLOUR = "#d63a2f"
SIGHT = 0.45  # length of the camera's line of sight in the figure (m)


def _draw_camera(d, p, position, forward, colour: str, k: int) -> None:
    """The camera (a dot) and its line of sight, torso frame (m), through the projector ``p``."""
    d.line([p(position), p(position + SIGHT * forward)], fill=colour, width=k)
    cx, cy = p(position)
    d.ellipse([cx - 3 * k, cy - 3 * k, cx + 3 * k, cy + 3 * k], fill=colour)


@functools.lru_cache(maxsize=8)
def _stick_background(size: int, k: int, camera: bool = True) -> Image.Image:
    """What does not move: the three views' frames and titles, the body, the left arm and, with
    ``camera`` (the head fixed), the camera."""
    big = size * k
    canvas = Image.new("RGB", (3 * big, big), "white")
    d = ImageDraw.Draw(canvas)
    left = kinematics.left_arm_points()
    cam, forward = kinematics.camera_pose()
    head = kinematics.NECK + np.array([0.02, 0.0, 0.13])
    for v, view in enumerate(VIEWS):
        ox, p = v * big, _view_projector(v, big, k)
        if v:
            d.line([(ox, 0), (ox, big)], fill="#dddddd", width=k)
        d.text((ox + 6 * k, 4 * k), view[0], fill="#555555", font_size=11 * k)
        # torso, head, left arm (held at 0: straight forward)
        for box in (LEG_BOX, TORSO_BOX):
            d.polygon(_hull([p(c) for c in box]), fill="#e7e9ec", outline=BODY_COLOUR, width=k)
        d.line([p(kinematics.SHOULDER), p(kinematics.LEFT_SHOULDER)], fill=BODY_COLOUR, width=3 * k)
        hx, hy = p(head)
        r = 0.1 / (view[5][1] - view[5][0]) * (big - 12 * k)
        d.ellipse([hx - r, hy - r, hx + r, hy + r], fill="#e7e9ec", outline=BODY_COLOUR, width=k)
        d.line([p(left[n]) for n in kinematics.POINTS], fill=BODY_COLOUR, width=3 * k)
        if camera:  # the camera and where it looks
            _draw_camera(d, p, cam, forward, CAMERA_COLOUR, k)
    return canvas


def stick_figure(motor, ghost=None, size: int = 150, supersample: int = 2, joints=PAPER_JOINTS) -> np.ndarray:
    """Pepper's upper body with the right arm in posture ``motor`` (n_joints,) rad, in the order of
    ``joints`` (default: the paper's four), in three orthographic views of the torso frame (front,
    right side, top), drawn from :mod:`kinematics`; the bottom camera and its line of sight in red
    (where the head joints put it, when ``joints`` has them). ``ghost``: another posture, same
    joints, drawn faintly (the nearest training posture; its line of sight too when the head moves).
    Returns (size, 3*size, 3) uint8."""
    k = supersample
    big = size * k
    head = kinematics.moves_head(joints)
    canvas = _stick_background(size, k, camera=not head).copy()
    d = ImageDraw.Draw(canvas)
    arm = kinematics.arm_points(motor, joints)
    ghost_arm = kinematics.arm_points(ghost, joints) if ghost is not None else None
    cams = []  # (position, forward, colour): the moving camera, the ghost's under the posture's
    if head:
        if ghost is not None:
            cams.append((*kinematics.camera_pose(*kinematics.head_angles(ghost, joints)), GHOST_COLOUR))
        cams.append((*kinematics.camera_pose(*kinematics.head_angles(motor, joints)), CAMERA_COLOUR))
    for v in range(len(VIEWS)):
        p = _view_projector(v, big, k)
        for position, forward, colour in cams:
            _draw_camera(d, p, position, forward, colour, k)
        if ghost_arm is not None:
            d.line([p(ghost_arm[n]) for n in kinematics.POINTS], fill=GHOST_COLOUR, width=2 * k)
        pts = [p(arm[n]) for n in kinematics.POINTS]
        for (a, b), colour in zip(itertools.pairwise(pts), ARM_COLOURS):
            d.line([a, b], fill=colour, width=4 * k)
        for x, y in pts[:-1]:
            d.ellipse(
                [x - 3.5 * k, y - 3.5 * k, x + 3.5 * k, y + 3.5 * k], fill="white", outline="#303030", width=k
            )
    return np.asarray(canvas.reduce(k) if k > 1 else canvas)


def agreement_colours_hex() -> tuple[str, ...]:
    """Fig. 6's agreement colours as CSS hex strings (``figures.AGREEMENT_COLOURS``)."""
    return tuple(AGREEMENT_COLOURS)
