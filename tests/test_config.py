import numpy as np
import pytest

from bodyimage_lite.config import ARM, PROFILES, profile


def test_joint_order_and_ranges_are_the_papers():
    assert ARM.joint_names == ("RShoulderPitch", "RShoulderRoll", "RElbowRoll", "RElbowYaw")
    assert ARM.joint_ranges == ((-1, 1), (-1, 0), (0, 1), (-1, 1))


def test_sampling_stays_in_range_and_normalises_to_unit_box(rng):
    m = ARM.sample(rng, 5000)
    assert (m >= ARM.low).all() and (m <= ARM.high).all()
    u = ARM.normalise(m)
    assert u.min() >= -1 and u.max() <= 1 and u.min() < -0.99 and u.max() > 0.99
    np.testing.assert_allclose(ARM.denormalise(u), m, atol=1e-6)
    np.testing.assert_allclose(ARM.normalise(ARM.low), -1)
    np.testing.assert_allclose(ARM.normalise(ARM.high), 1)


@pytest.mark.parametrize(
    "motor, words",
    [
        ([0.0, 0.0, 0.0], "needs 4 joint angles"),
        ([0.0, -0.5, 0.5, 0.0, 1.0], "needs 4 joint angles"),
        ([np.nan, -0.5, 0.5, 0.0], "RShoulderPitch is NaN"),
        ([0.0, 0.5, 0.5, 0.0], r"RShoulderRoll = 0.5 rad is outside its sampling range \[-1, 0\]"),
        ([0.0, -0.5, 1.5, 0.0], r"RElbowRoll = 1.5 rad is outside its sampling range \[0, 1\]"),
        ([0.0, -0.5, 0.5, -2.0], r"RElbowYaw = -2 rad is outside"),
    ],
)
def test_bad_motor_states_name_the_joint_and_range(motor, words):
    with pytest.raises(ValueError, match=words):
        ARM.check_motor(motor)


def test_profiles_and_overrides():
    assert PROFILES["paper"].iterations == 50_000 and PROFILES["paper"].batch_size == 100
    assert PROFILES["paper"].lr_start == 1e-3 and PROFILES["paper"].lr_end == 1e-5
    assert profile("quick", batch_size=7).batch_size == 7
    # the experiments' base: the paper's network for 352 k images, whatever the quick profile becomes
    base = PROFILES["quick32"]
    assert (base.filters, base.iterations * base.batch_size, base.lr_start) == (32, 352_000, 2e-3)
    with pytest.raises(ValueError, match="unknown profile"):
        profile("fast")
    with pytest.raises(ValueError, match="unknown training setting"):
        profile("quick", batchsize=3)
