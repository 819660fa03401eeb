"""The exercises: each one's number, its check's name, what the student writes, and its stub."""

from __future__ import annotations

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
    the object's components (pixels at least half covered, x 3 channels) that pred_mask calls body,
    counted over all N samples together (one division, not a mean of per-sample shares)."""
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
