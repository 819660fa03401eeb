"""Eq. 1 without a network: the kNN estimate of Var(s_i | m) finds the body, and what breaks it."""

import numpy as np
import pytest

from bodyimage_lite import variance


def test_toy_world_body_components_have_lower_knn_variance():
    toy = variance.toy_world(n=2000, n_motor=2, n_body=3, n_world=3, seed=0)
    v = variance.knn_conditional_variance(toy.motor, toy.sensors, k=10)
    assert v.shape == toy.sensors.shape
    per_component = v.mean(0)
    # Every body component is far below every world component.
    assert per_component[toy.is_body].max() < 0.1 * per_component[~toy.is_body].min()
    body, world = variance.body_world_variance(v, toy.is_body)
    assert world == pytest.approx(variance.UNIFORM_VARIANCE, rel=0.1)  # uniform [0, 1]: 1/12
    assert body < 0.01


def test_repeated_variance_is_eq1_exactly():
    toy = variance.toy_world(n=10, seed=3)
    v = variance.repeated_variance(toy, [0.3, -0.2], n_repeats=2000, seed=0)
    assert np.all(v[toy.is_body] < 1e-20)  # zero up to rounding
    assert np.allclose(v[~toy.is_body], 1 / 12, rtol=0.1)


def test_constant_background_has_zero_variance_and_no_separation():
    flat = variance.toy_world(n=1000, world="constant", seed=0)
    v = variance.knn_conditional_variance(flat.motor, flat.sensors, k=10)
    assert np.all(v[:, ~flat.is_body] == 0)
    body, world = variance.body_world_variance(v, flat.is_body)
    assert world == 0 and body > world  # the world looks *more* predictable than the body
    # The symmetrised rule calls every world component body, at any threshold that keeps any body.
    assert variance.variance_mask(v, body)[:, ~flat.is_body].all()


def test_constant_images_give_zero_variance_maps():
    rng = np.random.default_rng(0)
    motor = rng.uniform(-1, 1, (50, 4))
    images = np.full((50, 6, 8, 3), 77, np.uint8)
    v = variance.knn_conditional_variance(motor, images, k=5, query=[0, 3, 7])
    assert v.shape == (3, 6, 8, 3) and v.dtype == np.float32
    assert np.all(v == 0)


def test_knn_variance_matches_a_direct_computation_and_chunking():
    rng = np.random.default_rng(1)
    motor = rng.uniform(size=(40, 3))
    images = rng.integers(0, 256, (40, 4, 5, 3), dtype=np.uint8)
    v = variance.knn_conditional_variance(motor, images, k=4, chunk_bytes=1)  # one row a chunk
    _, idx = variance.knn_indices(motor, 4)
    expected = (images[idx] / 255.0).var(axis=1, ddof=1)
    assert np.allclose(v, expected, atol=1e-6)
    assert np.all(idx[:, 0] == np.arange(40))  # each sample is its own first neighbour


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="k must be"):
        variance.knn_conditional_variance(np.zeros((5, 2)), np.zeros((5, 3)), k=6)
    with pytest.raises(ValueError, match="samples"):
        variance.knn_conditional_variance(np.zeros((5, 2)), np.zeros((4, 3)), k=2)
    with pytest.raises(ValueError, match="world"):
        variance.toy_world(world="noisy")


def test_separation_fades_as_the_motor_dimension_grows():
    dist = variance.knn_distance_vs_dimension(dims=(1, 2, 4, 8), n=1000, k=10)
    assert np.all(np.diff(dist["mean_kth_distance"]) > 0)
    sep = variance.separability_vs_dimension(dims=(1, 2, 4, 8), n=1000, k=10)
    assert np.all(np.diff(sep["ratio"]) > 0)
    assert sep["ratio"][0] < 0.01 and sep["ratio"][-1] > 0.5
