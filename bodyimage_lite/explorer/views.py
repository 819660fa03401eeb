"""What the explorer shows, by name: its four views and their titles, the two-joint map's
quantities, and the joints' sweep values. Shared by the logic (:mod:`.core`) and the widgets (:mod:`.ui`)."""

from __future__ import annotations

import numpy as np

from bodyimage_lite.config import ARM, ArmConfig

VIEW_NAMES = ("image", "error", "mask", "masked")
VIEW_TITLES = {
    "image": "predicted image ŝ",
    "error": "predicted error ê (0 to {vmax:g})",
    "mask": "mask ê ≤ T",
    "masked": "masked prediction",
}
MAP_QUANTITIES = ("body fraction", "mask match")

# "worst test sample" ranks only samples where the arm covers at least this share of the image: on
# an almost empty frame a few stray pixels make the mask match 0 %, which teaches nothing.
MIN_ARM_SHARE = 0.02

# Why a score reads "n/a" (the paper's measures are undefined there; metrics.py counts them as 1).
UNDEFINED = {
    "mask_match": "no arm in view and none predicted: the IoU of two empty masks is undefined",
    "appearance_match": "the predicted and the true mask do not overlap: nothing to compare",
}


def _unknown_joint(name, arm: ArmConfig = ARM) -> ValueError:
    return ValueError(f"there is no joint {name!r}; Pepper's babbled joints are {', '.join(arm.joint_names)}")


def joint_index(name: str, arm: ArmConfig = ARM) -> int:
    """The column of joint ``name`` in a motor state of ``arm``'s joints (default: the paper's
    four); ValueError naming the joints if unknown."""
    if name not in arm.joint_names:
        raise _unknown_joint(name, arm)
    return arm.joint_names.index(name)


def sweep_values(joint: str, n_steps: int, arm: ArmConfig = ARM) -> np.ndarray:
    """``n_steps`` angles (rad) over the whole sampling range of ``joint`` (one of ``arm``'s),
    both ends included."""
    lo, hi = arm.joint_ranges[joint_index(joint, arm)]
    if int(n_steps) < 2:
        raise ValueError(f"a sweep needs at least 2 steps; got {n_steps}")
    return np.linspace(lo, hi, int(n_steps))


def parse_angle(text: str, joint: str, arm: ArmConfig = ARM) -> float:
    """An angle a student typed for ``joint``, in rad: a number ("0.5"; "-0,5" too, a comma read as the
    decimal point) inside the joint's sampling range. ValueError saying what is wrong otherwise."""
    lo, hi = arm.joint_ranges[joint_index(joint, arm)]
    cleaned = str(text).strip().replace(",", ".").replace("\u2212", "-")
    try:
        value = float(cleaned)
    except ValueError:
        raise ValueError(
            f"“{str(text).strip()}” is not a number: type an angle in radians, e.g. 0.5"
        ) from None
    if not np.isfinite(value):
        raise ValueError(
            f"“{str(text).strip()}” is not an angle: type a number between {lo:.2f} and {hi:.2f}"
        )
    if not lo <= value <= hi:
        raise ValueError(
            f"{value:g} rad is outside {joint}'s range, {lo:.2f} to {hi:.2f} rad: the arm was not babbled there"
        )
    return value
