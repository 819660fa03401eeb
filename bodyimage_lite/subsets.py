"""A random n of N: the one way the kit draws samples (postures, errors, figure panels) without replacement."""

from __future__ import annotations

import numpy as np


def random_subset(n_total: int, n: int, rng=0) -> np.ndarray:
    """Indices (min(n, n_total),) int64 of ``n`` of ``n_total`` samples, drawn without replacement,
    in the order drawn (all of them, shuffled, when ``n >= n_total``).

    ``rng``: a seed, or a ``numpy.random.Generator`` to draw from (several draws in a row share one).
    ``rng.choice(n_total, n, replace=False)`` is the draw: the T of every run, its figures and the
    lessons' samples were drawn so, and ``array[random_subset(len(array), n, seed)]`` picks what
    ``rng.choice(array, n, replace=False)`` picks.
    """
    if int(n_total) < 0 or int(n) < 0:
        raise ValueError(f"a random n of N needs n >= 0 and N >= 0; got n = {n}, N = {n_total}")
    gen = np.random.default_rng(rng)  # a Generator passes through unchanged
    return gen.choice(int(n_total), min(int(n), int(n_total)), replace=False)
