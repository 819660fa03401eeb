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


def _brute_force(motor, sensors, k):
    """A student's plain solution: all pairwise distances, the k smallest, ddof=1."""
    dist = np.linalg.norm(motor[:, None, :] - motor[None, :, :], axis=-1)
    nearest = np.argsort(dist, axis=1, kind="stable")[:, :k]
    return sensors[nearest].var(axis=1, ddof=1)


@pytest.mark.parametrize("k", [2, 5, 12])
def test_local_knn_variance_equals_the_estimate_over_all_samples(k):
    rng = np.random.default_rng(0)
    motor = rng.uniform([-1, -1, 0, -1], [1, 0, 1, 1], (600, 4))
    images = rng.integers(0, 256, (600, 4, 5, 3), np.uint8)
    query = np.array([3, 50, 599])
    got = variance.local_knn_variance(_brute_force, motor, images, k, query, pool=40)
    expected = variance.knn_conditional_variance(motor, images, k=k, query=query)
    assert got.shape == (3, 4, 5, 3) and got.dtype == np.float32
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-7)


def test_local_knn_variance_with_ranges_and_a_pool_larger_than_the_data():
    rng = np.random.default_rng(1)
    ranges = [(-1, 1), (-1, 0)]
    motor = rng.uniform(-1, 0, (30, 2))
    sensors = rng.normal(size=(30, 6))
    got = variance.local_knn_variance(_brute_force, motor, sensors, 4, [0, 7], pool=500, ranges=ranges)
    expected = variance.knn_conditional_variance(motor, sensors, k=4, query=[0, 7], ranges=ranges)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError, match="k must be between 2 and pool"):
        variance.local_knn_variance(_brute_force, motor, sensors, 40, [0])


def test_knn_abs_deviation_by_hand_and_against_brute_force():
    # 1-D motor: the 3 nearest of sample 0 (at 0.0) are itself, 0.1 and 0.2; sensor values 0, 1, 5
    motor = np.array([[0.0], [0.1], [0.2], [1.0]])
    sensors = np.array([[0.0], [1.0], [5.0], [9.0]])
    dev = variance.knn_abs_deviation(motor, sensors, k=3, query=[0], ranges=[(0, 1)])
    assert dev.shape == (1, 1) and dev.dtype == np.float32
    assert dev[0, 0] == pytest.approx((1 + 0 + 4) / 3)  # median 1: |0-1|, |1-1|, |5-1|

    rng = np.random.default_rng(1)
    motor, images = rng.uniform(-1, 1, (40, 4)), rng.integers(0, 256, (40, 3, 4, 3), dtype=np.uint8)
    got = variance.knn_abs_deviation(motor, images, k=6, chunk_bytes=1)  # one row per chunk
    _, idx = variance.knn_indices(motor, 6)
    block = images[idx].astype(np.float64) / 255  # (40, 6, 3, 4, 3)
    want = np.abs(block - np.median(block, axis=1, keepdims=True)).mean(1)
    assert got.shape == images.shape and np.allclose(got, want, atol=1e-6)


def test_knn_abs_deviation_is_zero_for_a_fixed_function_of_the_motor_state():
    rng = np.random.default_rng(2)
    motor = rng.uniform(-1, 1, (50, 2))
    body = np.repeat(np.full((50, 1), 0.4), 5, axis=1)  # the same value at every posture
    world = rng.random((50, 5))
    dev = variance.knn_abs_deviation(motor, np.c_[body, world], k=5)
    assert np.allclose(dev[:, :5], 0) and dev[:, 5:].mean() > 0.15


def test_knn_abs_deviation_refuses_mismatched_inputs():
    with pytest.raises(ValueError, match="motor has 3 samples but sensors has 2"):
        variance.knn_abs_deviation(np.zeros((3, 2)), np.zeros((2, 4)), k=2)
