"""The render check: does this machine's pybullet draw the pixels the kit was made with?

The kit's data, its shipped models and their scores come from official pybullet 3.2.7 on Linux. A
fork (``pybullet-arm64``) or another platform could draw other pixels, silently. Eight fixed postures'
renders (RGB and pybullet's segmentation) are kept in ``render_reference.npz``; :func:`check_renders`
draws them again and compares byte for byte, and where they differ says by how much: pixels that
differ, the largest channel difference, and the IoU of the body masks.

``bodyimage check-render`` runs it; ``tests/test_render_check.py`` runs it wherever the tests run.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bodyimage_lite.scene import PepperScene

REFERENCE = Path(__file__).with_name("render_reference.npz")
# Eight postures (radians, the paper's joint order, inside the babbling ranges): the arm relaxed, the
# range's corners, the hand entering the top-right corner (-1, -1, 1, -1), a small arm at the border.
POSTURES = np.array(
    [
        [0.0, -0.5, 0.5, 0.0],
        [-1.0, -1.0, 1.0, -1.0],
        [0.2, -1.0, 0.7, 0.9],
        [-0.5, -0.3, 0.9, 0.8],
        [0.3, -0.9, 0.3, -0.5],
        [-1.0, -0.1, 0.6, 1.0],
        [-0.8, -0.5, 0.2, -0.8],
        [-0.2, -0.6, 0.05, 0.4],
    ],
    dtype=np.float32,
)


@dataclass(frozen=True)
class PostureCheck:
    """One posture's comparison with the reference."""

    posture: tuple[float, ...]
    rgb_identical: bool
    seg_identical: bool
    pixels_differing: int  # RGB pixels where any channel differs (of 240 x 320)
    max_channel_difference: int  # 0-255
    body_mask_iou: float  # IoU of Pepper's pixels in the two segmentations (1.0 if both empty)

    @property
    def identical(self) -> bool:
        return self.rgb_identical and self.seg_identical


def render_postures(postures: np.ndarray = POSTURES) -> tuple[np.ndarray, np.ndarray, int]:
    """Render each posture: rgb (N, 240, 320, 3) uint8, seg (N, 240, 320) int32, and Pepper's body id."""
    with PepperScene() as scene:
        rgbs, segs = [], []
        for motor in postures:
            scene.set_posture(motor)
            rgb, seg = scene.render_segmented()
            rgbs.append(rgb.copy())
            segs.append(seg.copy())
        return np.stack(rgbs), np.stack(segs), scene.robot_id


def digest(rgb: np.ndarray, seg: np.ndarray) -> str:
    """One SHA-256 over all renders' bytes: what the reference file records, for a quick look."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(rgb).tobytes())
    h.update(np.ascontiguousarray(seg).tobytes())
    return h.hexdigest()


def write_reference(path: Path = REFERENCE) -> Path:
    """Render the postures with this machine's pybullet and keep them as the reference."""
    rgb, seg, body = render_postures()
    np.savez_compressed(path, postures=POSTURES, rgb=rgb, seg=seg, body_id=body, sha256=digest(rgb, seg))
    return path


def _body(seg: np.ndarray, body_id: int) -> np.ndarray:
    return (seg >= 0) & ((seg & ((1 << 24) - 1)) == body_id)


def check_renders(path: Path = REFERENCE) -> list[PostureCheck]:
    """Render the reference postures here and compare each with the reference file."""
    ref = np.load(path)
    rgb, seg, body = render_postures(ref["postures"])
    out = []
    for i, motor in enumerate(ref["postures"]):
        differ = np.any(rgb[i] != ref["rgb"][i], axis=-1)
        a, b = _body(seg[i], body), _body(ref["seg"][i], int(ref["body_id"]))
        union = int((a | b).sum())
        out.append(
            PostureCheck(
                posture=tuple(round(float(v), 3) for v in motor),
                rgb_identical=not differ.any(),
                seg_identical=bool(np.array_equal(seg[i], ref["seg"][i])),
                pixels_differing=int(differ.sum()),
                max_channel_difference=int(
                    np.abs(rgb[i].astype(np.int16) - ref["rgb"][i].astype(np.int16)).max()
                ),
                body_mask_iou=float((a & b).sum() / union) if union else 1.0,
            )
        )
    return out


def summary(checks: list[PostureCheck]) -> str:
    """A few lines a person reads: identical, or by how much each posture differs."""
    if all(c.identical for c in checks):
        return f"renders match the reference: {len(checks)} postures, RGB and segmentation byte-identical"
    lines = [
        f"renders differ from the reference in {sum(not c.identical for c in checks)} of {len(checks)} postures:"
    ]
    for c in checks:
        if not c.identical:
            lines.append(
                f"  posture {c.posture}: {c.pixels_differing} of 76800 RGB pixels differ (largest channel "
                f"difference {c.max_channel_difference}), body-mask IoU {c.body_mask_iou:.4f}"
                + ("" if c.seg_identical else ", segmentation differs")
            )
    lines.append(
        "The data sets this pybullet makes are then not the kit's: scores may shift. The reference was "
        "drawn by official pybullet 3.2.7 on Linux x86-64 (docs/platforms.md)."
    )
    return "\n".join(lines)
