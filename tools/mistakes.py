"""The exercises' checks on trial: a right answer per check (:data:`RIGHT`), the typical mistakes
(:data:`WRONG`: the check, a wrong function, a piece of the hint it must get, the mistake in words),
and the teacher's guide's tables of mistakes made from them (:func:`guide_with_tables`, written by
``python tools/guide_hints.py``). ``tests/test_checks.py`` asserts on them: each right answer passes,
each mistake gets its hint, and the guide's tables are the checks' own answers.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import torch.nn.functional as F
from scipy import ndimage
from scipy.optimize import brentq
from scipy.stats import norm
from skimage.measure import block_reduce
from sklearn.mixture import GaussianMixture
from sklearn.neighbors import NearestNeighbors

from bodyimage_lite import checks
from bodyimage_lite.checks import ExerciseFailed
from bodyimage_lite.config import ARM

NUMBER = {name: number for number, (name, _) in checks.EXERCISES.items()}


# --- right answers -------------------------------------------------------------------------------------


def _neighbours(motor, k, skip_self=False):
    dist = np.linalg.norm(motor[:, None] - motor[None], axis=-1)
    order = np.argsort(dist, axis=1)
    return order[:, 1 : k + 1] if skip_self else order[:, :k]


def knn_variance(motor, sensors, k):
    return sensors[_neighbours(motor, k)].var(axis=1, ddof=1)


def body_from_variance(variance, threshold):
    return variance.mean(axis=0) <= threshold


def samples_needed(n_ref, d_ref, d):
    return n_ref ** (d / d_ref)


def composite(render, mask, background):
    return np.where(mask[..., None], render, background)


def area_downsample(image, factor):
    h, w, c = image.shape
    return image.reshape(h // factor, factor, w // factor, factor, c).mean(axis=(1, 3))


def _coverage(mask, factor):
    h, w = mask.shape
    return mask.reshape(h // factor, factor, w // factor, factor).mean(axis=(1, 3))


def ground_truth_mask(mask, factor):
    return _coverage(mask, factor) >= 0.5


def paper_losses(s_hat, e_hat, s):
    err = (s_hat - s).abs()
    return err.mean(), (e_hat - err).abs().mean()


def lr_schedule(it, iterations, lr_start, lr_end):
    return lr_start + (lr_end - lr_start) * it / (iterations - 1)


def alpha_schedule(it, iterations, fraction):
    return min(1.0, it / (fraction * iterations))


def _roots(weights, means, stds):
    (w1, w2), (m1, m2), (s1, s2) = weights, means, stds
    a = 1 / (2 * s2**2) - 1 / (2 * s1**2)
    b = m1 / s1**2 - m2 / s2**2
    c = m2**2 / (2 * s2**2) - m1**2 / (2 * s1**2) + math.log(w1 * s2 / (w2 * s1))
    return np.array([-c / b]) if abs(a) < 1e-12 else np.roots([a, b, c]).real


def equal_posterior_threshold(weights, means, stds):
    r = _roots(weights, means, stds)
    return float(r[(r >= min(means)) & (r <= max(means))][0])


def _fit(errors):
    gmm = GaussianMixture(n_components=2, n_init=5, random_state=0).fit(errors.reshape(-1, 1))
    return gmm.weights_, gmm.means_.ravel(), np.sqrt(gmm.covariances_.ravel())


def gmm_threshold(errors):
    return equal_posterior_threshold(*_fit(errors))


def _iou(pred, true):
    inter, union = (pred & true).sum(axis=(1, 2, 3)), (pred | true).sum(axis=(1, 2, 3))
    return inter, union


def mask_match(pred_mask, true_mask):
    inter, union = _iou(pred_mask, true_mask[..., None])
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


def appearance_match(s_hat, clean, pred_mask, true_mask, empty=1.0):
    inter = pred_mask & true_mask[..., None]
    n = inter.sum(axis=(1, 2, 3))
    total = (np.abs(s_hat - clean) * inter).sum(axis=(1, 2, 3))
    return np.where(n > 0, 1 - total / np.maximum(n, 1), empty)


def sweep_postures(base, joint, n_steps):
    out = np.tile(base, (n_steps, 1))
    out[:, joint] = np.linspace(*ARM.joint_ranges[joint], n_steps)
    return out


def worst_posture(motors, ious):
    i = int(np.argmin(ious))
    return i, motors[i]


def object_share(pred_mask, object_coverage):
    obj = np.broadcast_to((object_coverage >= 0.5)[..., None], pred_mask.shape)
    return float((obj & pred_mask).sum() / obj.sum())


def touching_samples(arm_coverage, object_coverage):
    four = ndimage.generate_binary_structure(2, 1)[None]
    return ((object_coverage > 0) & ndimage.binary_dilation(arm_coverage > 0, four)).any((1, 2))


def _touching_eight(arm_coverage, object_coverage):
    grown = ndimage.binary_dilation(arm_coverage > 0, np.ones((1, 3, 3), bool))
    return ((object_coverage > 0) & grown).any((1, 2))


def _touching_stack(arm_coverage, object_coverage):
    return ((object_coverage > 0) & ndimage.binary_dilation(arm_coverage > 0)).any((1, 2))  # a 3-D cross


def _touching_rolled(arm_coverage, object_coverage):
    m = arm_coverage > 0
    grown = m | np.roll(m, 1, 1) | np.roll(m, -1, 1) | np.roll(m, 1, 2) | np.roll(m, -1, 2)
    return ((object_coverage > 0) & grown).any((1, 2))


def _share_per_sample(pred_mask, object_coverage):
    obj = np.broadcast_to((object_coverage >= 0.5)[..., None], pred_mask.shape)
    return float(np.mean([(o & p).sum() / o.sum() for o, p in zip(obj, pred_mask) if o.sum()]))


def _gmm_variances_as_stds(errors):
    w, m, s = _fit(errors)
    return equal_posterior_threshold(w, m, s**2)


def _knn_mask(
    train_motor,
    train_images,
    query_motor,
    k,
    ranges,
    threshold,
    scale=255.0,
    ddof=1,
    norm=True,
    skip=0,
    std=False,
):
    lo, hi = np.asarray(ranges, float).T if norm else (-1.0, 1.0)
    dist = np.linalg.norm(
        (2 * (query_motor - lo) / (hi - lo) - 1)[:, None] - (2 * (train_motor - lo) / (hi - lo) - 1)[None],
        axis=-1,
    )
    idx = np.argsort(dist, axis=1)[:, skip : k + skip]
    spread = (train_images[idx] / scale).std if std else (train_images[idx] / scale).var
    return spread(axis=1, ddof=ddof) <= threshold


def knn_body_mask(train_motor, train_images, query_motor, k, ranges, threshold):
    return _knn_mask(train_motor, train_images, query_motor, k, ranges, threshold)


def _reach(n, match, target, log=True, nan_as_zero=True, unit_step=False):
    x = np.log2(np.asarray(n, float)) if log else np.asarray(n, float)
    m = np.nan_to_num(match, nan=0.0) if nan_as_zero else np.asarray(match, float)
    above = np.flatnonzero(m >= target)
    if len(above) == 0:
        return None
    i = above[0]
    if i == 0:
        return float(n[0])
    xi = x[i - 1] + (target - m[i - 1]) / (m[i] - m[i - 1]) * (1.0 if unit_step else x[i] - x[i - 1])
    return float(2**xi if log else xi)


def samples_to_reach(n, match, target):
    return _reach(n, match, target)


RIGHT = {
    "knn_variance": knn_variance,
    "body_from_variance": body_from_variance,
    "samples_needed": samples_needed,
    "composite": composite,
    "area_downsample": area_downsample,
    "ground_truth_mask": ground_truth_mask,
    "paper_losses": paper_losses,
    "schedules": (lr_schedule, alpha_schedule),
    "equal_posterior_threshold": equal_posterior_threshold,
    "gmm_threshold": gmm_threshold,
    "mask_match": mask_match,
    "appearance_match": appearance_match,
    "sweep_postures": sweep_postures,
    "worst_posture": worst_posture,
    "object_share": object_share,
    "touching_samples": touching_samples,
    "knn_body_mask": knn_body_mask,
    "samples_to_reach": samples_to_reach,
}


def run(name, fn):
    """Run the check ``name`` on ``fn`` (a pair of functions for the schedules)."""
    check = getattr(checks, name)
    return check(*fn) if isinstance(fn, tuple) else check(fn)


# --- typical mistakes: (check, wrong function, a piece of the hint it must get) ------------------------


def _sweep_others_zero(base, joint, n_steps):
    return sweep_postures(np.zeros(4), joint, n_steps)


def _sweep_arange(base, joint, n_steps):
    out = np.tile(base, (n_steps, 1))
    lo, hi = ARM.joint_ranges[joint]
    out[:, joint] = np.arange(lo, hi, (hi - lo) / n_steps)
    return out


def _sweep_no_end(base, joint, n_steps):
    out = np.tile(base, (n_steps, 1))
    out[:, joint] = np.linspace(*ARM.joint_ranges[joint], n_steps, endpoint=False)
    return out


def _sweep_full_range(base, joint, n_steps):
    out = np.tile(base, (n_steps, 1))
    out[:, joint] = np.linspace(-1, 1, n_steps)
    return out


def _one_channel(render, mask, background):
    out = background.copy()
    out[..., 0][mask] = render[..., 0][mask]
    return out


def _fit_without_reshape(errors):
    """Fits the mixture on the errors as they come: sklearn refuses 1-D and 4-D arrays."""
    GaussianMixture(n_components=2, n_init=5, random_state=0).fit(errors)
    return 0.0


def _sorted_distances(m, s, k):
    dist = np.linalg.norm(m[:, None] - m[None], axis=-1)
    return s[np.sort(dist, axis=1)[:, :k]].var(axis=1, ddof=1)


def _ground_truth_via_images(m, f):
    return area_downsample(m, f) >= 0.5  # 2.2's block mean, written for (H, W, C), on an (H, W) mask


def _gt_rows_cols(m, f):
    h, w = m.shape
    return m.reshape(h // f, w // f, f, f).mean(axis=(2, 3)) >= 0.5


def _threshold_unnormalised(weights, means, stds):
    """The crossing without the 1/std in front of each Gaussian."""
    (w1, w2), (m1, m2), (s1, s2) = weights, means, stds
    a = 1 / (2 * s2**2) - 1 / (2 * s1**2)
    b = m1 / s1**2 - m2 / s2**2
    c = m2**2 / (2 * s2**2) - m1**2 / (2 * s1**2) + math.log(w1 / w2)
    r = np.array([-c / b]) if abs(a) < 1e-12 else np.roots([a, b, c]).real
    return float(r[(r >= min(means)) & (r <= max(means))][0])


def _mask_match_no_colour_axis(p, t):
    inter, union = (p & t).sum(axis=(1, 2, 3)), (p | t).sum(axis=(1, 2, 3))
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


def _mask_match_integer(p, t):
    inter, union = _iou(p, t[..., None])
    return np.where(union > 0, inter // np.maximum(union, 1), 1)


def _appearance_one_number(sh, c, p, t):
    inter = p & t[..., None]
    return 1 - np.abs(sh - c)[inter].mean()


def _sweep_transposed(base, joint, n_steps):
    return sweep_postures(base, joint, n_steps).T


def _sweep_wrong_column(base, joint, n_steps):
    out = np.tile(base, (n_steps, 1))
    out[:, (joint + 1) % 4] = np.linspace(*ARM.joint_ranges[joint], n_steps)
    return out


def _knn_mask_data_range(m, i, q, k, r, t):
    return _knn_mask(m, i, q, k, list(zip(m.min(0), m.max(0))), t)


def _reach_last_crossing(n, m, t):
    m0 = np.nan_to_num(np.asarray(m, float), nan=0.0)
    starts = np.flatnonzero((m0[1:] >= t) & (m0[:-1] < t))
    if len(starts) <= 1:
        return _reach(n, m, t)
    j = starts[-1]
    return _reach(n[j:], m[j:], t)


def _reach_index_minus_one(n, m, t):
    """Interpolates from the point before the first one reached, even when that is the first point."""
    m0 = np.nan_to_num(np.asarray(m, float), nan=0.0)
    hit = np.flatnonzero(m0 >= t)
    if not len(hit):
        return None
    i = int(hit[0])
    x = np.log2(np.asarray(n, float))
    f = (t - m0[i - 1]) / (m0[i] - m0[i - 1]) if m0[i] != m0[i - 1] else 0.0
    return float(2 ** (x[i - 1] + f * (x[i] - x[i - 1])))


# Each typical mistake: (check, wrong function, a piece of the first hint it must get, the mistake in
# the teacher's words). docs/teaching.md's tables of mistakes are made from this list by
# `python tools/guide_hints.py` (and a test below keeps them equal): what the guide says a check
# answers is what the check answers.
WRONG = [
    (
        "knn_variance",
        lambda m, s, k: s[_neighbours(m, k)].var(axis=1),
        "population variance",
        "`ddof=0`, the population variance",
    ),
    (
        "knn_variance",
        lambda m, s, k: s[_neighbours(m, k, skip_self=True)].var(axis=1, ddof=1),
        "counts itself",
        "leaving the sample itself out of its k neighbours (`[:, 1:k+1]`)",
    ),
    (
        "knn_variance",
        lambda m, s, k: np.tile(s.var(axis=0, ddof=1), (len(s), 1)),
        "variance over all samples",
        "the variance over all samples (`sensors.var(0)`) instead of over each sample's neighbours",
    ),
    (
        "knn_variance",
        lambda m, s, k: s[_neighbours(m, k)].var(axis=2, ddof=1),
        "over the k neighbours",
        "the variance over the wrong axis of `sensors[neighbours]`, (N, k, S)",
    ),
    (
        "knn_variance",
        _sorted_distances,
        "their indices",
        "`np.sort` of the distances instead of `np.argsort`",
    ),
    ("body_from_variance", lambda v, t: v.mean(axis=0) < t, "at most, not below", "`<` instead of `<=`"),
    ("body_from_variance", lambda v, t: v.mean(axis=0) > t, "reversed", "the comparison reversed"),
    (
        "body_from_variance",
        lambda v, t: v <= t,
        "average the variance over the samples",
        "thresholding each sample, without averaging",
    ),
    (
        "body_from_variance",
        lambda v, t: (v <= t).all(axis=0),
        "average the variance over the samples",
        "thresholding each sample first, then `.all(0)` or `.any(0)`",
    ),
    (
        "body_from_variance",
        lambda v, t: v.mean(axis=1) <= t,
        "the first axis, not over the components",
        "averaging over axis 1 (the components) instead of axis 0 (the samples)",
    ),
    ("samples_needed", lambda n, dr, d: n * d / dr, "not a product", "a product, `n_ref * d / d_ref`"),
    ("samples_needed", lambda n, dr, d: n ** (dr / d), "upside down", "the exponent upside down"),
    (
        "samples_needed",
        lambda n, dr, d: n**d / dr,
        "mind the order of operations",
        "missing brackets, `n_ref ** d / d_ref`",
    ),
    (
        "samples_needed",
        lambda n, dr, d: math.ceil(n ** (d / dr)),
        "should be 715,541.8, got 715,542.",
        "rounding up (no hint: the message prints both numbers with enough digits to differ)",
    ),
    (
        "composite",
        lambda r, m, b: np.where(m, r, b),
        "no colour axis",
        "the (H, W) mask used without a colour axis",
    ),
    ("composite", lambda r, m, b: np.where(m[..., None], b, r), "inverted", "the mask inverted"),
    (
        "composite",
        lambda r, m, b: r * m[..., None],
        "the background must fill",
        "`render * mask[..., None]`, black where the background should be",
    ),
    (
        "composite",
        lambda r, m, b: r * m[..., None] + b * (1.0 - m[..., None]),
        "uint8",
        "a float blend, `render * m + background * (1 - m)`: right values, wrong dtype",
    ),
    (
        "composite",
        _one_channel,
        "only the red channel follows the mask",
        "the mask applied to one channel only",
    ),
    (
        "area_downsample",
        lambda im, f: im[::f, ::f],
        "nearest neighbour",
        "`image[::f, ::f]`, one pixel a block",
    ),
    (
        "area_downsample",
        lambda im, f: im.reshape(im.shape[0] // f, im.shape[1] // f, f, f, -1).mean(axis=(2, 3)),
        "mix rows and columns",
        "a reshape that mixes rows and columns, `reshape(H // f, W // f, f, f, C)`",
    ),
    (
        "area_downsample",
        lambda im, f: area_downsample(im, f).astype(im.dtype),
        "do not round it or cast it",
        "casting to uint8",
    ),
    (
        "area_downsample",
        lambda im, f: np.floor(area_downsample(im, f)),
        "do not round it",
        "rounding the means down",
    ),
    (
        "area_downsample",
        lambda im, f: area_downsample(im, f)[..., 0],
        "keep the colour axis",
        "dropping the colour axis",
    ),
    ("ground_truth_mask", lambda m, f: _coverage(m, f) > 0.5, "at least half, not more than half", "`> 0.5`"),
    ("ground_truth_mask", lambda m, f: _coverage(m, f) > 0, "not any or all", "`any()` of the block"),
    ("ground_truth_mask", lambda m, f: _coverage(m, f) == 1, "not any or all", "`all()` of the block"),
    ("ground_truth_mask", _coverage, "bool", "returning the coverage instead of the mask"),
    ("ground_truth_mask", _gt_rows_cols, "mix rows and columns", "the reshape mistakes of 2.2"),
    (
        "ground_truth_mask",
        _ground_truth_via_images,
        "no colour axis",
        "reusing a 2.2 written for (H, W, C) images on the (H, W) mask",
    ),
    (
        "paper_losses",
        lambda sh, eh, s: (((sh - s) ** 2).mean(), (eh - (sh - s) ** 2).abs().mean()),
        "not squared",
        "squared errors, `(s_hat - s) ** 2`",
    ),
    (
        "paper_losses",
        lambda sh, eh, s: ((sh - s).abs().mean(), (eh - s).abs().mean()),
        "not with s",
        "L_err against `s`",
    ),
    (
        "paper_losses",
        lambda sh, eh, s: ((sh - s).abs().mean(), (eh - (sh - s)).abs().mean()),
        "not the signed difference",
        "L_err against the signed error `s_hat - s`",
    ),
    (
        "paper_losses",
        lambda sh, eh, s: ((sh - s).abs().mean(), (eh - (sh - s).abs().detach()).abs().mean()),
        "not detached",
        "`.detach()` on L_err's target",
    ),
    (
        "paper_losses",
        lambda sh, eh, s: ((sh - s).abs().sum(), (eh - (sh - s).abs()).abs().sum()),
        "do not sum them",
        "`.sum()` instead of `.mean()`",
    ),
    (
        "paper_losses",
        lambda sh, eh, s: ((sh - s).abs().mean().item(), 0.0),
        "carries no gradient",
        "a number from `.item()` or numpy",
    ),
    (
        "paper_losses",
        lambda sh, eh, s: (sh - s).abs().mean() + (eh - (sh - s).abs()).abs().mean(),
        "return the pair",
        "one number, `l_rec + l_err`, instead of the pair",
    ),
    (
        "schedules",
        (lambda it, n, a, b: a + (b - a) * it / n, alpha_schedule),
        "one before the number of iterations",
        "the LR ramp divided by `iterations`",
    ),
    (
        "schedules",
        (lambda it, n, a, b: b + (a - b) * it / (n - 1), alpha_schedule),
        "not the other way",
        "the LR ramp reversed",
    ),
    ("schedules", (lr_schedule, lambda it, n, f: it / (f * n)), "stay at 1", "α not capped at 1"),
    (
        "schedules",
        (lr_schedule, lambda it, n, f: min(1.0, it / (f * (n - 1)))),
        "not of one less",
        "α's ramp divided by `fraction * (iterations - 1)`",
    ),
    (
        "schedules",
        (lr_schedule, lambda it, n, f: min(1.0, it * f / n)),
        "the ramp's length",
        "α's ramp written `it * fraction / iterations`",
    ),
    (
        "equal_posterior_threshold",
        lambda w, m, s: float(np.mean(m)),
        "midpoint of the means only when",
        "the midpoint of the means (right only for equal weights and stds)",
    ),
    (
        "equal_posterior_threshold",
        lambda w, m, s: equal_posterior_threshold([0.5, 0.5], m, s),
        "weights matter",
        "dropping the weights",
    ),
    (
        "equal_posterior_threshold",
        _threshold_unnormalised,
        "factor one over the std",
        "dropping the 1/σ in front of each Gaussian (`log(w1/w2)` instead of `log(w1 s2 / (w2 s1))`)",
    ),
    (
        "equal_posterior_threshold",
        lambda w, m, s: float(_roots(w, m, [1.0, 1.0])[0]),
        "stds matter",
        "dropping the stds altogether",
    ),
    (
        "equal_posterior_threshold",
        lambda w, m, s: float(np.sort(_roots(w, m, s))[0]),
        "only one lies between the means",
        "the smaller root, or assuming the components come sorted (the check passes the high one first)",
    ),
    (
        "equal_posterior_threshold",
        lambda w, m, s: float(np.max(_roots(w, m, s))),
        "only one lies between the means",
        "always the larger root (wrong when the narrow component has the higher mean)",
    ),
    (
        "gmm_threshold",
        _fit_without_reshape,
        "one sample per row",
        "fitting on `errors` as it is, or on `errors.ravel()`",
    ),
    ("gmm_threshold", _gmm_variances_as_stds, "square root", "`covariances_` (variances) passed as stds"),
    (
        "gmm_threshold",
        lambda e: float(np.mean(_fit(e)[1])),
        "not the midpoint",
        "the midpoint of the two means",
    ),
    (
        "mask_match",
        lambda p, t: mask_match(p.any(axis=-1)[..., None], t),
        "three channels as one",
        "the channels collapsed into one pixel mask, `.any(-1)`",
    ),
    (
        "mask_match",
        lambda p, t: mask_match(p.all(axis=-1)[..., None], t),
        "three channels as one",
        "the channels collapsed with `.all(-1)`",
    ),
    (
        "mask_match",
        lambda p, t: np.where(_iou(p, t[..., None])[1] > 0, mask_match(p, t), np.nan),
        "not NaN",
        "NaN (0 / 0) for an empty union",
    ),
    (
        "mask_match",
        lambda p, t: np.where(_iou(p, t[..., None])[1] > 0, mask_match(p, t), 0.0),
        "the IoU is 1, nothing to get wrong, not 0",
        "0 for an empty union",
    ),
    (
        "mask_match",
        lambda p, t: np.full(len(p), mask_match(p.reshape(1, -1, 1, 3), t.reshape(1, -1, 1))[0]),
        "one IoU per sample",
        "one IoU for the whole batch",
    ),
    (
        "mask_match",
        lambda p, t: float(mask_match(p.reshape(1, -1, 1, 3), t.reshape(1, -1, 1))[0]),
        "one value for each image",
        "a scalar instead of shape (N,)",
    ),
    (
        "mask_match",
        _mask_match_no_colour_axis,
        "no colour axis",
        "`pred_mask & true_mask` without a colour axis",
    ),
    (
        "mask_match",
        lambda p, t: np.mean(p == t[..., None], axis=(1, 2, 3)),
        "pixel accuracy",
        "the pixel accuracy (the share of components where both masks agree) instead of the IoU",
    ),
    ("mask_match", _mask_match_integer, "floats", "integer division of the counts"),
    (
        "appearance_match",
        lambda sh, c, p, t: 1 - np.abs(sh - c).mean(axis=(1, 2, 3)),
        "intersection",
        "averaging over every component",
    ),
    (
        "appearance_match",
        lambda sh, c, p, t: appearance_match(sh, c, p, np.ones_like(t)),
        "intersection",
        "averaging over the predicted mask only",
    ),
    (
        "appearance_match",
        lambda sh, c, p, t: appearance_match(sh, c, np.ones_like(p), t),
        "intersection",
        "averaging over the true mask only",
    ),
    (
        "appearance_match",
        lambda sh, c, p, t: appearance_match((sh - c) ** 2, 0 * c, p, t),
        "not squared",
        "squared instead of absolute differences",
    ),
    (
        "appearance_match",
        lambda sh, c, p, t: appearance_match(sh, c, p, t, empty=np.nan),
        "not NaN",
        "NaN for an empty intersection",
    ),
    (
        "appearance_match",
        lambda sh, c, p, t: appearance_match(sh, c, p, t, empty=0.0),
        "not 0",
        "0 for an empty intersection",
    ),
    (
        "appearance_match",
        _appearance_one_number,
        "one value per sample",
        "`1 - abs(s_hat - clean)[inter].mean()`: one number for the whole batch",
    ),
    ("sweep_postures", _sweep_others_zero, "base posture", "zeros for the other joints"),
    ("sweep_postures", _sweep_arange, "both ends", "`np.arange`: the upper end is missing"),
    (
        "sweep_postures",
        _sweep_no_end,
        "both ends",
        "`np.linspace(..., endpoint=False)`: the upper end is missing",
    ),
    ("sweep_postures", _sweep_full_range, "own range", "[−1, 1] for every joint instead of its own range"),
    ("sweep_postures", _sweep_wrong_column, "the column of the joint you were given", "the wrong column"),
    ("sweep_postures", _sweep_transposed, "one posture per row", "the result transposed, (4, n_steps)"),
    (
        "worst_posture",
        lambda m, i: (int(np.argmax(i)), m[int(np.argmax(i))]),
        "lowest IoU",
        "`argmax`, the best posture",
    ),
    ("worst_posture", lambda m, i: int(np.argmin(i)), "pair (index, motor row)", "only the index"),
    (
        "worst_posture",
        lambda m, i: (int(np.argmin(i)), m),
        "only the worst posture's row",
        "the whole `motors` array with the index",
    ),
    (
        "object_share",
        lambda p, c: float(((c >= 0.5) & p.any(-1)).sum() / (c >= 0.5).sum()),
        "separate components",
        "counting pixels instead of R, G, B components",
    ),
    (
        "object_share",
        lambda p, c: float(((c > 0)[..., None] & p).sum() / (3 * (c > 0).sum())),
        "at least half",
        "any coverage instead of at least half",
    ),
    (
        "object_share",
        lambda p, c: float(((c >= 0.5)[..., None] & p).sum() / p.sum()),
        "object's components, not the mask's",
        "dividing by the mask's size",
    ),
    (
        "object_share",
        lambda p, c: float(((c > 0.5)[..., None] & p).sum() / (3 * (c > 0.5).sum())),
        "exactly half covered",
        "`coverage > 0.5` instead of `>= 0.5`",
    ),
    ("object_share", _share_per_sample, "pool the components", "a mean of per-sample shares"),
    ("touching_samples", _touching_eight, "4-neighbours", "an 8-neighbour (3x3) structure"),
    (
        "touching_samples",
        lambda a, o: ((o > 0) & (a > 0)).any((1, 2)),
        "grow the arm",
        "overlap only, without growing the arm",
    ),
    (
        "touching_samples",
        _touching_stack,
        "within each image",
        "`ndimage.binary_dilation` of the (N, h, w) stack with scipy's default structure",
    ),
    (
        "touching_samples",
        lambda a, o: touching_samples(np.where(a >= 0.5, a, 0), np.where(o >= 0.5, o, 0)),
        "any coverage counts",
        "arm and object pixels thresholded at 0.5 (7.1's rule)",
    ),
    ("touching_samples", _touching_rolled, "wraps around", "`np.roll`, which wraps around the edges"),
    (
        "knn_body_mask",
        lambda m, i, q, k, r, t: _knn_mask(m, i, q, k, r, t, scale=1.0),
        "scale them to 0 to 1",
        "the images left in 0-255",
    ),
    (
        "knn_body_mask",
        lambda m, i, q, k, r, t: _knn_mask(m, i, q, k, r, t, ddof=0),
        "population variance",
        "`ddof=0`",
    ),
    (
        "knn_body_mask",
        lambda m, i, q, k, r, t: _knn_mask(m, i, q, k, r, t, norm=False),
        "by its range",
        "distances in radians",
    ),
    (
        "knn_body_mask",
        lambda m, i, q, k, r, t: _knn_mask(m, i, q, k, r, t, skip=1),
        "is not one of the training postures",
        "leaving the nearest training posture out, as 1.1 leaves out the sample itself",
    ),
    (
        "knn_body_mask",
        lambda m, i, q, k, r, t: _knn_mask(m, i, q, k, r, t, std=True),
        "not on the standard deviation",
        "the standard deviation instead of the variance",
    ),
    ("knn_body_mask", _knn_mask_data_range, "by its range", "joints normalised by the data's min and max"),
    (
        "knn_body_mask",
        lambda m, i, q, k, r, t: ~_knn_mask(m, i, q, k, r, t),
        "reversed",
        "the comparison reversed",
    ),
    (
        "knn_body_mask",
        lambda m, i, q, k, r, t: _knn_mask(m, i, q, k, r, t).all(-1),
        "keep the last axis",
        "the colour axis dropped (`.all(-1)`)",
    ),
    (
        "samples_to_reach",
        lambda n, m, t: _reach(n, m, t, log=False),
        "logarithmic scale of n",
        "interpolating linearly in n",
    ),
    (
        "samples_to_reach",
        lambda n, m, t: float(n[np.argmax(np.nan_to_num(m) >= t)]) if np.nanmax(m) >= t else None,
        "interpolate between",
        "no interpolation: the first n at or above the target",
    ),
    (
        "samples_to_reach",
        lambda n, m, t: _reach(n, m, t, nan_as_zero=False),
        "counts as a mask match of 0",
        "NaN (no body mode) left in",
    ),
    (
        "samples_to_reach",
        lambda n, m, t: _reach(np.asarray(n)[~np.isnan(m)], np.asarray(m)[~np.isnan(m)], t),
        "counts as a mask match of 0",
        "the runs with no body mode dropped, as if they were not made",
    ),
    (
        "samples_to_reach",
        lambda n, m, t: _reach(n, m, t) or 0.0,
        "return None",
        "0 instead of None when the curve never gets there",
    ),
    (
        "samples_to_reach",
        lambda n, m, t: _reach(n, m, t, unit_step=True),
        "not always 1",
        "the step in log2 n taken as 1, right only where n doubles (the lesson's n grow 4-fold)",
    ),
    (
        "samples_to_reach",
        _reach_last_crossing,
        "FIRST point",
        "the last crossing of a curve that is not monotone",
    ),
    (
        "samples_to_reach",
        lambda n, m, t: _reach(n, m, t) or float("nan"),
        "return None",
        "NaN instead of None when the curve never gets there",
    ),
    (
        "samples_to_reach",
        _reach_index_minus_one,
        "the answer is its n",
        "an index -1 when the first point already reaches the target",
    ),
]


GUIDE = Path(__file__).resolve().parents[1] / "docs" / "teaching.md"
_BLOCK = re.compile(r"<!-- mistakes (\d\.\d) -->\n(.*?)<!-- /mistakes -->", re.S)


def _message(name, fn) -> str:
    try:
        run(name, fn)
    except ExerciseFailed as e:
        return e.message
    raise AssertionError(f"{name}: a mistake passed its check")


def guide_tables() -> dict[str, str]:
    """Each exercise's table for docs/teaching.md: every mistake of WRONG, what its check says the
    first time (the hint, or the failure itself where there is none) and what a second try adds."""
    rows: dict[str, list[str]] = {}
    for name, wrong, _, mistake in WRONG:
        checks.reset_hints()
        first, again = _message(name, wrong), _message(name, wrong)
        said = first.partition(" Hint: ")[2] or first.partition("): ")[2]
        closer = again.partition(" Closer: ")[2] or "-"
        cells = (c.replace("|", "\\|") for c in (mistake, said, closer))
        rows.setdefault(NUMBER[name], []).append("| {} | {} | {} |".format(*cells))
    checks.reset_hints()
    head = "| the mistake | what the check says | on the same mistake again, it adds |\n|---|---|---|\n"
    return {number: head + "\n".join(r) + "\n" for number, r in rows.items()}


def guide_with_tables(text: str) -> str:
    """``text`` (the guide) with every mistakes block replaced by :func:`guide_tables`'s."""
    tables = guide_tables()
    return _BLOCK.sub(lambda m: f"<!-- mistakes {m[1]} -->\n{tables[m[1]]}<!-- /mistakes -->", text)


def _grid_crossing(points):
    def solve(weights, means, stds):
        lo, hi = sorted(means)
        t = np.linspace(lo, hi, points)
        dens = [w / s * np.exp(-((t - m) ** 2) / (2 * s * s)) for w, m, s in zip(weights, means, stds)]
        return float(t[np.argmin(np.abs(dens[0] - dens[1]))])

    return solve


# --- correct variants: other right ways a student writes each function; each must pass -----------------


def _knn_variance_sklearn(motor, sensors, k):
    _, idx = NearestNeighbors(n_neighbors=k).fit(motor).kneighbors(motor)
    return np.stack([sensors[i].var(axis=0, ddof=1) for i in idx])


def _body_from_variance_loop(variance, threshold):
    return np.array([sum(col) / len(col) <= threshold for col in variance.T])


def _composite_assign(render, mask, background):
    out = background.copy()
    out[mask] = render[mask]
    return out


def _area_downsample_skimage(image, factor):
    return block_reduce(image.astype(np.float64), (factor, factor, 1), np.mean)


def _ground_truth_via_2_2(mask, factor):
    return area_downsample(mask[..., None].astype(np.float32), factor)[..., 0] >= 0.5


def _paper_losses_l1(s_hat, e_hat, s):
    err = (s_hat - s).abs()
    return F.l1_loss(s_hat, s), F.l1_loss(e_hat, err)


def _lr_interp(it, iterations, lr_start, lr_end):
    return float(np.interp(it, [0, iterations - 1], [lr_start, lr_end]))


def _alpha_clip(it, iterations, fraction):
    return float(np.clip(it / (fraction * iterations), 0.0, 1.0))


def _threshold_brentq(weights, means, stds):
    (w1, w2), (m1, m2), (s1, s2) = weights, means, stds

    def gap(t):
        return np.log(w1) + norm.logpdf(t, m1, s1) - np.log(w2) - norm.logpdf(t, m2, s2)

    lo, hi = sorted((m1, m2))
    return float(brentq(gap, lo, hi, xtol=1e-12))


def _gmm_threshold_column(errors):
    gmm = GaussianMixture(n_components=2, n_init=5, random_state=0).fit(np.ravel(errors)[:, None])
    stds = np.sqrt(gmm.covariances_).ravel()
    return _threshold_brentq(gmm.weights_, gmm.means_.ravel(), stds)


def _mask_match_loop(pred_mask, true_mask):
    out = []
    for p, t in zip(pred_mask, true_mask):
        t3 = np.repeat(t[..., None], 3, axis=-1)
        union = np.logical_or(p, t3).sum()
        out.append(np.logical_and(p, t3).sum() / union if union else 1.0)
    return np.array(out, np.float32)


def _appearance_loop(s_hat, clean, pred_mask, true_mask):
    out = []
    for sh, c, p, t in zip(s_hat, clean, pred_mask, true_mask):
        inter = p & t[..., None]
        out.append(1 - np.abs(sh - c)[inter].mean() if inter.any() else 1.0)
    return np.array(out)


def _sweep_repeat(base, joint, n_steps):
    lo, hi = ARM.joint_ranges[joint]
    out = np.repeat(np.asarray(base, float)[None], n_steps, axis=0)
    out[:, joint] = [lo + (hi - lo) * i / (n_steps - 1) for i in range(n_steps)]
    return out


def _worst_list(motors, ious):
    i = min(range(len(ious)), key=lambda j: ious[j])
    return [i, motors[i]]


def _object_share_count(pred_mask, object_coverage):
    obj = object_coverage >= 0.5
    return np.count_nonzero(pred_mask & obj[..., None]) / (3 * np.count_nonzero(obj))


def _touching_padded(arm_coverage, object_coverage):
    a = np.pad(arm_coverage > 0, ((0, 0), (1, 1), (1, 1)))
    grown = a[:, 1:-1, 1:-1] | a[:, :-2, 1:-1] | a[:, 2:, 1:-1] | a[:, 1:-1, :-2] | a[:, 1:-1, 2:]
    return np.any((object_coverage > 0) & grown, axis=(1, 2))


def _knn_body_mask_sklearn(train_motor, train_images, query_motor, k, ranges, threshold):
    lo, hi = np.asarray(ranges, float).T
    unit = lambda m: 2 * (m - lo) / (hi - lo) - 1  # noqa: E731
    _, idx = NearestNeighbors(n_neighbors=k).fit(unit(train_motor)).kneighbors(unit(query_motor))
    return (train_images[idx].astype(np.float32) / 255).var(axis=1, ddof=1) <= threshold


def _reach_loop(n, match, target):
    m = [0.0 if math.isnan(v) else v for v in match]
    for i, v in enumerate(m):
        if v >= target:
            if i == 0:
                return float(n[0])
            f = (target - m[i - 1]) / (v - m[i - 1])
            return 2 ** (math.log2(n[i - 1]) + f * (math.log2(n[i]) - math.log2(n[i - 1])))
    return None


VARIANTS = [
    ("knn_variance", _knn_variance_sklearn),
    ("body_from_variance", _body_from_variance_loop),
    ("samples_needed", lambda n, dr, d: math.exp(math.log(n) * d / dr)),
    ("composite", _composite_assign),
    ("area_downsample", _area_downsample_skimage),
    ("ground_truth_mask", _ground_truth_via_2_2),
    ("paper_losses", _paper_losses_l1),
    ("schedules", (_lr_interp, _alpha_clip)),
    ("equal_posterior_threshold", _threshold_brentq),
    ("gmm_threshold", _gmm_threshold_column),
    ("mask_match", _mask_match_loop),
    ("appearance_match", _appearance_loop),
    ("sweep_postures", _sweep_repeat),
    ("worst_posture", _worst_list),
    ("object_share", _object_share_count),
    ("touching_samples", _touching_padded),
    ("knn_body_mask", _knn_body_mask_sklearn),
    ("samples_to_reach", _reach_loop),
]
