"""Automatic feedback for the lesson notebooks' exercises.

A notebook cell defines the student's function and hands it to the check of its exercise::

    from bodyimage_lite import checks

    def composite(render, mask, background):
        ...  # the student's code

    checks.composite(composite)

Conventions
-----------
- One check per exercise, named after the function the student writes. :data:`EXERCISES` maps
  each exercise number to that name and a one-line description; :data:`SIGNATURES` holds a stub
  of each function (signature, docstring, ``raise NotImplementedError``) for the notebooks.
  Exercise 3.2 has two functions and one check: ``checks.schedules(lr_schedule, alpha_schedule)``.
- A check first runs the student's function on two to four small cases whose answers can be
  worked out by hand (the simplest first), then on a random case against the kit's own code
  (the reference). The random cases are seeded: a check gives the same verdict every time.
- On success it prints one line starting with "Correct:" and returns None.
- On failure it raises :class:`ExerciseFailed`. Its message starts with "Exercise <number>
  (<function>)" and says in one or two sentences which input failed, what was expected and what
  came back (for arrays: the first differing index and both values, 4 significant digits); when
  the answer matches a typical mistake, a hint names it. IPython shows the message alone.
- A function that still raises NotImplementedError is "not done yet"; any other exception is
  reported in one line (its type and the first line of its message), never as a traceback.
- The student's function gets copies of the inputs: changing them in place does no harm.
- Floats are compared with ``np.allclose`` and tolerances that suit the computation (a float32
  reference more loosely); bools and uint8 images exactly.

The package's other modules are imported inside the checks that need them.
"""

from __future__ import annotations

import copy
import functools
import math

import numpy as np

# One line an exercise: its number, the check's name, what the student writes.
_EXERCISE_TABLE = """
1.1 knn_variance: the variance of each sensor component over the k nearest motor states (Eq. 1)
1.2 body_from_variance: a component is body where its mean conditional variance is <= a threshold
1.3 samples_needed: how many samples keep the neighbour distance when the motor space grows
2.1 composite: the arm's pixels from the render, the background everywhere else
2.2 area_downsample: shrink an image by averaging each factor x factor block
2.3 ground_truth_mask: a low-resolution body mask: blocks at least half covered by the body
3.1 paper_losses: L_rec and L_err of Eq. 2-3, the gradient of L_err reaching s_hat too
3.2 schedules: the LR falling linearly to lr_end, alpha rising linearly to 1 and staying there
4.1 equal_posterior_threshold: where two weighted Gaussians are equal, between their means
4.2 gmm_threshold: the paper's threshold: a 2-component GMM on predicted errors
5.1 mask_match: IoU per sample, R, G and B counted as separate components
5.2 appearance_match: 1 - mean |s_hat - clean| over the intersection of the two masks
6.1 sweep_postures: one joint swept over its whole sampling range, the others held
6.2 worst_posture: the posture with the lowest IoU
7.1 object_share: the share of an object's components that the body mask takes
7.2 touching_samples: the samples where an object touches the arm
8.1 knn_body_mask: lesson 01's body mask at new postures: variance over the k nearest training images <= T
8.2 samples_to_reach: the fewest samples at which a curve reaches a target, interpolated on a log2 scale
"""
EXERCISES: dict[str, tuple[str, str]] = {
    line.split(" ", 1)[0]: tuple(line.split(" ", 1)[1].split(": ", 1))
    for line in _EXERCISE_TABLE.strip().splitlines()
}

SIGNATURES: dict[str, str] = {
    "1.1": '''def knn_variance(motor, sensors, k):
    """motor (N, d) float in [-1, 1], sensors (N, S) float, k int -> (N, S) float.

    The sample variance (ddof=1) of each sensor component over the k nearest samples in motor
    space (Euclidean distance), each sample counting itself as one of its k neighbours.
    """
    raise NotImplementedError
''',
    "1.2": '''def body_from_variance(variance, threshold):
    """variance (N, S) float, threshold float -> (S,) bool.

    A component is body where its conditional variance, averaged over the N samples, is <= threshold.
    """
    raise NotImplementedError
''',
    "1.3": '''def samples_needed(n_ref, d_ref, d):
    """The number of samples (float) that keeps the kNN distance of n_ref samples in d_ref dimensions
    when there are d dimensions; the kNN distance in a unit cube scales as n ** (-1 / d).
    """
    raise NotImplementedError
''',
    "2.1": '''def composite(render, mask, background):
    """render (H, W, 3) uint8, mask (H, W) bool (True on the body), background (H, W, 3) uint8
    -> (H, W, 3) uint8: the render where mask is True, the background elsewhere.
    """
    raise NotImplementedError
''',
    "2.2": '''def area_downsample(image, factor):
    """image (H, W, C) float or uint8, H and W multiples of factor -> (H / factor, W / factor, C) float64:
    each output pixel is the mean of its factor x factor block.
    """
    raise NotImplementedError
''',
    "2.3": '''def ground_truth_mask(mask, factor):
    """mask (H, W) bool at full resolution -> (H / factor, W / factor) bool:
    True where at least half of the factor x factor block is body.
    """
    raise NotImplementedError
''',
    "3.1": '''def paper_losses(s_hat, e_hat, s):
    """s_hat, e_hat, s: torch tensors (B, 3, h, w) -> (L_rec, L_err), two scalar tensors.

    L_rec = mean |s_hat - s|;  L_err = mean |e_hat - |s_hat - s||, with the target |s_hat - s|
    not detached (the gradient of L_err reaches s_hat too).
    """
    raise NotImplementedError
''',
    "3.2": '''def lr_schedule(it, iterations, lr_start, lr_end):
    """The LR at iteration it (0-based): linear from lr_start at it = 0 to lr_end at it = iterations - 1."""
    raise NotImplementedError


def alpha_schedule(it, iterations, fraction):
    """The weight alpha of L_err at iteration it: linear from 0 at it = 0 to 1 at
    it = fraction * iterations, then 1.
    """
    raise NotImplementedError
''',
    "4.1": '''def equal_posterior_threshold(weights, means, stds):
    """Two Gaussian components (arrays of 2, in any order) -> float T between the two means where
    weights[0] * N(T; means[0], stds[0]) == weights[1] * N(T; means[1], stds[1]) (a quadratic in T).
    """
    raise NotImplementedError
''',
    "4.2": '''def gmm_threshold(errors):
    """errors: float array of any shape -> T (float): fit
    sklearn.mixture.GaussianMixture(n_components=2, n_init=5, random_state=0) to the values,
    then return the point between the two means where both weighted densities are equal.
    """
    raise NotImplementedError
''',
    "5.1": '''def mask_match(pred_mask, true_mask):
    """pred_mask (N, h, w, 3) bool, true_mask (N, h, w) bool -> (N,) float: the IoU of each sample,
    R, G and B counted as separate components (the true mask repeated over 3 channels);
    1.0 where the union is empty.
    """
    raise NotImplementedError
''',
    "5.2": '''def appearance_match(s_hat, clean, pred_mask, true_mask):
    """s_hat, clean (N, h, w, 3) float in [0, 1]; masks as in mask_match -> (N,) float:
    1 - mean |s_hat - clean| over the components in both masks (the intersection);
    1.0 where the intersection is empty.
    """
    raise NotImplementedError
''',
    "6.1": '''def sweep_postures(base, joint, n_steps):
    """base (4,) radians, joint index 0-3 -> (n_steps, 4): the base posture with that joint swept
    linearly over its whole sampling range (both ends included), the other joints held.
    The ranges are bodyimage_lite.config.ARM.joint_ranges.
    """
    raise NotImplementedError
''',
    "6.2": '''def worst_posture(motors, ious):
    """motors (n, 4), ious (n,) -> (index, motor row) of the posture with the lowest IoU."""
    raise NotImplementedError
''',
    "7.1": '''def object_share(pred_mask, object_coverage):
    """pred_mask (N, h, w, 3) bool, object_coverage (N, h, w) float in [0, 1] -> float: the share of
    the object's components (pixels at least half covered, x 3 channels) that pred_mask calls body."""
    raise NotImplementedError
''',
    "7.2": '''def touching_samples(arm_coverage, object_coverage):
    """(N, h, w) float each -> (N,) bool: samples where some object pixel (coverage > 0) is an arm
    pixel (coverage > 0) or one of its 4 neighbours (up, down, left, right)."""
    raise NotImplementedError
''',
    "8.1": '''def knn_body_mask(train_motor, train_images, query_motor, k, ranges, threshold):
    """train_motor (N, d) rad, train_images (N, h, w, 3) uint8, query_motor (Q, d) rad, k int,
    ranges [(lo, hi)] * d rad, threshold float -> (Q, h, w, 3) bool.

    Each joint mapped to [-1, 1] by its range; for each query posture its k nearest training
    postures (Euclidean distance); the sample variance (ddof=1) of each component of their images,
    scaled to [0, 1]; body where that variance is <= threshold.
    """
    raise NotImplementedError
''',
    "8.2": '''def samples_to_reach(n, match, target):
    """n (R,) numbers of samples, increasing; match (R,) mask matches, NaN (no body mode) counting
    as 0; target float -> float or None: the first point at or above target, interpolated linearly
    in log2(n) from the point before it; n[0] if the first point reaches it; None if none does.
    """
    raise NotImplementedError
''',
}


class ExerciseFailed(Exception):
    """An exercise's check failed; ``message`` says what failed and, when it can, why."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message

    def _render_traceback_(self) -> list[str]:
        """What IPython shows instead of a traceback: the message alone."""
        return self.message.splitlines()


# --- the two helpers every check uses: call the student's function, compare and explain -------------

# name -> (in words, test of a dtype)
_DTYPES = {
    "bool": ("a bool array", lambda dt: dt == np.bool_),
    "uint8": ("a uint8 array", lambda dt: dt == np.uint8),
    "float": ("an array of floats", lambda dt: dt.kind == "f"),
}


def _fmt(value) -> str:
    """A number in plain words: True/False, an integer, or a float with 4 significant digits."""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return f"{int(value):,}" if abs(int(value)) >= 10_000 else str(int(value))
    value = float(value)
    return f"{value:,.0f}" if 1e4 <= abs(value) < 1e15 else f"{value:.4g}"


def _fmt_pair(expected, got) -> tuple[str, str]:
    """Both numbers as :func:`_fmt` writes them, with more digits where those would print the same:
    a message never reads "should be 715,542, got 715,542"."""
    a, b = _fmt(expected), _fmt(got)
    if isinstance(expected, (bool, np.bool_)) or isinstance(got, (bool, np.bool_)):
        return a, b
    x, y = float(expected), float(got)

    def shown(text: str) -> float:
        return float(text.replace(",", ""))

    if x == y or shown(a) != shown(b):  # they print differently already
        return a, b
    for digits in range(6, 18):
        more = f"{x:,.{digits}g}", f"{y:,.{digits}g}"
        if more[0] != more[1]:
            return more
    return a, b


def _kind(value) -> str:
    """'a float', 'an int', 'None': what came back, in words."""
    if value is None:
        return "None"
    name = type(value).__name__
    return f"{'an' if name[0] in 'aeiou' else 'a'} {name}"


def _one_line(err: Exception) -> str:
    """The exception's first line of message, at most 200 characters, without a final full stop."""
    lines = str(err).strip().splitlines()
    text = lines[0].strip() if lines else ""
    text = text if len(text) <= 200 else text[:197] + "..."
    return f"{type(err).__name__}: {text}".rstrip(".: ") if text else type(err).__name__


def _hint(hint: str | None) -> str:
    return f" Hint: {hint}" if hint else ""


def _same(got: np.ndarray, expected: np.ndarray, rtol: float, atol: float) -> bool:
    """Equal shapes and values: exactly for bools and integers, within the tolerances for floats."""
    if got.shape != expected.shape:
        return False
    if got.dtype.kind in "biu" and expected.dtype.kind in "biu":
        return bool(np.array_equal(got, expected))
    return bool(np.allclose(got.astype(np.float64), expected.astype(np.float64), rtol, atol, equal_nan=True))


class _Exercise:
    """One exercise under check: its number, the student's function name, and how it fails."""

    def __init__(self, number: str, name: str | None = None):
        self.number = number
        self.name = name or EXERCISES[number][0]

    def fail(self, text: str):
        raise ExerciseFailed(f"Exercise {self.number} ({self.name}): {text}")

    def call(self, fn, args: tuple, case: str, error_hints=(), copy_args: bool = True):
        """Run the student's ``fn(*args)`` on copies of ``args``; any exception becomes a one-line failure.

        ``error_hints``: (substring of the exception's message, hint) pairs.
        """
        if not callable(fn):
            self.fail(f"pass the function itself, {self.name}, without calling it (got {_kind(fn)}).")
        try:
            with np.errstate(all="ignore"):
                return fn(*(copy.deepcopy(args) if copy_args else args))
        except NotImplementedError:
            raise ExerciseFailed(
                f"Exercise {self.number} ({self.name}) is not done yet: write its body in the cell above, "
                "then run this cell again."
            ) from None
        except Exception as err:  # any error of the student's code is reported in one line
            hint = next((h for key, h in error_hints if key in str(err)), None)
            raise ExerciseFailed(
                f"Exercise {self.number} ({self.name}): on {case} it raised {_one_line(err)}.{_hint(hint)}"
            ) from None

    def as_array(
        self, got, expected: np.ndarray, case: str, what: str, dtype=None, dtype_hint=None
    ) -> np.ndarray:
        """The student's result as an array of numbers, or a plain failure saying what came back."""
        if got is None:
            self.fail(f"on {case} it returned None. Hint: end the function with a `return` statement.")
        try:
            arr = np.asarray(got)
        except Exception:  # ragged lists, tensors that need .detach(), ...
            arr = np.asarray(None)
        if arr.dtype.kind not in "biuf":
            self.fail(f"on {case}, {what} should be numbers, but it returned {_kind(got)}.")
        if expected.ndim == 0:
            if arr.size != 1:
                self.fail(
                    f"on {case}, {what} should be one number, but it returned an array of shape {arr.shape}."
                )
            arr = arr.reshape(())
        if dtype is not None and not _DTYPES[dtype][1](arr.dtype):
            self.fail(
                f"on {case}, {what} should be {_DTYPES[dtype][0]}, but it has dtype {arr.dtype}."
                + _hint(dtype_hint)
            )
        return arr

    def compare(
        self,
        got,
        expected,
        case: str,
        what: str = "the result",
        *,
        mistakes=(),
        rtol: float = 1e-6,
        atol: float = 1e-9,
        dtype=None,
        dtype_hint=None,
        shape_hints=None,
        diagnose=None,
    ) -> None:
        """Fail unless ``got`` matches ``expected``; name the mistake when ``got`` matches one of them.

        ``mistakes``: (what a typical mistake returns, hint) pairs, tried in order (None entries skipped);
        ``shape_hints``: {wrong shape: hint}; ``diagnose(got) -> hint or None``: tried last.
        """
        expected = np.asarray(expected)
        arr = self.as_array(got, expected, case, what, dtype, dtype_hint)
        if arr.shape != expected.shape:
            hint = (shape_hints or {}).get(arr.shape)
            self.fail(
                f"on {case}, {what} should have shape {expected.shape}, but it has shape {arr.shape}."
                + _hint(hint)
            )
        if _same(arr, expected, rtol, atol):
            return
        hint = next(
            (h for alt, h in mistakes if alt is not None and _same(arr, np.asarray(alt), rtol, atol)), None
        )
        if hint is None and diagnose is not None:
            hint = diagnose(arr)
        if expected.ndim == 0:
            want, have = _fmt_pair(expected[()], arr[()])
            self.fail(f"on {case}, {what} should be {want}, got {have}.{_hint(hint)}")
        bad = ~np.isclose(arr.astype(np.float64), expected.astype(np.float64), rtol, atol, equal_nan=True)
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        where = str(index[0]) if len(index) == 1 else str(index)
        want, have = _fmt_pair(expected[index], arr[index])
        self.fail(f"on {case}, {what} at index {where} should be {want}, got {have}.{_hint(hint)}")


def _correct(text: str) -> None:
    print(f"Correct: {text}")


# --- lesson 01: variance reasoning (Eq. 1) -------------------------------------------------------------


def _knn_var(
    motor: np.ndarray, sensors: np.ndarray, k: int, ddof: int = 1, skip_self: bool = False, axis: int = 1
):
    """Brute-force kNN variance (for the typical mistakes; the reference is the package's)."""
    dist = np.linalg.norm(motor[:, None, :] - motor[None, :, :], axis=-1)
    order = np.argsort(dist, axis=1, kind="stable")
    idx = order[:, 1 : k + 1] if skip_self else order[:, :k]
    return sensors[idx].var(axis=axis, ddof=ddof)


def knn_variance(student) -> None:
    """Check exercise 1.1: ``knn_variance(motor, sensors, k)``.

    motor (N, d) float in [-1, 1], sensors (N, S) float -> (N, S): the sample variance (ddof=1) of each
    component over the k nearest samples in motor space (Euclidean), each sample one of its own k.
    Reference: ``variance.knn_conditional_variance(motor, sensors, k=k, ranges=[(-1, 1)] * d)``.
    """
    from bodyimage_lite.variance import knn_conditional_variance

    ex = _Exercise("1.1")
    motor = np.array([[-1.0], [-0.9], [0.9], [1.0]])
    sensors = np.array([[0.0, 1.0, 5.0], [2.0, 1.0, 5.0], [10.0, 3.0, 6.0], [14.0, 5.0, 9.0]])
    rng = np.random.default_rng(11)
    cases = [
        (
            "the 4-sample example (motor [-1, -0.9, 0.9, 1], sensors [[0, 1, 5], [2, 1, 5], [10, 3, 6], "
            "[14, 5, 9]], k=2)",
            motor,
            sensors,
            2,
        ),
        ("the same 4 samples with k=4 (every sample is a neighbour of every sample)", motor, sensors, 4),
        (
            "a random case (40 samples, 3 joints, 4 sensor components, k=5)",
            rng.uniform(-1, 1, (40, 3)),
            rng.normal(0.5, 0.2, (40, 4)),
            5,
        ),
    ]
    axis_hint = "take the variance over the k neighbours: axis 1 of sensors[neighbours], shape (N, k, S)."
    for case, m, s, k in cases:
        got = ex.call(student, (m, s, k), case)
        expected = knn_conditional_variance(m, s, k=k, ranges=[(-1.0, 1.0)] * m.shape[1])
        (n, c), all_var = s.shape, s.var(axis=0, ddof=1)
        mistakes = [
            (
                expected * (k - 1) / k,
                "that is the population variance (ddof=0); Eq. 1 is estimated with the "
                "sample variance, ddof=1 (divide by k - 1).",
            ),
            (
                _knn_var(m, s, k, skip_self=True) if k < n else None,
                "each sample counts itself as one of its k neighbours (its distance to itself is 0).",
            ),
            (
                np.broadcast_to(all_var, s.shape),
                "that is the variance over all samples; take it over each "
                "sample's k nearest neighbours only.",
            ),
            (_knn_var(m, s, k, axis=2) if k == c else None, axis_hint),
        ]
        shape_hints = {
            (n, k): axis_hint,
            (k, c): axis_hint,
            (n,): axis_hint,
            (c,): "return one variance per sample and component, (N, S), over each sample's neighbours.",
        }
        ex.compare(
            got,
            expected,
            case,
            "the variance",
            mistakes=mistakes,
            rtol=1e-4,
            atol=1e-6,
            dtype="float",
            shape_hints=shape_hints,
        )
    _correct(
        "knn_variance gives the sample variance of each component over each sample's k nearest motor "
        "states, itself included."
    )


def body_from_variance(student) -> None:
    """Check exercise 1.2: ``body_from_variance(variance, threshold)``.

    variance (N, S) -> (S,) bool: body where the component's mean variance over the samples is <= threshold.
    """
    ex = _Exercise("1.2")
    hand = np.array([[0.01, 0.125, 0.5, 0.0], [0.02, 0.375, 0.6, 0.5], [0.03, 0.25, 0.7, 0.1]])
    rng = np.random.default_rng(12)
    rand = rng.gamma(2.0, 0.02, (50, 20)) * rng.uniform(0.2, 3.0, 20)
    cases = [
        ("the 3 x 4 example (column means 0.02, 0.25, 0.6, 0.2) with threshold 0.25", hand, 0.25),
        (
            "a random case (50 samples, 20 components) with the median column mean as threshold",
            rand,
            float(np.median(rand.mean(axis=0))),
        ),
    ]
    for case, v, t in cases:
        got = ex.call(student, (v, t), case)
        mean = v.mean(axis=0)
        expected = mean <= t
        reversed_hint = (
            "the comparison is reversed: the body is where the variance is LOW, mean <= threshold."
        )
        average_hint = "average the variance over the samples first (variance.mean(axis=0)), then compare."
        mistakes = [
            (mean < t, "use <=: a component whose mean variance equals the threshold is body."),
            (mean >= t, reversed_hint),
            (mean > t, reversed_hint),
            ((v <= t).all(axis=0), average_hint),
            ((v <= t).any(axis=0), average_hint),
        ]
        shape_hints = {v.shape: average_hint, (len(v),): "average over axis 0 (the samples), not axis 1."}
        ex.compare(
            got,
            expected,
            case,
            "the body mask",
            mistakes=mistakes,
            dtype="bool",
            shape_hints=shape_hints,
            dtype_hint="compare the mean variance with the threshold: that gives bools.",
        )
    _correct(
        "body_from_variance marks a component as body where its mean conditional variance is at most "
        "the threshold."
    )


def samples_needed(student) -> None:
    """Check exercise 1.3: ``samples_needed(n_ref, d_ref, d)`` -> n_ref ** (d / d_ref), a float."""
    ex = _Exercise("1.3")
    cases = [(100, 2, 4), (8000, 4, 6), (350, 3, 5)]
    for n, d_ref, d in cases:
        case = f"n_ref={n}, d_ref={d_ref}, d={d}"
        got = ex.call(student, (n, d_ref, d), case)
        mistakes = [
            (
                n * d / d_ref,
                "the neighbour distance scales as n ** (-1 / d): keeping it equal between d_ref and d "
                "gives a power of n_ref, not a product.",
            ),
            (
                n ** (d_ref / d),
                "the exponent is upside down: more joints must need more samples, not fewer.",
            ),
            (n**d / d_ref, "mind the brackets: the whole ratio of the dimensions is the exponent."),
        ]
        ex.compare(got, n ** (d / d_ref), case, "the number of samples", mistakes=mistakes, rtol=1e-9)
    _correct("samples_needed grows as n_ref ** (d / d_ref): each extra joint multiplies the data needed.")


# --- lesson 02: data synthesis -------------------------------------------------------------------------


def composite(student) -> None:
    """Check exercise 2.1: ``composite(render, mask, background)``.

    render (H, W, 3) uint8, mask (H, W) bool, background (H, W, 3) uint8 -> (H, W, 3) uint8: the render
    where mask is True, the background elsewhere. Reference: ``dataset.composite``.
    """
    from bodyimage_lite.dataset import composite as reference

    ex = _Exercise("2.1")
    red, green = np.zeros((2, 3, 3), np.uint8), np.zeros((2, 3, 3), np.uint8)
    red[...] = (200, 10, 10)
    green[...] = (0, 255, 0)
    left = np.zeros((2, 3), bool)
    left[:, 0] = True
    rng = np.random.default_rng(21)
    cases = [
        (
            "a 2 x 3 image (red arm (200, 10, 10) in the left column, green background (0, 255, 0))",
            red,
            left,
            green,
        ),
        (
            "a random 12 x 16 image",
            rng.integers(0, 256, (12, 16, 3), np.uint8),
            rng.random((12, 16)) < 0.4,
            rng.integers(0, 256, (12, 16, 3), np.uint8),
        ),
    ]
    for case, render, mask, background in cases:
        got = ex.call(
            student,
            (render, mask, background),
            case,
            error_hints=[
                (
                    "broadcast",
                    "give the (H, W) mask a colour axis, mask[..., None], so that it "
                    "broadcasts against the (H, W, 3) images.",
                )
            ],
        )
        expected = reference(render, mask, background)

        def channels(arr, expected=expected):
            ok = [np.array_equal(arr[..., c], expected[..., c]) for c in range(3)]
            return (
                "only some colour channels are right: apply the mask to all three (mask[..., None])."
                if (any(ok) and not all(ok))
                else None
            )

        mistakes = [
            (
                reference(render, ~mask, background),
                "the mask is inverted: take the render where mask is True.",
            ),
            (render * mask[..., None], "the background must fill the pixels outside the mask."),
        ]
        ex.compare(
            got,
            expected,
            case,
            "the image",
            mistakes=mistakes,
            dtype="uint8",
            diagnose=channels,
            dtype_hint="keep the images' uint8: choosing each pixel from one image or the other keeps the "
            "dtype, while multiplying by a float mask makes floats.",
        )
    _correct("composite keeps the arm's pixels and takes the background everywhere else.")


def _block_mean(x: np.ndarray, f: int, layout: str = "right") -> np.ndarray:
    """Mean of each f x f block of x (H, W[, C]).

    ``layout``: "right", or one of the usual wrong reshapes, "rows-cols" and "strided".
    """
    h, w, rest = x.shape[0] // f, x.shape[1] // f, x.shape[2:]
    x = np.asarray(x, np.float64)
    if layout == "rows-cols":
        return x.reshape(h, w, f, f, *rest).mean(axis=(2, 3))
    if layout == "strided":
        return x.reshape(f, h, f, w, *rest).mean(axis=(0, 2))
    return x.reshape(h, f, w, f, *rest).mean(axis=(1, 3))


_RESHAPE_HINT = (
    "your blocks mix rows and columns: reshape(H // f, f, W // f, f, C) keeps each f x f block together, "
    "then average axes 1 and 3."
)


def area_downsample(student) -> None:
    """Check exercise 2.2: ``area_downsample(image, factor)``.

    image (H, W, C) float or uint8 -> (H / factor, W / factor, C) float64, the mean of each
    factor x factor block.
    """
    ex = _Exercise("2.2")
    rng = np.random.default_rng(22)
    cases = [
        (
            "the 2 x 4 one-channel image [[0, 1, 2, 3], [4, 5, 6, 7]] with factor 2",
            np.arange(8.0).reshape(2, 4, 1),
            2,
        ),
        ("a random 4 x 6 uint8 RGB image with factor 2", rng.integers(0, 256, (4, 6, 3), np.uint8), 2),
        ("a random 12 x 18 float RGB image with factor 3", rng.random((12, 18, 3)), 3),
    ]
    for case, image, f in cases:
        got = ex.call(student, (image, f), case)
        expected = _block_mean(image, f)
        nearest = (
            "that samples one pixel per block (nearest neighbour); average all f x f pixels of each block."
        )
        mistakes = [
            (image[::f, ::f], nearest),
            (image[f // 2 :: f, f // 2 :: f], nearest),
            (_block_mean(image, f, "rows-cols"), _RESHAPE_HINT),
            (_block_mean(image, f, "strided"), _RESHAPE_HINT),
            (
                np.floor(expected),
                "the mean of a block is rarely a whole number: do not round it or cast it to uint8.",
            ),
        ]
        shape_hints = {expected.shape[:2]: "keep the colour axis: the result is (H / f, W / f, C)."}
        ex.compare(
            got,
            expected,
            case,
            "the downsampled image",
            mistakes=mistakes,
            dtype="float",
            shape_hints=shape_hints,
            dtype_hint="return floats: the mean of a block is rarely a whole number (do not cast to uint8).",
        )
    _correct("area_downsample averages each factor x factor block.")


def ground_truth_mask(student) -> None:
    """Check exercise 2.3: ``ground_truth_mask(mask, factor)``.

    mask (H, W) bool -> (H / factor, W / factor) bool: True where at least half of the block is body.
    """
    ex = _Exercise("2.3")
    hand = np.zeros((2, 10), bool)
    hand[:, 0:2] = True  # block 0: 4 of 4
    hand[0, 2:4] = True  # block 1: 2 of 4, exactly half
    hand[0, 4] = True  # block 2: 1 of 4
    hand[:, 6] = True
    hand[0, 7] = True  # block 3: 3 of 4; block 4 empty
    rng = np.random.default_rng(23)
    rand = rng.random((12, 16)) < 0.5
    rand[:4, :4] = False
    rand[:2, :4] = True  # one block exactly half covered
    cases = [
        ("the 2 x 10 mask with factor 2 (blocks covered 4, 2, 1, 3 and 0 of 4)", hand, 2),
        ("a random 12 x 16 mask with factor 4", rand, 4),
    ]
    for case, mask, f in cases:
        got = ex.call(student, (mask, f), case)
        coverage = _block_mean(mask, f)
        rule = "the rule is coverage >= 0.5 (at least half of the block), not any() or all() of it."
        mistakes = [
            (coverage > 0.5, "use >= 0.5: a block exactly half covered counts as body."),
            (coverage > 0, rule),
            (coverage == 1, rule),
            (_block_mean(mask, f, "rows-cols") >= 0.5, _RESHAPE_HINT),
            (_block_mean(mask, f, "strided") >= 0.5, _RESHAPE_HINT),
        ]
        ex.compare(
            got,
            coverage >= 0.5,
            case,
            "the mask",
            mistakes=mistakes,
            dtype="bool",
            dtype_hint="compare the coverage with 0.5: that gives bools.",
        )
    _correct("ground_truth_mask marks a block as body where at least half of it is covered.")


# --- lesson 03: losses and schedules (Eq. 2-3) ---------------------------------------------------------


def _reference_losses(s_hat, e_hat, s, detach: bool = False):
    """L_rec, L_err and the gradients of their sum with respect to s_hat and e_hat (as numpy)."""
    import torch

    sh, eh = s_hat.clone().requires_grad_(True), e_hat.clone().requires_grad_(True)
    err = (sh - s).abs()
    l_rec, l_err = err.mean(), (eh - (err.detach() if detach else err)).abs().mean()
    g_s, g_e = torch.autograd.grad(l_rec + l_err, (sh, eh))
    return l_rec.item(), l_err.item(), g_s.numpy(), g_e.numpy()


def _check_losses(ex: _Exercise, student, case: str, s_hat, e_hat, s) -> None:
    import torch

    sh, eh = s_hat.clone().requires_grad_(True), e_hat.clone().requires_grad_(True)
    out = ex.call(student, (sh, eh, s.clone()), case, copy_args=False)
    if not isinstance(out, (tuple, list)) or len(out) != 2:
        ex.fail(f"on {case} it returned {_kind(out)}; return the pair (L_rec, L_err).")
    for name, t in zip(("L_rec", "L_err"), out, strict=True):
        if not isinstance(t, torch.Tensor):
            ex.fail(
                f"on {case}, {name} is {_kind(t)}, not a torch tensor. Hint: stay with torch "
                "operations (a number from .item() or numpy carries no gradient)."
            )
        if t.numel() != 1:
            ex.fail(
                f"on {case}, {name} should be one number, but it has shape {tuple(t.shape)}. "
                "Hint: average over all elements with .mean()."
            )
        if not t.requires_grad:
            ex.fail(
                f"on {case}, {name} carries no gradient. Hint: compute it with torch operations on s_hat and "
                "e_hat, without .detach(), .item() or numpy."
            )
    l_rec, l_err, g_s, g_e = _reference_losses(s_hat, e_hat, s)
    diff = s_hat - s
    err = diff.abs()
    squared = "use absolute errors, not squared ones."
    tol = {"rtol": 1e-5, "atol": 1e-7}
    rec_mistakes = [
        (float((diff**2).mean()), squared),
        (float(err.sum()), "average the errors (.mean()), do not sum them."),
    ]
    ex.compare(out[0].detach().item(), l_rec, case, "L_rec", mistakes=rec_mistakes, **tol)
    ex.compare(
        out[1].detach().item(),
        l_err,
        case,
        "L_err",
        **tol,
        mistakes=[
            (float((e_hat - s).abs().mean()), "L_err must compare e_hat with |s_hat - s|, not with s."),
            (float(((e_hat - err) ** 2).mean()), squared),
            (
                float((e_hat - diff**2).abs().mean()),
                "the target of e_hat is the absolute error |s_hat - s|, not squared.",
            ),
            (
                float((e_hat - diff).abs().mean()),
                "the target of e_hat is the absolute error |s_hat - s|, not s_hat - s.",
            ),
            (float((e_hat - err).abs().sum()), "average the errors (.mean()), do not sum them."),
        ],
    )
    grads = torch.autograd.grad((out[0] + out[1]).sum(), (sh, eh), allow_unused=True)
    g_s_got, g_e_got = (np.zeros(s.shape) if g is None else g.numpy() for g in grads)
    _, _, g_s_detached, _ = _reference_losses(s_hat, e_hat, s, detach=True)
    ex.compare(
        g_s_got,
        g_s,
        case,
        "the gradient of L_rec + L_err with respect to s_hat",
        rtol=1e-4,
        atol=1e-7,
        mistakes=[(g_s_detached, "the paper's L_err is not detached: its gradient also reaches s_hat.")],
    )
    ex.compare(
        g_e_got, g_e, case, "the gradient of L_rec + L_err with respect to e_hat", rtol=1e-4, atol=1e-7
    )


def paper_losses(student) -> None:
    """Check exercise 3.1: ``paper_losses(s_hat, e_hat, s)``.

    torch tensors (B, 3, h, w) -> (L_rec, L_err) scalar tensors: L_rec = mean |s_hat - s|,
    L_err = mean |e_hat - |s_hat - s||, the target not detached. Values and gradients are checked.
    """
    import torch

    ex = _Exercise("3.1")
    g = torch.Generator().manual_seed(31)
    pixel = [torch.tensor(v).reshape(1, 3, 1, 1) for v in ([0.5, 0.2, 0.9], [0.5, 0.2, 0.1], [0.1, 0.3, 0.6])]
    cases = [
        ("one pixel (s_hat = (0.5, 0.2, 0.9), e_hat = (0.5, 0.2, 0.1), s = (0.1, 0.3, 0.6))", *pixel),
        (
            "random tensors of shape (2, 3, 4, 5)",
            torch.rand(2, 3, 4, 5, generator=g),
            0.5 * torch.rand(2, 3, 4, 5, generator=g),
            torch.rand(2, 3, 4, 5, generator=g),
        ),
    ]
    for case, s_hat, e_hat, s in cases:
        _check_losses(ex, student, case, s_hat, e_hat, s)
    _correct("paper_losses gives the paper's L_rec and L_err, and the gradient of L_err also reaches s_hat.")


def _check_points(ex: _Exercise, student, names, points, reference, what: str, mistakes) -> None:
    """Call ``student(*p)`` at each point and compare with ``reference(*p)``.

    ``mistakes(*p)``: (what a typical mistake returns, hint) pairs.

    ``names``: the arguments' names, for the messages.
    """
    for p in points:
        case = ", ".join(f"{n}={_fmt(v)}" for n, v in zip(names, p, strict=True))
        got = ex.call(student, p, case)
        ex.compare(got, reference(*p), case, what, mistakes=mistakes(*p), rtol=1e-12, atol=1e-15)


def schedules(lr_schedule, alpha_schedule) -> None:
    """Check exercise 3.2: ``lr_schedule(it, iterations, lr_start, lr_end)`` and
    ``alpha_schedule(it, iterations, fraction)``.

    The LR falls linearly from lr_start at it = 0 to lr_end at it = iterations - 1; alpha rises linearly
    from 0 at it = 0 to 1 at it = fraction * iterations, then stays 1. Exact to 1e-12 (relative).
    References: ``training.lr_at`` and ``training.alpha_at``.
    """
    from bodyimage_lite.config import TrainConfig
    from bodyimage_lite.training import alpha_at, lr_at

    lr = _Exercise("3.2", "lr_schedule")
    points = [(0, 11, 1.0, 0.0), (5, 11, 1.0, 0.0), (10, 11, 1.0, 0.0)] + [
        (it, 50, 2e-3, 1e-5) for it in range(50)
    ]

    def lr_mistakes(it, n, a, b):
        return [
            (
                a + (b - a) * it / n,
                "the LR must reach lr_end at the last iteration, it = iterations - 1: "
                "divide by iterations - 1, not iterations.",
            ),
            (b + (a - b) * it / (n - 1), "the LR starts at lr_start and falls to lr_end, not the other way."),
        ]

    _check_points(
        lr,
        lr_schedule,
        ("it", "iterations", "lr_start", "lr_end"),
        points,
        lambda it, n, a, b: lr_at(TrainConfig(n, lr_start=a, lr_end=b), it),
        "the LR",
        lr_mistakes,
    )

    alpha = _Exercise("3.2", "alpha_schedule")
    points = [(0, 100, 0.5), (25, 100, 0.5), (50, 100, 0.5), (80, 100, 0.5)] + [
        (it, 40, 0.3) for it in range(40)
    ]

    def alpha_mistakes(it, n, f):
        return [
            (it / (f * n), "alpha must stay at 1 once it gets there: cap it with min(1, ...)."),
            (
                min(1.0, it / (f * (n - 1))),
                "alpha reaches 1 at it = fraction * iterations, not fraction * (iterations - 1).",
            ),
            (min(1.0, it * f / n), "divide by the ramp's length, fraction * iterations."),
        ]

    _check_points(
        alpha,
        alpha_schedule,
        ("it", "iterations", "fraction"),
        points,
        lambda it, n, f: alpha_at(TrainConfig(n, alpha_fraction=f), it),
        "alpha",
        alpha_mistakes,
    )
    _correct(
        "lr_schedule falls linearly from lr_start to lr_end at the last iteration, and alpha_schedule rises "
        "linearly to 1 and stays there."
    )


# --- lesson 04: the threshold --------------------------------------------------------------------------


def _scan_crossing(weights, means, stds, n: int = 200_001) -> float | None:
    """Brute force: scan a fine grid between the means for where the weighted log-densities cross."""
    w, m, s = (np.asarray(a, np.float64).ravel() for a in (weights, means, stds))
    lo, hi = np.argsort(m)
    x = np.linspace(m[lo], m[hi], n)[:, None]
    logp = np.log(w) - np.log(s) - 0.5 * ((x - m) / s) ** 2  # (n, 2)
    d = logp[:, lo] - logp[:, hi]  # > 0 where the low component wins
    change = np.nonzero((d[:-1] > 0) & (d[1:] <= 0))[0]
    if change.size == 0:
        return None
    i = change[0]
    return float(x[i, 0] - d[i] * (x[i + 1, 0] - x[i, 0]) / (d[i + 1] - d[i]))


def _quadratic_roots(weights, means, stds, normalised: bool = True) -> list[float]:
    """All real T where w1 N(T; m1, s1) = w2 N(T; m2, s2); ``normalised=False`` drops the 1/s factors."""
    (w1, w2), (m1, m2), (s1, s2) = (np.asarray(a, np.float64).ravel() for a in (weights, means, stds))
    a = 1 / (2 * s2**2) - 1 / (2 * s1**2)
    b = m1 / s1**2 - m2 / s2**2
    c = (
        m2**2 / (2 * s2**2)
        - m1**2 / (2 * s1**2)
        + math.log(w1 / w2)
        + (math.log(s2 / s1) if normalised else 0.0)
    )
    if abs(a) < 1e-12 * (abs(b) + abs(c) + 1e-300):
        return [-c / b] if b != 0 else []
    disc = b * b - 4 * a * c
    if disc < 0:
        return []
    return [(-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)]


def equal_posterior_threshold(student) -> None:
    """Check exercise 4.1: ``equal_posterior_threshold(weights, means, stds)``.

    Two components (arrays of 2, any order) -> float T between the means where
    w1 N(T; m1, s1) = w2 N(T; m2, s2). Compared with a brute-force scan between the means.
    """
    ex = _Exercise("4.1")
    imprecise = 0.0  # the largest deviation a grid search left, as a share of the means' distance
    rng = np.random.default_rng(41)
    rand = (np.r_[0.35, 0.65], rng.uniform(0.0, 1.0, 2) + np.r_[0.0, 0.6], rng.uniform(0.05, 0.2, 2))
    cases = [
        ("weights (0.5, 0.5), means (0, 1), stds (0.2, 0.2)", ([0.5, 0.5], [0.0, 1.0], [0.2, 0.2])),
        ("weights (0.8, 0.2), means (0, 1), stds (0.25, 0.25)", ([0.8, 0.2], [0.0, 1.0], [0.25, 0.25])),
        (
            "weights (0.7, 0.3), means (0.2, 0.03), stds (0.06, 0.01): the high component first",
            ([0.7, 0.3], [0.2, 0.03], [0.06, 0.01]),
        ),
        (
            "a random pair: weights ({:.4g}, {:.4g}), means ({:.4g}, {:.4g}), stds ({:.4g}, {:.4g})".format(
                *np.concatenate(rand)
            ),
            rand,
        ),
    ]
    for case, params in cases:
        w, m, s = (np.asarray(a, np.float64) for a in params)
        got = ex.call(student, (w, m, s), case)
        expected = _scan_crossing(w, m, s)
        lo, hi = sorted(m)
        equal_w = [0.5, 0.5]
        mistakes = [
            (r, "the quadratic's other root lies outside the means: take the one between them.")
            for r in _quadratic_roots(w, m, s)
            if not lo <= r <= hi
        ]
        mistakes += [
            (r, "the weights matter: the heavier component pushes T towards the lighter one's mean.")
            for r in _quadratic_roots(equal_w, m, s)
        ]
        mistakes += [
            (r, "the Gaussian density has a factor 1 / std in front: a wider component is also lower.")
            for r in _quadratic_roots(w, m, s, normalised=False)
        ]
        mistakes += [
            (r, "the stds matter: each Gaussian's exponent is -(T - mean)^2 / (2 std^2).")
            for r in _quadratic_roots(w, m, np.ones(2))
        ]
        mistakes += [
            (
                (lo + hi) / 2,
                "T is the midpoint of the means only when the weights and the stds are equal: "
                "solve w1 N(T; m1, s1) = w2 N(T; m2, s2).",
            )
        ]
        # A grid search (the authors' code scans 1000 points) is right to within its step: accepted,
        # and said so below, where the closed form would be exact.
        try:
            off = abs(float(got) - expected) if np.ndim(got) == 0 else np.inf
        except (TypeError, ValueError):
            off = np.inf  # not a number: compare() says what came back
        if 1e-6 * (hi - lo) < off <= (hi - lo) / 500:
            imprecise = max(imprecise, off / (hi - lo))
            continue
        ex.compare(got, expected, case, "T", mistakes=mistakes, rtol=0.0, atol=1e-6 * (hi - lo))
    if imprecise:
        _correct(
            "equal_posterior_threshold finds the crossing, to within "
            f"{imprecise:.1e} of the distance between the means: the precision of a grid search. "
            "The closed form (the quadratic) gives it exactly; a finer grid or a root finder gets closer."
        )
        return
    _correct(
        "equal_posterior_threshold finds the point between the means where the weighted densities are equal."
    )


@functools.lru_cache(maxsize=1)
def _gmm_cases() -> list[tuple[str, np.ndarray, float, float]]:
    """(description, errors, reference T, midpoint of the fitted means) for the 4.2 check, computed once."""
    from sklearn.mixture import GaussianMixture

    rng = np.random.default_rng(42)
    specs = [
        (
            "3000 errors in a flat array: 20 % N(0.03, 0.01), 80 % N(0.2, 0.06)",
            (3000,),
            0.2,
            (0.03, 0.01),
            (0.2, 0.06),
        ),
        (
            "errors of shape (10, 6, 8, 3): 30 % N(0.05, 0.02), 70 % N(0.3, 0.08)",
            (10, 6, 8, 3),
            0.3,
            (0.05, 0.02),
            (0.3, 0.08),
        ),
    ]
    out = []
    for case, shape, body, (m1, s1), (m2, s2) in specs:
        n = int(np.prod(shape))
        n_body = round(body * n)
        e = np.r_[rng.normal(m1, s1, n_body), rng.normal(m2, s2, n - n_body)]
        e = np.clip(rng.permutation(e), 0.0, None).reshape(shape)
        gmm = GaussianMixture(n_components=2, n_init=5, random_state=0).fit(e.reshape(-1, 1))
        means = gmm.means_.ravel()
        t = _scan_crossing(gmm.weights_, means, np.sqrt(gmm.covariances_.ravel()))
        out.append((case, e, t, float(means.mean())))
    return out


def gmm_threshold(student) -> None:
    """Check exercise 4.2: ``gmm_threshold(errors)``.

    errors any shape -> T: ``GaussianMixture(n_components=2, n_init=5, random_state=0)`` on
    errors.reshape(-1, 1), then the equal-posterior point; compared with the same fit and a scan, within 2e-3.
    """
    ex = _Exercise("4.2")
    shape_hint = "GaussianMixture wants one value per row: fit it on errors.reshape(-1, 1)."
    for case, errors, expected, midpoint in _gmm_cases():
        got = ex.call(
            student,
            (errors,),
            case,
            error_hints=[("2D array", shape_hint), ("dim", shape_hint), ("n_samples", shape_hint)],
        )
        mistakes = [
            (midpoint, "T is where the two weighted densities are equal, not the midpoint of the means.")
        ]
        ex.compare(got, expected, case, "T", mistakes=mistakes, rtol=0.0, atol=2e-3)
    _correct(
        f"gmm_threshold finds the paper's threshold (T = {_gmm_cases()[0][2]:.4g} on the first test errors)."
    )


# --- lesson 05: metrics --------------------------------------------------------------------------------


def _mask_cases(seed: int):
    """Hand-checkable and random (pred (N, h, w, 3), true (N, h, w)) masks shared by 5.1 and 5.2."""
    pred, true = np.zeros((1, 2, 2, 3), bool), np.zeros((1, 2, 2), bool)
    true[0, 0, :] = True  # 2 pixels = 6 components
    pred[0, 0, :, :] = True
    pred[0, 1, 0, 0] = True  # plus one channel of another pixel
    empty_p, empty_t = np.zeros((2, 2, 2, 3), bool), np.zeros((2, 2, 2), bool)
    empty_p[1, 0, 0, :2] = True
    empty_t[1, 0, :] = True
    rng = np.random.default_rng(seed)
    rand_p, rand_t = rng.random((4, 5, 6, 3)) < 0.4, rng.random((4, 5, 6)) < 0.4
    rand_p[3], rand_t[3] = False, False
    return [
        (
            "one 2 x 2 image (true: the top row; predicted: the top row and the red channel of pixel (1, 0))",
            pred,
            true,
        ),
        ("two 2 x 2 images, the first with no body and nothing predicted", empty_p, empty_t),
        ("a random batch of 4 images of 5 x 6 (the last one empty)", rand_p, rand_t),
    ]


def _per_sample(x: np.ndarray) -> np.ndarray:
    return x.reshape(len(x), -1).sum(axis=1).astype(np.float64)


def mask_match(student) -> None:
    """Check exercise 5.1: ``mask_match(pred_mask, true_mask)``.

    pred (N, h, w, 3) bool, true (N, h, w) bool -> (N,) IoU, the three channels separate components,
    1.0 where the union is empty. Reference: ``metrics.mask_match``.
    """
    from bodyimage_lite.metrics import mask_match as reference

    ex = _Exercise("5.1")
    for case, pred, true in _mask_cases(51):
        got = ex.call(student, (pred, true), case)
        expected = reference(pred, true)
        empty = _per_sample(pred | true[..., None]) == 0
        full = np.broadcast_to(true[..., None], pred.shape)
        one = "your IoU treats the three channels as one: repeat the true mask over them, true[..., None]."
        batch = np.full(len(pred), (pred & full).sum() / max((pred | full).sum(), 1))
        mistakes = [
            (reference(pred.any(axis=-1), true), one),
            (reference(pred.all(axis=-1), true), one),
            (
                np.where(empty, np.nan, expected),
                "where the union is empty the IoU is 1 (nothing to get wrong), not NaN.",
            ),
            (
                np.where(empty, 0.0, expected),
                "where the union is empty the IoU is 1 (nothing to get wrong), not 0.",
            ),
            (
                batch,
                "one IoU per sample: sum over each image's components (axes 1, 2, 3), not the whole batch.",
            ),
        ]
        shape_hints = {(): "return one IoU per sample, shape (N,), summing over axes 1, 2 and 3 only."}
        hints = {
            "shape_hints": shape_hints,
            "dtype_hint": "divide the intersection's count by the union's: floats.",
        }
        ex.compare(got, expected, case, "the IoU", mistakes=mistakes, dtype="float", **hints)
    _correct("mask_match gives each sample's IoU over its R, G and B components, and 1 for an empty union.")


def appearance_match(student) -> None:
    """Check exercise 5.2: ``appearance_match(s_hat, clean, pred_mask, true_mask)``.

    s_hat, clean (N, h, w, 3) float; masks as in 5.1 -> (N,) 1 - mean |s_hat - clean| over the
    intersection's components, 1.0 where it is empty. Reference: ``metrics.appearance_match``.
    """
    from bodyimage_lite.metrics import appearance_match as reference

    ex = _Exercise("5.2")
    rng = np.random.default_rng(52)
    for described, pred, true in _mask_cases(52):
        s_hat, clean, case = rng.random(pred.shape), rng.random(pred.shape), described
        if len(pred) == 1:
            s_hat[0] = [[[0.5, 0.5, 0.9], [0.2, 0.8, 0.1]], [[0.9, 0.9, 0.9], [0.9, 0.9, 0.9]]]
            clean[0] = [[[0.4, 0.8, 0.1], [0.1, 0.3, 0.6]], [[0.2, 0.2, 0.2], [0.2, 0.2, 0.2]]]
            case = (
                described[:-1]
                + "; |s_hat - clean| = (0.1, 0.3, 0.8), (0.1, 0.5, 0.5) on the top row, 0.7 below)"
            )
        got = ex.call(student, (s_hat, clean, pred, true), case)
        expected = reference(s_hat, clean, pred, true)
        full = np.broadcast_to(true[..., None], pred.shape)
        inter, diff = pred & full, np.abs(s_hat - clean)
        empty = _per_sample(inter) == 0
        everywhere = np.ones(pred.shape, bool)
        not_inter = "average over the intersection of the two masks (pred_mask & true_mask[..., None]) only."
        mistakes = [
            (reference(s_hat, clean, everywhere, everywhere[..., 0]), not_inter),
            (reference(s_hat, clean, pred, everywhere[..., 0]), not_inter),
            (reference(s_hat, clean, everywhere, true), not_inter),
            (reference(s_hat, clean, pred | full, everywhere[..., 0]), not_inter),
            (
                1 - _per_sample(np.where(inter, diff**2, 0)) / np.maximum(_per_sample(inter), 1) * ~empty,
                "use absolute differences, not squared ones.",
            ),
            (np.where(empty, np.nan, expected), "where the intersection is empty the match is 1, not NaN."),
            (np.where(empty, 0.0, expected), "where the intersection is empty the match is 1, not 0."),
        ]
        shape_hints = {(): "return one value per sample, shape (N,)."}
        ex.compare(
            got,
            expected,
            case,
            "the appearance match",
            mistakes=mistakes,
            dtype="float",
            shape_hints=shape_hints,
        )
    _correct(
        "appearance_match is 1 - mean |s_hat - clean| over each sample's intersection, 1 where it is empty."
    )


# --- lesson 06: sweeping a joint -----------------------------------------------------------------------


def sweep_postures(student) -> None:
    """Check exercise 6.1: ``sweep_postures(base, joint, n_steps)``.

    base (4,) radians, joint 0-3 -> (n_steps, 4): the base posture with that joint swept linearly over its
    whole range in ``config.ARM.joint_ranges`` (both ends included), the other joints held.
    """
    from bodyimage_lite.config import ARM

    ex = _Exercise("6.1")
    rng = np.random.default_rng(61)
    base = np.array([0.1, -0.5, 0.5, 0.2])
    cases = [(base, 0, 3), (base, 2, 5), (rng.uniform(*np.transpose(ARM.joint_ranges)), 1, 7)]
    for b, joint, n in cases:
        lo, hi = ARM.joint_ranges[joint]
        case = (
            f"base [{', '.join(_fmt(v) for v in b)}], joint={joint} ({ARM.joint_names[joint]}, range "
            f"[{_fmt(lo)}, {_fmt(hi)}]), n_steps={n}"
        )
        got = ex.call(student, (b, joint, n), case)
        sweep = np.linspace(lo, hi, n)

        def posture(values, held=b, column=joint):
            out = np.tile(held, (len(values), 1))
            out[:, column] = values
            return out

        def wrong_column(arr, sweep=sweep, joint=joint):
            cols = [j for j in range(4) if j != joint and np.allclose(arr[:, j], sweep)]
            return f"you swept column {cols[0]}; the joint to sweep is column {joint}." if cols else None

        ends = "the sweep includes both ends of the range: np.linspace(lo, hi, n_steps), not np.arange."
        mistakes = [
            (posture(sweep, held=np.zeros(4)), "the other joints must keep the base posture's angles."),
            (
                posture(np.linspace(-1, 1, n)) if (lo, hi) != (-1, 1) else None,
                f"sweep over this joint's own range, ARM.joint_ranges[{joint}] = ({_fmt(lo)}, {_fmt(hi)}).",
            ),
            (posture(lo + (hi - lo) * np.arange(n) / n), ends),
        ]
        shape_hints = {(n - 1, 4): ends, (4, n): "one posture per row: the result is (n_steps, 4)."}
        ex.compare(
            got,
            posture(sweep),
            case,
            "the postures",
            mistakes=mistakes,
            dtype="float",
            shape_hints=shape_hints,
            diagnose=wrong_column,
        )
    _correct(
        "sweep_postures sweeps one joint over its whole range, both ends included, and holds the others."
    )


def worst_posture(student) -> None:
    """Check exercise 6.2: ``worst_posture(motors, ious)`` -> (index, motor row) of the lowest IoU."""
    from bodyimage_lite.config import ARM

    ex = _Exercise("6.2")
    rng = np.random.default_rng(62)
    hand = np.array([[0.0, -0.5, 0.5, 0.0], [0.5, -0.2, 0.9, -0.5], [-0.5, -0.8, 0.1, 0.5]])
    cases = [
        ("3 postures with IoUs (0.9, 0.2, 0.7)", hand, np.array([0.9, 0.2, 0.7])),
        (
            "20 random postures and IoUs",
            rng.uniform(*np.transpose(ARM.joint_ranges), (20, 4)),
            rng.uniform(0.3, 1.0, 20),
        ),
    ]
    for case, motors, ious in cases:
        got = ex.call(student, (motors, ious), case)
        if not isinstance(got, (tuple, list)) or len(got) != 2:
            ex.fail(f"on {case} it returned {_kind(got)}; return the pair (index, motor row).")
        worst = int(np.argmin(ious))
        ex.compare(
            got[0],
            worst,
            case,
            "the index",
            mistakes=[
                (
                    int(np.argmax(ious)),
                    "that is the best posture: the worst one has the lowest IoU (np.argmin).",
                )
            ],
        )
        ex.compare(
            got[1],
            motors[worst],
            case,
            "the motor row",
            shape_hints={motors.shape: "return only the worst posture's row, motors[index]."},
        )
    _correct("worst_posture finds the posture with the lowest IoU.")


def object_share(student) -> None:
    """Check exercise 7.1: ``object_share(pred_mask, object_coverage)`` -> float in [0, 1]."""
    ex = _Exercise("7.1")
    cov = np.zeros((2, 4, 4), np.float32)
    cov[0, 0, :2] = 1.0
    cov[1, 3, 3] = 0.4  # under half covered: not an object pixel
    pred = np.zeros((2, 4, 4, 3), bool)
    pred[0, 0, 0] = True
    pred[0, 0, 1, 0] = True
    pred[1, 3, 3] = True
    rng = np.random.default_rng(71)
    big_cov = rng.uniform(0, 1, (6, 10, 12)).astype(np.float32) * (rng.uniform(size=(6, 10, 12)) < 0.3)
    big_pred = rng.uniform(size=(6, 10, 12, 3)) < 0.4
    cases = [
        ("two object pixels, one taken in all channels and one in one channel", pred, cov, 4 / 6),
        ("a random case", big_pred, big_cov, None),
    ]
    for case, p, c, known in cases:
        obj = np.broadcast_to((c >= 0.5)[..., None], p.shape)
        expected = known if known is not None else float((obj & p).sum() / obj.sum())
        got = ex.call(student, (p, c), case)
        pixels = (c >= 0.5) & p.any(-1)
        mistakes = [
            (
                float(pixels.sum() / max((c >= 0.5).sum(), 1)),
                "count R, G and B as separate components, not pixels.",
            ),
            (
                float(((c > 0)[..., None] & p).sum() / max(3 * (c > 0).sum(), 1)),
                "an object pixel is one at least half covered (coverage >= 0.5), not any coverage.",
            ),
            (float((obj & p).sum() / max(p.sum(), 1)), "divide by the object's components, not the mask's."),
        ]
        ex.compare(got, expected, case, "the share", mistakes=mistakes, rtol=1e-9)
    _correct("object_share counts the object's components inside the body mask.")


def touching_samples(student) -> None:
    """Check exercise 7.2: ``touching_samples(arm_coverage, object_coverage)`` -> (N,) bool."""
    from scipy import ndimage

    ex = _Exercise("7.2")
    arm = np.zeros((3, 5, 5), np.float32)
    arm[:, 2, 2] = 0.3
    obj = np.zeros((3, 5, 5), np.float32)
    obj[0, 2, 3] = 1.0  # beside the arm
    obj[1, 3, 3] = 1.0  # diagonal: not a 4-neighbour
    obj[2, 0, 0] = 1.0  # far away
    rng = np.random.default_rng(72)
    big_arm = (rng.uniform(size=(8, 9, 9)) < 0.1).astype(np.float32)
    big_obj = (rng.uniform(size=(8, 9, 9)) < 0.05).astype(np.float32)
    four = ndimage.generate_binary_structure(2, 1)[None]
    for case, a, o in (
        ("an object beside, diagonal to and far from one arm pixel", arm, obj),
        ("random arms and objects", big_arm, big_obj),
    ):
        expected = ((o > 0) & ndimage.binary_dilation(a > 0, four)).any((1, 2))
        got = ex.call(student, (a, o), case)
        eight = ((o > 0) & ndimage.binary_dilation(a > 0, np.ones((1, 3, 3), bool))).any((1, 2))
        overlap = ((o > 0) & (a > 0)).any((1, 2))
        mistakes = [
            (eight, "diagonal pixels are not 4-neighbours: grow the arm up, down, left and right only."),
            (overlap, "an object beside the arm touches it too: grow the arm by one pixel first."),
        ]
        ex.compare(got, expected, case, "the touching samples", mistakes=mistakes, dtype="bool")
    _correct("touching_samples finds the samples where the object touches the arm.")


# --- lesson 08: how much babbling ----------------------------------------------------------------------


def _knn_var_at(train_motor, images, query, k, ranges, scale=1 / 255, ddof=1, axis=1):
    """Brute-force kNN variance at other postures, each joint mapped by ``ranges`` (for the mistakes)."""
    lo, hi = np.asarray(ranges, np.float64).T

    def norm(m):
        return 2 * (np.asarray(m, np.float64) - lo) / (hi - lo) - 1

    dist = np.linalg.norm(norm(query)[:, None] - norm(train_motor)[None], axis=-1)
    idx = np.argsort(dist, axis=1, kind="stable")[:, :k]
    return (images[idx].astype(np.float64) * scale).var(axis=axis, ddof=ddof)


def _knn_mask_cases():
    """(description, train_motor, train_images, query_motor, k, ranges, threshold) for exercise 8.1."""
    imgs_a = np.array(
        [
            [[[10, 20, 30], [200, 0, 50]]],
            [[[10, 20, 30], [100, 0, 50]]],
            [[[0, 0, 0], [255, 255, 7]]],
            [[[90, 60, 30], [0, 0, 7]]],
        ],
        np.uint8,
    )
    case_a = (
        "4 training postures 0, 0.1, 0.5, 1 rad (range [0, 1]) with 1 x 2 images, queries 0.04 and 0.9 "
        "rad, k=2, threshold 0 (body only where both neighbours' images agree exactly)",
        np.array([[0.0], [0.1], [0.5], [1.0]]),
        imgs_a,
        np.array([[0.04], [0.9]]),
        2,
        [(0.0, 1.0)],
        0.0,
    )
    rng = np.random.default_rng(81)
    base = rng.integers(0, 50, (2, 2, 3))
    d_b = np.array([[[0, 10, 40], [200, 0, 10]], [[40, 40, 0], [10, 200, 0]]])
    d_c = np.array([[[10, 0, 0], [0, 40, 200]], [[0, 10, 40], [200, 0, 10]]])
    imgs_b = np.stack([base, base + d_b, base + d_c, rng.integers(0, 256, (2, 2, 3))]).astype(np.uint8)
    case_b = (
        "4 training postures (0, 0.25), (0.4, 0.25), (0, 0.35), (-1.5, 0.05) rad of joints with ranges "
        "[-2, 2] and [0, 0.5] rad, 2 x 2 images, queries (0, 0.27) and (0.35, 0.32) rad, k=2, threshold 0.01",
        np.array([[0.0, 0.25], [0.4, 0.25], [0.0, 0.35], [-1.5, 0.05]]),
        imgs_b,
        np.array([[0.0, 0.27], [0.35, 0.32]]),
        2,
        [(-2.0, 2.0), (0.0, 0.5)],
        0.01,
    )
    from bodyimage_lite.config import ARM
    from bodyimage_lite.variance import knn_conditional_variance

    lo, hi = np.transpose(ARM.joint_ranges)
    motor, query = rng.uniform(lo, hi, (40, 4)), rng.uniform(lo, hi, (7, 4))
    imgs_c = rng.integers(0, 256, (40, 4, 5, 3)).astype(np.uint8)
    var = np.unique(knn_conditional_variance(motor, imgs_c, 5, ranges=ARM.joint_ranges, at=query))
    mid = len(var) // 2
    gap = int(np.argmax(np.diff(var[mid - 20 : mid + 20]))) + mid - 20  # a T far from every variance
    case_c = (
        "a random case (40 training postures of Pepper's arm, 4 x 5 images, 7 queries, k=5, "
        f"threshold {_fmt((var[gap] + var[gap + 1]) / 2)})",
        motor,
        imgs_c,
        query,
        5,
        list(ARM.joint_ranges),
        float((var[gap] + var[gap + 1]) / 2),
    )
    return [case_a, case_b, case_c]


def knn_body_mask(student) -> None:
    """Check exercise 8.1: ``knn_body_mask(train_motor, train_images, query_motor, k, ranges, threshold)``.

    -> (Q, h, w, 3) bool: each joint mapped to [-1, 1] by its range, the k nearest training postures
    of each query, the sample variance (ddof=1) of their images in [0, 1] units, body where <= T.
    Reference: ``variance.knn_conditional_variance(..., at=query_motor, ranges=ranges) <= threshold``.
    """
    from bodyimage_lite.variance import knn_conditional_variance

    ex = _Exercise("8.1")
    ranges_hint = (
        "map each joint to [-1, 1] by its range first, 2 * (m - lo) / (hi - lo) - 1, the training and "
        "the query postures alike; then take the k nearest."
    )
    for case, motor, imgs, query, k, ranges, t in _knn_mask_cases():
        got = ex.call(student, (motor, imgs, query, k, ranges, t), case)
        var = knn_conditional_variance(motor, imgs, k, ranges=ranges, at=query)
        expected = var <= t
        var64 = _knn_var_at(motor, imgs, query, k, ranges)
        data_range = list(zip(motor.min(0), motor.max(0)))
        d = motor.shape[1]
        mistakes = [
            (
                _knn_var_at(motor, imgs, query, k, ranges, scale=1.0) <= t,
                "the images are uint8 (0-255): scale them to [0, 1] (divide by 255) before taking the "
                "variance, so that it is in the threshold's units.",
            ),
            (
                var64 * (k - 1) / k <= t,
                "that is the population variance (ddof=0); use the sample variance, ddof=1, as in lesson 01.",
            ),
            (_knn_var_at(motor, imgs, query, k, [(-1.0, 1.0)] * d) <= t, ranges_hint),
            (_knn_var_at(motor, imgs, query, k, data_range) <= t, ranges_hint),
            (var64 < t, "use <=: a component whose variance equals the threshold is body."),
            (var64 > t, "the comparison is reversed: the body is where the variance is LOW, <= threshold."),
            (
                _knn_var_at(motor, imgs, query, k, ranges, axis=0) <= t if len(query) == k else None,
                "take the variance over the k neighbours: axis 1 of the (Q, k, h, w, 3) neighbour images.",
            ),
        ]
        q, h, w, c = expected.shape
        shape_hints = {
            (q, h, w): "keep the last axis: R, G and B are separate components, (Q, h, w, 3).",
            imgs.shape: "one mask per query posture, from its k nearest training postures: (Q, h, w, 3).",
            (k, h, w, c): "take the variance over the k neighbours: axis 1 of the (Q, k, h, w, 3) neighbour "
            "images.",
        }
        ex.compare(
            got,
            expected,
            case,
            "the body mask",
            mistakes=mistakes,
            dtype="bool",
            shape_hints=shape_hints,
            dtype_hint="compare the variance with the threshold: that gives bools.",
        )
    _correct(
        "knn_body_mask finds each new posture's k nearest training postures and calls body the components "
        "whose variance over their images is at most T."
    )


def _reach_cases():
    """(description, n, match, target) for exercise 8.2; hand-checkable first, then a random curve."""
    n4 = np.array([1000, 2000, 4000, 8000])
    up = np.array([0.2, 0.4, 0.6, 0.8])
    rng = np.random.default_rng(82)
    n_r = 2 ** np.arange(7, 14)
    m_r = np.sort(rng.uniform(0.05, 0.9, len(n_r)))
    m_r[0] = np.nan
    return [
        ("n = 1000, 2000, 4000, 8000 with mask matches 0.2, 0.4, 0.6, 0.8 and target 0.5", n4, up, 0.5),
        ("the same curve, target 0.4 (reached exactly at 2000)", n4, up, 0.4),
        ("the same curve, target 0.9 (never reached)", n4, up, 0.9),
        ("the same curve, target 0.1 (already reached at 1000)", n4, up, 0.1),
        (
            "n = 1000, 2000, 4000, 8000 with mask matches 0.2, 0.6, 0.5, 0.8 (not monotone) and target 0.55",
            n4,
            np.array([0.2, 0.6, 0.5, 0.8]),
            0.55,
        ),
        (
            "n = 1000, 2000, 4000 with mask matches NaN (no body mode), 0.8, 0.9 and target 0.4",
            n4[:3],
            np.array([np.nan, 0.8, 0.9]),
            0.4,
        ),
        (
            f"a random curve over n = 128 ... 8192 (NaN first), target {_fmt(float(np.nanmean(m_r)))}",
            n_r,
            m_r,
            float(np.nanmean(m_r)),
        ),
    ]


def samples_to_reach(student) -> None:
    """Check exercise 8.2: ``samples_to_reach(n, match, target)`` -> float or None.

    The first point at or above ``target`` (NaN counting as 0), interpolated linearly in log2(n)
    from the point before it; n[0] when the first point reaches it; None when none does.
    Reference: ``babbling.samples_to_reach``.
    """
    from bodyimage_lite.babbling import samples_to_reach as reference

    ex = _Exercise("8.2")
    interpolate = (
        "interpolate between the last point below the target and the first at or above it, linearly "
        "in log2(n) (the plot's x axis): n = 2 ** (log2 n0 + f (log2 n1 - log2 n0))."
    )
    for case, n, match, target in _reach_cases():
        got = ex.call(student, (n, match, target), case)
        expected = reference(n, match, target)
        if expected is None:
            if got is not None:
                ex.fail(
                    f"on {case} it returned {_fmt(got) if np.isscalar(got) else _kind(got)}, but no point "
                    "reaches the target. Hint: return None when the curve never reaches it."
                )
            continue
        if got is None:
            ex.fail(
                f"on {case} it returned None, but the curve reaches the target: expected {_fmt(expected)}."
            )
        m0 = np.nan_to_num(match, nan=0.0)
        i = int(np.flatnonzero(m0 >= target)[0])
        mistakes = []
        if np.isnan(match).any():
            kept = ~np.isnan(match)
            nan_hint = (
                "a run with no body mode (NaN) counts as a mask match of 0, as the plot draws it: "
                "np.nan_to_num(match, nan=0.0)."
            )
            mistakes += [(np.nan, nan_hint), (reference(n[kept], match[kept], target), nan_hint)]
        mistakes += [(float(n[i]), interpolate), (float(n[i - 1]) if i else None, interpolate)]
        if i:
            f = (target - m0[i - 1]) / (m0[i] - m0[i - 1])
            log_hint = (
                "interpolate on a log2 scale (the plot's x axis), not in n: "
                "n = 2 ** (log2 n0 + f (log2 n1 - log2 n0))."
            )
            mistakes.append((n[i - 1] + f * (n[i] - n[i - 1]), log_hint))
        last = np.flatnonzero((m0[1:] >= target) & (m0[:-1] < target))
        if last.size > 1:
            mistakes.append(
                (
                    reference(n[last[-1] :], match[last[-1] :], target),
                    "the fewest samples: the FIRST point at or above the target, not the last crossing.",
                )
            )

        def diagnose(arr, i=i):
            if i == 0:
                return "when the first point already reaches the target, return n[0]."
            return None

        ex.compare(
            got, expected, case, "the number of samples", mistakes=mistakes, rtol=1e-6, diagnose=diagnose
        )
    _correct(
        "samples_to_reach finds where a curve first reaches the target, interpolated on the log2 scale of n."
    )
