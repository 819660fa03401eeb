"""Where and why the masks fail: the analyses behind docs/experiments.md and lessons 01-06.

All take :class:`bodyimage_lite.metrics.Scores` (per-sample predictions, masks and measures).
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy import ndimage

from bodyimage_lite.config import SettingError
from bodyimage_lite.inference import model_arm, predict
from bodyimage_lite.masks import (
    OBJECT_COVERAGE,
    body_mask,
    fully_covered,
    object_pixels,
    segment_true_mask,
    true_mask,
)
from bodyimage_lite.metrics import Scores, mask_match
from bodyimage_lite.pixels import area_downsample


def boundary_band(true_mask: np.ndarray, width: int = 1) -> np.ndarray:
    """Pixels within ``width`` pixels of the edge of the body, (N, h, w) bool (inside or outside)."""
    m = np.asarray(true_mask, bool)
    st = np.zeros((1, 3, 3), bool)
    st[0] = ndimage.generate_binary_structure(2, 1)
    grown = ndimage.binary_dilation(m, st, iterations=width)
    shrunk = ndimage.binary_erosion(m, st, iterations=width, border_value=1)
    return grown & ~shrunk


def where_masks_fail(ev: Scores, width: int = 1) -> dict:
    """Where the wrong mask components are: on the body's edge, inside it, or out in the world.

    Returns fractions of all wrong components (pred != true, R, G, B counted separately):
    "edge" (within ``width`` px of the true boundary), "body_interior" (missed inside the body),
    "world" (extra, far from the body), and "edge_area": the share of all components that are
    edge, for comparison. Also the counts "missed" and "extra".
    """
    true3 = np.broadcast_to(ev.true_mask[..., None], ev.pred_mask.shape)
    wrong = ev.pred_mask != true3
    edge = np.broadcast_to(boundary_band(ev.true_mask, width)[..., None], wrong.shape)
    n = max(int(wrong.sum()), 1)
    return {
        "edge": float((wrong & edge).sum() / n),
        "body_interior": float((wrong & ~edge & true3).sum() / n),
        "world": float((wrong & ~edge & ~true3).sum() / n),
        "edge_area": float(edge.mean()),
        "missed": int((true3 & ~ev.pred_mask).sum()),
        "extra": int((~true3 & ev.pred_mask).sum()),
    }


def missed_body(ev: Scores, width: int = 1) -> dict:
    """Which body components the mask drops: the share of true body components (R, G, B counted
    apart) predicted world, over all of them, per channel, on the outline band (within ``width`` px
    of the boundary) and inside it. Floats in [0, 1]; NaN where there is no such component."""
    true3 = np.broadcast_to(ev.true_mask[..., None], ev.pred_mask.shape)
    missed = true3 & ~ev.pred_mask
    edge = np.broadcast_to(boundary_band(ev.true_mask, width)[..., None], true3.shape)

    def share(where) -> float:
        n = int((true3 & where).sum())
        return float((missed & where).sum() / n) if n else float("nan")

    out = {"all": share(np.ones_like(true3)), "edge": share(edge), "interior": share(~edge)}
    for c, name in enumerate("RGB"):
        channel = np.zeros(true3.shape, bool)
        channel[..., c] = True
        out[name] = share(channel)
    return out


def error_rate_map(ev: Scores) -> np.ndarray:
    """How often each pixel's mask is wrong over the test set (any channel), (h, w) float in [0, 1]."""
    true3 = np.broadcast_to(ev.true_mask[..., None], ev.pred_mask.shape)
    return (ev.pred_mask != true3).any(-1).mean(0)


def mask_match_by_arm_size(ev: Scores, bins=(0, 0.01, 0.05, 0.1, 0.2, 1.0)) -> list[dict]:
    """Mean mask match by the fraction of the image the arm covers: small arms are the hard cases.

    Rows {"from", "to", "n", "mask_match"} (mask_match NaN for an empty bin); samples with no
    arm at all are a row of their own (from = to = 0).
    """
    area = ev.true_mask.mean((1, 2))
    edges = [(0.0, 0.0, area == 0)] + [
        (lo, hi, (area > lo) & (area <= hi)) for lo, hi in itertools.pairwise(bins)
    ]
    return [
        {
            "from": lo,
            "to": hi,
            "n": int(sel.sum()),
            "mask_match": float(ev.mask_match[sel].mean()) if sel.any() else float("nan"),
        }
        for lo, hi, sel in edges
    ]


# --- a sweep scored against the true render (lesson 06) -------------------------------------------


def sweep_against_truth(model, threshold: float, scene, motors, size=(60, 80)) -> dict:
    """Score the network's mask against the true render for each posture (a Fig. 7 sweep, say).

    ``motors`` (n, n_joints) radians in the model's joints; ``scene`` a
    :class:`bodyimage_lite.scene.PepperScene` babbling the same joints (its 240x320
    render and segmentation); ``size`` (h, w) the network's output size. The ground truth is a
    data set's: the segmentation's body mask area-averaged to ``size``, at least half covered
    (:func:`bodyimage_lite.masks.segment_true_mask`). Returns a dict:

    - "motor" (n, n_joints) float64 rad; "iou" (n,) float (:func:`metrics.mask_match`, 1 where both are empty);
    - "pred_fraction" (n,): share of the R, G, B components predicted as body (e_hat <= T);
    - "true_fraction" (n,): share of the pixels that are body (the same share of components);
    - "pred_mask" (n, h, w, 3) bool, "true_mask" (n, h, w) bool, "s_hat" (n, h, w, 3) float32 in
      [0, 1], "clean" (n, h, w, 3) uint8 (the render area-averaged to ``size``).
    """
    arm = model_arm(model)
    if tuple(scene.arm.joint_names) != tuple(arm.joint_names):
        raise SettingError(
            f"the model moves {', '.join(arm.joint_names)} but the scene babbles "
            f"{', '.join(scene.arm.joint_names)}; make the scene with PepperScene(arm=arm_for(model.config.joints))",
            "scene",
        )
    motor = arm.check_motor(motors)
    s_hat, e_hat = predict(model, motor)
    if s_hat.shape[1:3] != tuple(size):
        raise ValueError(
            f"the model predicts {s_hat.shape[1]}x{s_hat.shape[2]} images, not {size[0]}x{size[1]}"
        )
    true, clean = [], []
    for m in motor:
        render, mask = scene.render(m)
        true.append(segment_true_mask(mask, size))
        clean.append(area_downsample(render, size))
    truth, pred_mask = np.stack(true), body_mask(e_hat, threshold)
    return {
        "motor": motor,
        "iou": mask_match(pred_mask, truth),
        "pred_fraction": pred_mask.mean((1, 2, 3)),
        "true_fraction": truth.mean((1, 2)),
        "pred_mask": pred_mask,
        "true_mask": truth,
        "s_hat": s_hat,
        "clean": np.stack(clean),
    }


# --- a window on the arm's outline (lesson 02) ------------------------------------------------------


def outline_window(coverage, size=(15, 20)) -> tuple[int, int, int, int]:
    """A window (r0, r1, c0, c1) of ``size`` (h, w) pixels, inside the image, centred on the body's outline.

    coverage (H, W): the fraction of each pixel that is body (float in [0, 1]) or a bool mask. The
    outline is the pixels partly covered (0 < coverage < 1), or, where there are none (a 0/1 mask),
    the body pixels next to the world (:func:`boundary_band`). The centre is the outline pixel nearest
    to the outline's mean position; with no body at all, the image's centre.
    """
    cov = np.asarray(coverage, np.float32)
    big_h, big_w = cov.shape
    h, w = min(size[0], big_h), min(size[1], big_w)
    edge = (cov > 0) & ~fully_covered(cov)
    if not edge.any():
        body = true_mask(cov)
        edge = boundary_band(body[None])[0] & body
    if edge.any():
        pts = np.argwhere(edge)
        r, c = pts[np.argmin(((pts - pts.mean(0)) ** 2).sum(1))]
    else:
        r, c = big_h // 2, big_w // 2
    r0 = int(np.clip(r - h // 2, 0, big_h - h))
    c0 = int(np.clip(c - w // 2, 0, big_w - w))
    return r0, r0 + h, c0, c0 + w


def object_in_mask(
    pred_mask: np.ndarray, object_coverage: np.ndarray, min_coverage: float = OBJECT_COVERAGE
) -> dict:
    """How much of a scenario's object (a held tool, a distractor) the body mask takes.

    pred_mask (N, h, w, 3) bool (e_hat <= T); object_coverage (N, h, w) float in [0, 1], the
    object's share of each pixel (``Dataset.extra_coverage[name]``). Components count separately,
    as in the mask match. Returns {"share": the fraction of all the object's components predicted
    body, "per_sample": (N,) that fraction per sample (NaN where the object is not in view),
    "n_components": how many object components there were}.
    """
    obj = np.broadcast_to(object_pixels(object_coverage, min_coverage)[..., None], pred_mask.shape)
    inside = (obj & pred_mask).sum((1, 2, 3))
    total = obj.sum((1, 2, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        per_sample = np.where(total > 0, inside / np.maximum(total, 1), np.nan)
    return {
        "share": float(inside.sum() / max(int(total.sum()), 1)),
        "per_sample": per_sample,
        "n_components": int(total.sum()),
    }
