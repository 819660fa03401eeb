"""The house style of a share, worked by hand: "89.3 %", "89.3 ± 16.3 %" (bodyimage_lite.formatting)."""

from __future__ import annotations

import numpy as np
import pytest

from bodyimage_lite.formatting import mean_std, percent


def test_percent_is_the_share_times_100_with_a_space_before_the_sign():
    assert percent(0.893) == "89.3 %"
    assert percent(1) == "100.0 %"
    assert percent(0) == "0.0 %"
    assert percent(0.0079, 2) == "0.79 %"  # decomposition's table: two decimals
    assert percent(0.12, 0) == "12 %"
    assert percent(-0.015) == "-1.5 %"


def test_percent_rounds_as_pythons_percent_format():
    # The numbers a table printed with {x:.1%} stay the same digits: only the space is new.
    for x in np.random.default_rng(0).uniform(0, 1, 2000):
        for d in (0, 1, 2):
            assert percent(x, d) == f"{x:.{d}%}".replace("%", " %")
    assert percent(np.float32(0.8934)) == f"{np.float32(0.8934):.1%}".replace("%", " %")


def test_mean_std_from_two_numbers_or_a_summary():
    assert mean_std(0.893, 0.163) == "89.3 ± 16.3 %"
    assert mean_std({"mean": 0.893, "std": 0.163, "n": 2000}) == "89.3 ± 16.3 %"
    assert mean_std(0.7125, 0.031, digits=2) == "71.25 ± 3.10 %"


def test_mean_std_of_a_difference_in_percentage_points():
    assert mean_std(0.0125, 0.004, digits=2, signed=True, unit="") == "+1.25 ± 0.40"
    assert mean_std(-0.0125, 0.004, digits=2, signed=True, unit="") == "-1.25 ± 0.40"


def test_bad_input_says_what_was_expected():
    with pytest.raises(TypeError, match="fraction"):
        percent("89 %")
    with pytest.raises(TypeError, match="std"):
        mean_std(0.5)
    with pytest.raises(TypeError, match="not both"):
        mean_std({"mean": 0.5, "std": 0.1}, 0.1)
    with pytest.raises(ValueError, match="digits"):
        percent(0.5, -1)
    with pytest.raises(ValueError, match="digits"):
        percent(0.5, 1.5)
