"""The exercise checks: right answers pass, typical mistakes get their hint, stubs and crashes one line."""

from __future__ import annotations

import math

import numpy as np
import pytest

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
    from sklearn.mixture import GaussianMixture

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
    from scipy import ndimage

    four = ndimage.generate_binary_structure(2, 1)[None]
    return ((object_coverage > 0) & ndimage.binary_dilation(arm_coverage > 0, four)).any((1, 2))


def _touching_eight(arm_coverage, object_coverage):
    from scipy import ndimage

    grown = ndimage.binary_dilation(arm_coverage > 0, np.ones((1, 3, 3), bool))
    return ((object_coverage > 0) & grown).any((1, 2))


def _touching_stack(arm_coverage, object_coverage):
    from scipy import ndimage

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


def _knn_mask(train_motor, train_images, query_motor, k, ranges, threshold, scale=255.0, ddof=1, norm=True):
    lo, hi = np.asarray(ranges, float).T if norm else (-1.0, 1.0)
    dist = np.linalg.norm(
        (2 * (query_motor - lo) / (hi - lo) - 1)[:, None] - (2 * (train_motor - lo) / (hi - lo) - 1)[None],
        axis=-1,
    )
    idx = np.argsort(dist, axis=1)[:, :k]
    return (train_images[idx] / scale).var(axis=1, ddof=ddof) <= threshold


def knn_body_mask(train_motor, train_images, query_motor, k, ranges, threshold):
    return _knn_mask(train_motor, train_images, query_motor, k, ranges, threshold)


def _reach(n, match, target, log=True, nan_as_zero=True):
    x = np.log2(np.asarray(n, float)) if log else np.asarray(n, float)
    m = np.nan_to_num(match, nan=0.0) if nan_as_zero else np.asarray(match, float)
    above = np.flatnonzero(m >= target)
    if len(above) == 0:
        return None
    i = above[0]
    if i == 0:
        return float(n[0])
    xi = x[i - 1] + (target - m[i - 1]) / (m[i] - m[i - 1]) * (x[i] - x[i - 1])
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
    from sklearn.mixture import GaussianMixture

    GaussianMixture(n_components=2, n_init=5, random_state=0).fit(errors)
    return 0.0


WRONG = [
    ("knn_variance", lambda m, s, k: s[_neighbours(m, k)].var(axis=1), "ddof=1"),
    (
        "knn_variance",
        lambda m, s, k: s[_neighbours(m, k, skip_self=True)].var(axis=1, ddof=1),
        "counts itself",
    ),
    (
        "knn_variance",
        lambda m, s, k: np.tile(s.var(axis=0, ddof=1), (len(s), 1)),
        "variance over all samples",
    ),
    ("knn_variance", lambda m, s, k: s[_neighbours(m, k)].var(axis=2, ddof=1), "over the k neighbours"),
    ("body_from_variance", lambda v, t: v.mean(axis=0) < t, "use <="),
    ("body_from_variance", lambda v, t: v <= t, "average the variance over the samples"),
    ("body_from_variance", lambda v, t: v.mean(axis=0) > t, "reversed"),
    ("samples_needed", lambda n, dr, d: n * d / dr, "not a product"),
    ("samples_needed", lambda n, dr, d: n ** (dr / d), "upside down"),
    # rounded up: the two values are printed with enough digits to differ (not "715,542, got 715,542")
    ("samples_needed", lambda n, dr, d: math.ceil(n ** (d / dr)), "should be 715,541.8, got 715,542."),
    ("composite", lambda r, m, b: np.where(m[..., None], b, r), "inverted"),
    ("composite", lambda r, m, b: r * m[..., None] + b * (1.0 - m[..., None]), "uint8"),
    ("composite", _one_channel, "only some colour channels"),
    ("composite", lambda r, m, b: np.where(m, r, b), "mask[..., None]"),
    ("area_downsample", lambda im, f: im[::f, ::f], "nearest neighbour"),
    (
        "area_downsample",
        lambda im, f: im.reshape(im.shape[0] // f, im.shape[1] // f, f, f, -1).mean(axis=(2, 3)),
        "mix rows and columns",
    ),
    ("area_downsample", lambda im, f: area_downsample(im, f).astype(im.dtype), "do not cast"),
    ("ground_truth_mask", lambda m, f: _coverage(m, f) > 0.5, ">= 0.5"),
    ("ground_truth_mask", lambda m, f: _coverage(m, f) > 0, "not any() or all()"),
    ("ground_truth_mask", lambda m, f: _coverage(m, f) == 1, "not any() or all()"),
    ("ground_truth_mask", _coverage, "bool"),
    (
        "paper_losses",
        lambda sh, eh, s: (((sh - s) ** 2).mean(), (eh - (sh - s) ** 2).abs().mean()),
        "not squared",
    ),
    ("paper_losses", lambda sh, eh, s: ((sh - s).abs().mean(), (eh - s).abs().mean()), "not with s"),
    (
        "paper_losses",
        lambda sh, eh, s: ((sh - s).abs().mean(), (eh - (sh - s).abs().detach()).abs().mean()),
        "not detached",
    ),
    ("paper_losses", lambda sh, eh, s: ((sh - s).abs().sum(), (eh - (sh - s).abs()).abs().sum()), ".mean()"),
    ("paper_losses", lambda sh, eh, s: ((sh - s).abs().mean().item(), 0.0), "carries no gradient"),
    ("schedules", (lambda it, n, a, b: a + (b - a) * it / n, alpha_schedule), "iterations - 1"),
    ("schedules", (lr_schedule, lambda it, n, f: it / (f * n)), "cap it"),
    (
        "schedules",
        (lr_schedule, lambda it, n, f: min(1.0, it / (f * (n - 1)))),
        "not fraction * (iterations - 1)",
    ),
    ("equal_posterior_threshold", lambda w, m, s: float(np.mean(m)), "weights matter"),
    (
        "equal_posterior_threshold",
        lambda w, m, s: equal_posterior_threshold([0.5, 0.5], m, s),
        "weights matter",
    ),
    ("equal_posterior_threshold", lambda w, m, s: float(np.sort(_roots(w, m, s))[0]), "other root"),
    ("equal_posterior_threshold", lambda w, m, s: float(_roots(w, m, [1.0, 1.0])[0]), "stds matter"),
    ("equal_posterior_threshold", lambda w, m, s: float(np.max(_roots(w, m, s))), "other root"),
    ("gmm_threshold", lambda e: float(np.mean(_fit(e)[1])), "not the midpoint"),
    ("gmm_threshold", _fit_without_reshape, "reshape(-1, 1)"),
    ("gmm_threshold", _gmm_variances_as_stds, "square root"),
    ("mask_match", lambda p, t: mask_match(p.any(axis=-1)[..., None], t), "three channels as one"),
    ("mask_match", lambda p, t: np.where(_iou(p, t[..., None])[1] > 0, mask_match(p, t), np.nan), "not NaN"),
    (
        "mask_match",
        lambda p, t: np.full(len(p), mask_match(p.reshape(1, -1, 1, 3), t.reshape(1, -1, 1))[0]),
        "one IoU per sample",
    ),
    ("appearance_match", lambda sh, c, p, t: 1 - np.abs(sh - c).mean(axis=(1, 2, 3)), "intersection"),
    ("appearance_match", lambda sh, c, p, t: appearance_match(sh, c, p, t, empty=0.0), "not 0"),
    ("appearance_match", lambda sh, c, p, t: appearance_match((sh - c) ** 2, 0 * c, p, t), "not squared"),
    ("sweep_postures", _sweep_others_zero, "base posture"),
    ("sweep_postures", _sweep_arange, "linspace"),
    ("sweep_postures", _sweep_full_range, "own range"),
    ("worst_posture", lambda m, i: (int(np.argmax(i)), m[int(np.argmax(i))]), "argmin"),
    ("worst_posture", lambda m, i: int(np.argmin(i)), "pair (index, motor row)"),
    (
        "object_share",
        lambda p, c: float(((c >= 0.5) & p.any(-1)).sum() / (c >= 0.5).sum()),
        "separate components",
    ),
    (
        "object_share",
        lambda p, c: float(((c > 0)[..., None] & p).sum() / (3 * (c > 0).sum())),
        "at least half",
    ),
    ("touching_samples", _touching_eight, "4-neighbours"),
    ("touching_samples", _touching_stack, "within each image"),
    ("touching_samples", _touching_rolled, "wraps around"),
    ("object_share", _share_per_sample, "pool the components"),
    ("touching_samples", lambda a, o: ((o > 0) & (a > 0)).any((1, 2)), "grow the arm"),
    ("knn_body_mask", lambda m, i, q, k, r, t: _knn_mask(m, i, q, k, r, t, scale=1.0), "divide by 255"),
    ("knn_body_mask", lambda m, i, q, k, r, t: _knn_mask(m, i, q, k, r, t, ddof=0), "ddof=1"),
    ("knn_body_mask", lambda m, i, q, k, r, t: _knn_mask(m, i, q, k, r, t, norm=False), "by its range"),
    ("knn_body_mask", lambda m, i, q, k, r, t: ~_knn_mask(m, i, q, k, r, t), "reversed"),
    ("knn_body_mask", lambda m, i, q, k, r, t: _knn_mask(m, i, q, k, r, t).all(-1), "keep the last axis"),
    ("samples_to_reach", lambda n, m, t: _reach(n, m, t, log=False), "log2 scale"),
    ("samples_to_reach", lambda n, m, t: _reach(n, m, t, nan_as_zero=False), "counts as a mask match of 0"),
    (
        "samples_to_reach",
        lambda n, m, t: float(n[np.argmax(np.nan_to_num(m) >= t)]) if np.nanmax(m) >= t else None,
        "interpolate between",
    ),
    ("samples_to_reach", lambda n, m, t: _reach(n, m, t) or float("nan"), "return None"),
]


@pytest.mark.parametrize("name", list(RIGHT))
def test_a_right_answer_passes(name, capsys):
    assert run(name, RIGHT[name]) is None
    out = capsys.readouterr().out
    assert out.startswith("Correct: ") and out.count("\n") == 1


@pytest.mark.parametrize(
    ("name", "wrong", "hint"), WRONG, ids=[f"{n}-{i}" for i, (n, _, _) in enumerate(WRONG)]
)
def test_a_typical_mistake_gets_its_hint(name, wrong, hint):
    with pytest.raises(ExerciseFailed) as info:
        run(name, wrong)
    message = info.value.message
    assert message.startswith(f"Exercise {NUMBER[name]} (")
    assert hint in message
    assert "\n" not in message and "Traceback" not in message


def test_every_check_has_two_mistakes():
    counts = {name: sum(n == name for n, _, _ in WRONG) for name in RIGHT}
    assert min(counts.values()) >= 2, counts


def _stubs(number):
    """The functions of SIGNATURES[number], defined as a notebook would (they raise NotImplementedError)."""
    space: dict = {}
    exec(checks.SIGNATURES[number], space)  # the kit's own stub code
    return tuple(v for k, v in space.items() if callable(v) and not k.startswith("__"))


@pytest.mark.parametrize("number", list(checks.EXERCISES))
def test_a_stub_is_not_done_yet(number):
    name, _ = checks.EXERCISES[number]
    stubs = _stubs(number)
    with pytest.raises(ExerciseFailed) as info:
        run(name, stubs if len(stubs) > 1 else stubs[0])
    first = "lr_schedule" if name == "schedules" else name
    assert info.value.message == (
        f"Exercise {number} ({first}) is not done yet: write its body in the cell "
        "above, then run this cell again."
    )
    assert info.value.__suppress_context__


@pytest.mark.parametrize("name", list(RIGHT))
def test_a_crash_is_one_line(name):
    def crash(*args):
        raise ValueError("something broke.\nsecond line of the error")

    with pytest.raises(ExerciseFailed) as info:
        run(name, (crash, alpha_schedule) if name == "schedules" else crash)
    message = info.value.message
    assert message.startswith(f"Exercise {NUMBER[name]} (") and " on " in message
    assert "it raised ValueError: something broke." in message
    assert "\n" not in message and "second line" not in message and "Traceback" not in message
    assert info.value.__suppress_context__


def test_plain_messages_for_none_shape_and_dtype():
    with pytest.raises(ExerciseFailed, match=r"returned None\. Hint: end the function with a `return`"):
        checks.composite(lambda r, m, b: None)
    with pytest.raises(ExerciseFailed, match=r"should have shape \(1, 2, 1\), but it has shape \(2, 4, 1\)"):
        checks.area_downsample(lambda im, f: im * 1.0)
    with pytest.raises(ExerciseFailed, match="should be a uint8 array, but it has dtype float64"):
        checks.composite(lambda r, m, b: composite(r, m, b).astype(float))
    with pytest.raises(ExerciseFailed, match=r"at index \(0, 0\) should be 2, got 1\. Hint"):
        checks.knn_variance(lambda m, s, k: s[_neighbours(m, k)].var(axis=1))
    with pytest.raises(ExerciseFailed, match="pass the function itself"):
        checks.composite(
            composite(np.zeros((1, 1, 3), np.uint8), np.ones((1, 1), bool), np.zeros((1, 1, 3), np.uint8))
        )


def test_the_first_mask_match_case_is_six_sevenths():
    with pytest.raises(ExerciseFailed, match=r"should be 0\.8571, got 0\.5"):
        checks.mask_match(lambda p, t: np.full(len(p), 0.5))


def test_render_traceback_shows_only_the_message():
    err = ExerciseFailed("Exercise 2.1 (composite): on a case, the image is wrong.\nSecond line.")
    assert err._render_traceback_() == [
        "Exercise 2.1 (composite): on a case, the image is wrong.",
        "Second line.",
    ]
    assert str(err) == err.message


def test_exercises_signatures_and_checks_agree():
    assert set(checks.SIGNATURES) == set(checks.EXERCISES)
    for number, (name, description) in checks.EXERCISES.items():
        assert callable(getattr(checks, name)) and description
        assert f"exercise {number}" in getattr(checks, name).__doc__.lower()
        assert "raise NotImplementedError" in checks.SIGNATURES[number]


def _grid_crossing(points):
    def solve(weights, means, stds):
        lo, hi = sorted(means)
        t = np.linspace(lo, hi, points)
        dens = [w / s * np.exp(-((t - m) ** 2) / (2 * s * s)) for w, m, s in zip(weights, means, stds)]
        return float(t[np.argmin(np.abs(dens[0] - dens[1]))])

    return solve


def test_a_grid_search_is_right_but_imprecise_and_told_so(capsys):
    """The authors' 1000-point grid passes, with a note that the closed form is exact; 50 points fail."""
    checks.equal_posterior_threshold(_grid_crossing(1000))
    said = capsys.readouterr().out
    assert said.startswith("Correct:") and "precision of a grid search" in said and "closed form" in said
    with pytest.raises(ExerciseFailed, match="should be"):
        checks.equal_posterior_threshold(_grid_crossing(50))
