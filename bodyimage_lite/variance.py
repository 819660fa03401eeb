"""Eq. 1 of the paper without a network: the conditional variance Var(s_i | m) of each sensory component.

The paper's working hypothesis (Eq. 1): a component s_i that shows the body is a fixed function of
the motor state m, so Var(s_i | m) -> 0; a component that shows the world changes with the world,
so Var(s_i | m) = epsilon >> 0. Reading the implication backwards ("symmetrising" it) turns a low
conditional variance into a test for "this component is body".

This module gives

- a toy world (:func:`toy_world`): a few "body" components that are a fixed smooth function of
  m, and "world" components that are random (or constant, to show what breaks);
- :func:`knn_conditional_variance`: a model-free estimate of Var(s_i | m) from the k nearest
  neighbours of each sample in (normalised) motor space, for any sensor shape, images included;
- :func:`variance_mask`: the symmetrised implication, Var <= T  =>  body;
- :func:`knn_distance_vs_dimension` and :func:`separability_vs_dimension`: why the estimate
  needs more and more samples as the motor space grows (the curse of dimensionality).

Units: motor states are in radians (or any unit: they are normalised per joint before the
neighbour search); sensory values in whatever unit they come in (the toy world and images
scaled to [0, 1]); variances in that unit squared.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.neighbors import NearestNeighbors

from bodyimage_lite.config import to_unit_range
from bodyimage_lite.masks import body_mask

# The variance of a uniform [0, 1] value: what a "world" component of the toy world has.
UNIFORM_VARIANCE = 1.0 / 12.0


@dataclass
class ToyWorld:
    """Samples of the toy world.

    ``motor`` (N, d) float64 in [-1, 1]; ``sensors`` (N, n_body + n_world) float64 in [0, 1];
    ``is_body`` (n_body + n_world,) bool, True for the body components (the first ``n_body``).
    ``directions`` (n_body, d) and ``phases`` (n_body,) define the body's appearance function.
    """

    motor: np.ndarray
    sensors: np.ndarray
    is_body: np.ndarray
    directions: np.ndarray
    phases: np.ndarray
    frequency: float
    world: str

    def body_appearance(self, motor) -> np.ndarray:
        """The body components for motor states (N, d) or (d,): 0.5 + 0.5 sin(f * u_j . m + phase_j)."""
        m = np.atleast_2d(np.asarray(motor, np.float64))
        return body_function(m, self.directions, self.phases, self.frequency)


def body_function(
    motor: np.ndarray, directions: np.ndarray, phases: np.ndarray, frequency: float
) -> np.ndarray:
    """(N, d) motor states -> (N, n_body) body components in [0, 1], a smooth fixed function of m."""
    return 0.5 + 0.5 * np.sin(frequency * motor @ directions.T + phases)


def toy_world(
    n: int = 2000,
    n_motor: int = 2,
    n_body: int = 3,
    n_world: int = 3,
    world: str = "random",
    body_noise: float = 0.0,
    frequency: float = 3.0,
    seed: int = 0,
) -> ToyWorld:
    """Draw ``n`` samples of a toy sensorimotor world.

    - motor babbling: m uniform in [-1, 1]^``n_motor``;
    - ``n_body`` body components: 0.5 + 0.5 sin(frequency * u_j . m + phase_j), with a fixed random unit
      direction u_j and phase per component, plus optional Gaussian sensor noise ``body_noise``
      (standard deviation, clipped to [0, 1]);
    - ``n_world`` world components: ``world="random"``: uniform in [0, 1], independent of m (variance
      1/12 ~ 0.083 whatever m is); ``world="constant"``: always 0.5 (a plain green wall: zero variance,
      like the body).

    The structure (directions, phases) comes from ``seed``; so do the samples.
    """
    if world not in ("random", "constant"):
        raise ValueError(f"world must be 'random' or 'constant', got {world!r}")
    if n < 1 or n_motor < 1 or n_body < 0 or n_world < 0 or n_body + n_world < 1:
        raise ValueError("toy_world needs n >= 1, n_motor >= 1 and at least one sensory component")
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(n_body, n_motor))
    directions /= np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-12)
    phases = rng.uniform(0, 2 * np.pi, n_body)
    motor = rng.uniform(-1.0, 1.0, (n, n_motor))
    body = body_function(motor, directions, phases, frequency)
    if body_noise > 0:
        body = np.clip(body + rng.normal(0.0, body_noise, body.shape), 0.0, 1.0)
    wld = rng.uniform(0.0, 1.0, (n, n_world)) if world == "random" else np.full((n, n_world), 0.5)
    is_body = np.r_[np.ones(n_body, bool), np.zeros(n_world, bool)]
    return ToyWorld(motor, np.concatenate([body, wld], axis=1), is_body, directions, phases, frequency, world)


def repeated_variance(toy: ToyWorld, motor, n_repeats: int = 1000, seed: int = 0) -> np.ndarray:
    """Var(s_i | m) at one fixed motor state ``motor`` (d,), by revisiting it ``n_repeats`` times.

    The body is drawn again from its function (plus the toy's noise), the world afresh each time,
    exactly as ``toy_world`` does. Returns (n_body + n_world,) float64, the population variance.
    This is Eq. 1 measured directly, possible only in a simulation where m can be revisited at will.
    """
    rng = np.random.default_rng(seed)
    m = np.repeat(np.atleast_2d(np.asarray(motor, np.float64)), n_repeats, axis=0)
    body = toy.body_appearance(m)
    n_world = int((~toy.is_body).sum())
    wld = (
        rng.uniform(0.0, 1.0, (n_repeats, n_world))
        if toy.world == "random"
        else np.full((n_repeats, n_world), 0.5)
    )
    return np.concatenate([body, wld], axis=1).var(axis=0)


def normalise_motor(motor: np.ndarray, ranges=None) -> np.ndarray:
    """Map each motor dimension to [-1, 1]: by ``ranges`` [(lo, hi), ...] when given, else by the data's min/max.

    motor (N, d) -> (N, d) float64. A dimension that never changes maps to 0.
    """
    m = np.asarray(motor, np.float64)
    lo, hi = np.asarray(ranges, np.float64).T if ranges is not None else (m.min(0), m.max(0))
    return to_unit_range(m, lo, hi)


def knn_indices(motor: np.ndarray, k: int, query=None, ranges=None, at=None) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest samples in normalised motor space (each query counts itself as its first).

    motor (N, d); ``query``: indices (Q,) of the samples to look around (default all N); or
    ``at``: other motor states (Q, d), in ``motor``'s unit (e.g. test postures), which needs
    ``ranges`` so that both are normalised alike.
    Returns (distances (Q, k) in normalised units, indices (Q, k) into ``motor``).
    """
    m = normalise_motor(motor, ranges)
    n = len(m)
    if not 2 <= k <= n:
        raise ValueError(f"k must be between 2 and the number of samples ({n}); got {k}")
    if at is not None:
        if ranges is None:
            raise ValueError("looking around other motor states (at=...) needs the joints' ranges")
        q = normalise_motor(np.atleast_2d(at), ranges)
    else:
        q = m if query is None else m[np.asarray(query)]
    nn = NearestNeighbors(n_neighbors=k).fit(m)
    return nn.kneighbors(q)


def knn_conditional_variance(
    motor, sensors, k: int = 10, query=None, ranges=None, chunk_bytes: int = 64 * 2**20, at=None
) -> np.ndarray:
    """Estimate Var(s_i | m) for every sample and component from its k nearest neighbours in motor space.

    The motor states of the k nearest samples (the sample itself included) are taken as "the same
    m"; the variance of each sensory component over them estimates its conditional variance.

    motor: (N, d) motor states (radians, or any unit: each dimension is normalised to [-1, 1], by
        ``ranges`` [(lo, hi), ...] when given, else by the data's min/max).
    sensors: (N, ...) any trailing shape, e.g. (N, n_components) or images (N, h, w, 3); uint8 images
        are scaled to [0, 1] first.
    k: neighbours per sample (2 <= k <= N). Small k: noisy; large k: neighbours too far apart in m,
        and the body's own motion leaks into the variance.
    query: indices (Q,) of the samples to estimate it for (default: all N); or ``at``: motor states
        (Q, d) that are not samples (e.g. a test set's), from their k nearest samples (needs ``ranges``).

    Returns (Q, ...) float32, the sample variance (ddof=1) over the neighbourhood, in the sensors'
    (scaled) unit squared. Vectorised: one neighbour search, then gathers in chunks that keep the
    temporary array under ``chunk_bytes``.
    """
    sensors = np.asarray(sensors)
    scale = 1.0 / 255.0 if sensors.dtype == np.uint8 else 1.0
    if len(sensors) != len(motor):
        raise ValueError(f"motor has {len(motor)} samples but sensors has {len(sensors)}")
    _, idx = knn_indices(motor, k, query, ranges, at)
    flat = sensors.reshape(len(sensors), -1)
    out = np.empty((len(idx), flat.shape[1]), np.float32)
    rows = max(1, int(chunk_bytes // max(k * flat.shape[1] * 4, 1)))
    for start in range(0, len(idx), rows):
        block = flat[idx[start : start + rows]].astype(np.float32) * np.float32(scale)  # (rows, k, C)
        out[start : start + rows] = block.var(axis=1, ddof=1)
    return out.reshape((len(idx),) + sensors.shape[1:])


def variance_mask(variance: np.ndarray, threshold: float) -> np.ndarray:
    """The symmetrised Eq. 1: a component is body where its conditional variance is <= ``threshold``.

    Same shape as ``variance``, bool.
    """
    return body_mask(variance, threshold)  # the paper's rule, on the variance itself


def body_world_variance(variance: np.ndarray, is_body: np.ndarray) -> tuple[float, float]:
    """Mean estimated variance over the body components and over the world components.

    ``variance`` (N, ...) and ``is_body`` of a shape that broadcasts to it (e.g. (n_components,) for
    the toy world, or a (N, h, w, 1) ground-truth mask for images). Returns (body mean, world mean);
    NaN for a side with no component.
    """
    v = np.asarray(variance, np.float64)
    b = np.broadcast_to(np.asarray(is_body, bool), v.shape)
    body = float(v[b].mean()) if b.any() else float("nan")
    world = float(v[~b].mean()) if (~b).any() else float("nan")
    return body, world


def knn_distance_vs_dimension(dims=(1, 2, 4, 8, 16), n: int = 2000, k: int = 10, seed: int = 0) -> dict:
    """How far away the k-th nearest neighbour is, for ``n`` uniform motor states in [-1, 1]^d.

    Returns {"dims": (D,) int, "mean_kth_distance": (D,) float, "diameter": (D,) float} where the
    distance is in normalised units and "diameter" is the cube's diagonal 2 sqrt(d) for scale.
    With n fixed, the neighbourhood that stands in for "the same m" grows like n^(-1/d).
    """
    rng = np.random.default_rng(seed)
    out = []
    for d in dims:
        m = rng.uniform(-1, 1, (n, d))
        dist, _ = knn_indices(m, k, ranges=[(-1, 1)] * d)
        out.append(dist[:, -1].mean())
    dims = np.asarray(dims, int)
    return {"dims": dims, "mean_kth_distance": np.asarray(out), "diameter": 2 * np.sqrt(dims)}


def separability_vs_dimension(
    dims=(1, 2, 4, 8, 16), n: int = 2000, k: int = 10, n_body: int = 5, n_world: int = 5, seed: int = 0
) -> dict:
    """The kNN estimate of Eq. 1 on the toy world, as the motor space grows and n stays fixed.

    For each dimension d: a toy world whose body components depend on all d joints, ``n`` samples,
    kNN variance with ``k`` neighbours. Returns {"dims", "body_variance", "world_variance", "ratio"}
    ((D,) arrays; ratio = body / world). The ratio starts near 0 (the body stands out) and climbs
    towards the world's level (no separation) as the neighbours drift apart in m.
    """
    body, world = [], []
    for d in dims:
        toy = toy_world(n, n_motor=int(d), n_body=n_body, n_world=n_world, seed=seed)
        v = knn_conditional_variance(toy.motor, toy.sensors, k, ranges=[(-1, 1)] * int(d))
        b, w = body_world_variance(v, toy.is_body)
        body.append(b)
        world.append(w)
    body, world = np.asarray(body), np.asarray(world)
    return {
        "dims": np.asarray(dims, int),
        "body_variance": body,
        "world_variance": world,
        "ratio": body / world,
    }


def local_knn_variance(knn_variance, motor, sensors, k: int, query, pool: int = 200, ranges=None):
    """Run a kNN conditional-variance function (``knn_variance(motor, sensors, k) -> (N, S)``, e.g. a
    student's) at the samples ``query`` only, each over the whole data set.

    For each query sample its ``pool`` nearest samples in normalised motor space (itself first) are
    found with :func:`bodyimage_lite.variance.knn_indices`; ``knn_variance`` is run on them alone and
    its first row kept. The query's k nearest neighbours among all N are among its ``pool`` nearest,
    so that row is the estimate over all N samples (for k <= pool), at the cost of a pool-sized problem.

    motor (N, d) in radians (normalised to [-1, 1] by ``ranges`` [(lo, hi), ...], else by the data's
    min/max, as ``variance.knn_conditional_variance`` does); sensors (N, ...) float, or uint8 images
    scaled to [0, 1]; query (Q,) indices. Returns (Q, ...) float32, in the sensors' unit squared.
    """
    sensors = np.asarray(sensors)
    scale = np.float32(1 / 255 if sensors.dtype == np.uint8 else 1)
    pool = min(int(pool), len(sensors))
    if not 2 <= k <= pool:
        raise ValueError(f"k must be between 2 and pool ({pool}); got {k}")
    _, nearest = knn_indices(motor, pool, query, ranges)
    unit = normalise_motor(motor, ranges)
    rows = []
    for idx in nearest:
        block = sensors[idx].reshape(len(idx), -1).astype(np.float32) * scale
        rows.append(np.asarray(knn_variance(unit[idx], block, k), np.float32)[0])
    return np.stack(rows).reshape((len(nearest),) + sensors.shape[1:])


def knn_abs_deviation(motor, sensors, k: int, query=None, ranges=None, chunk_bytes: int = 64 * 2**20):
    """Lesson 01's kNN estimate in e_hat's units: the mean absolute deviation from the median over the
    k nearest samples in motor space (each sample its own first neighbour).

    An L1-trained e_hat tends to a conditional median absolute deviation, not a variance
    (docs/losses.md); this is the kNN counterpart, in the sensors' unit (uint8 images scaled to
    [0, 1]) like e_hat. motor (N, d) rad (normalised by ``ranges`` [(lo, hi), ...], else the data's
    min/max, as in :func:`bodyimage_lite.variance.knn_indices`); sensors (N, ...); query (Q,) indices
    (default all). Returns (Q, ...) float32.
    """
    sensors = np.asarray(sensors)
    if len(sensors) != len(motor):
        raise ValueError(f"motor has {len(motor)} samples but sensors has {len(sensors)}")
    scale = np.float32(1 / 255 if sensors.dtype == np.uint8 else 1)
    _, idx = knn_indices(motor, k, query, ranges)
    flat = sensors.reshape(len(sensors), -1)
    out = np.empty((len(idx), flat.shape[1]), np.float32)
    rows = max(1, int(chunk_bytes // max(k * flat.shape[1] * 4, 1)))
    for start in range(0, len(idx), rows):
        block = flat[idx[start : start + rows]].astype(np.float32) * scale  # (rows, k, C)
        out[start : start + rows] = np.abs(block - np.median(block, axis=1, keepdims=True)).mean(1)
    return out.reshape((len(idx),) + sensors.shape[1:])
