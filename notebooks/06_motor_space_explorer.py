# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Lesson 6 — Exploring the motor space: the network as a generative model
#
# Laflaquière & Hafner (2019), *Self-supervised body image acquisition using a deep neural network for
# sensorimotor prediction*, Sec. IV (last part) and Fig. 7; the scene of Sec. III-A.
#
# **Objectives.** After this lesson you can
# 1. drive the network with four joint sliders and read its four outputs (image, error, mask, masked image);
# 2. say why the explorer refuses postures outside the babbling ranges;
# 3. sweep one joint over its range (the paper's Fig. 7) and write the sweep yourself;
# 4. score a sweep against the **true** render of the simulator, posture by posture, and find where the body image
#    is worst.
#
# **Time:** about 21 minutes for a first reading, timed section by section ([how](../docs/teaching.md#how-the-lessons-were-timed)): 2 coding exercises, 3 Think! questions.
#
# **Prerequisites.** Lesson 2 (how a 240x320 render becomes a 60x80 sample and its ground-truth mask), lesson 4 (T)
# and lesson 5 (mask match).

# %% [markdown]
# ## 0. Setup
#
# *About 1 min; about 2 of 21 min by the end of this section.*
# The model and its T, and the simulated scene (Pepper before the green wall, Sec. III-A) to render true images.

# %%
# %matplotlib inline
# With BODYIMAGE_FAST=1 the data sets are small and each sweep scored against the truth has 5 postures instead of 15.
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import analysis, checks, figures, inference, lesson_setup, masks, metrics
from bodyimage_lite.config import ARM
from bodyimage_lite.explorer import MotorExplorer
from bodyimage_lite.formatting import percent
from bodyimage_lite.scene import PepperScene

lesson_setup.use_projector_style()  # 120 dpi, 12 pt: figures for a projector (figures/lesson.mplstyle)
train_ds, test_ds = lesson_setup.lesson_data()
net, T, source = lesson_setup.lesson_model(train_ds)
scene = PepperScene()
N_STEPS = 5 if lesson_setup.is_fast() else 15  # postures per joint when scoring against the render

# %% [markdown]
# ## 1. The explorer (Sec. IV: "a (deterministic) conditional generative model")
#
# *About 4 min; about 6 of 21 min by the end of this section.*
# Give the network any posture m and it answers with an image ŝ and an error ê, hence a mask ê ≤ T. Move the sliders
# (radians, each joint within its babbling range). Panels: ŝ, ê, the mask and the masked prediction; the last slider
# moves T itself.

# %% tags=["nbval-ignore-output"]
explorer = MotorExplorer(net, T)
explorer.widget()

# %% [markdown]
# Without a running kernel the sliders do nothing, so here is what the explorer shows for three postures: the
# reference (the middle of every range), the shoulder pitched down, and the elbow bent with the forearm turned.

# %%
postures = [ARM.denormalise(np.zeros(4)), [0.5, -0.5, 0.5, 0.0], [0.0, -0.2, 0.9, -0.5]]
fig = figures.explorer_figure(explorer.snapshot(postures), ["reference", "shoulder pitched", "elbow bent"])

# %% [markdown]
# The same explorer from code: set a joint, read the caption.

# %%
explorer.set_joint("RShoulderPitch", 0.5)
print(explorer.caption())

# %% [markdown]
# The network only saw postures inside the babbling ranges; the explorer refuses others, naming the joint and the
# range:

# %% tags=["nbval-check-output"]
try:
    explorer.set_joint("RElbowRoll", 1.5)
except ValueError as err:
    print("refused:", err)

# %% [markdown]
# > **Think! 6.1** Suppose the explorer let you through: a posture far from every training posture (say the elbow at
# > 1.5 rad). What would the four panels show, and could you trust the mask there?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-61).

# %% [markdown]
# ## 2. The paper's Fig. 7
#
# *About 5 min; about 11 of 21 min by the end of this section.*
# From the reference posture $[0, 0, 0, 0]$ (normalised), each joint in turn crossed from −1 to 1, the others held;
# two rows a joint: ŝ and the masked ŝ.

# %%
fig = figures.legible(figures.sweep_figure(inference.joint_sweeps(net, n_steps=9), T))

# %% [markdown]
# The paper: "the arm appearance and the associated low prediction error mask stay consistent throughout the motor
# space". That is a judgement by eye. To *measure* it, we need the sweep's postures and the true image of each.

# %% [markdown]
# ### Exercise 6.1: a sweep
# Write `sweep_postures(base, joint, n_steps)`: `n_steps` postures, the base posture with one joint (column `joint`)
# going linearly over its whole range `ARM.joint_ranges[joint]`, both ends included, the other joints held.

# %% tags=["solution"]
# Exercise 6.1: sweep one joint over its range
import numpy as np

from bodyimage_lite.config import ARM


def sweep_postures(base, joint, n_steps):
    """base (4,) radians, joint index 0-3 -> (n_steps, 4): the base posture with that joint swept
    linearly over its whole sampling range (both ends included), the other joints held.
    The ranges are bodyimage_lite.config.ARM.joint_ranges.
    """
    lo, hi = ARM.joint_ranges[joint]
    motors = np.tile(np.asarray(base, float), (n_steps, 1))
    motors[:, joint] = np.linspace(lo, hi, n_steps)
    return motors


# %% tags=["nbval-check-output"]
checks.sweep_postures(sweep_postures)

# %% [markdown]
# ## 3. A sweep against the truth
#
# *About 10 min; about 20 of 21 min by the end of this section.*
# The simulator knows the true image of every posture (Sec. III-A). For one posture of your sweep, step by step: render
# it (240x320 and the body's segmentation), make the 60x80 ground truth as the data set does (`masks.segment_true_mask`,
# lesson 2's rule: a pixel is body when at least half of it is covered), predict, and score with Eq. 5.

# %%
base = ARM.denormalise(np.zeros(4))  # the reference posture, in radians
motor = sweep_postures(base, 0, N_STEPS)[1]  # RShoulderPitch, one step from the low end
render, body = scene.render(motor)  # (240, 320, 3) uint8, (240, 320) bool
true_one = masks.segment_true_mask(body, (60, 80))  # (60, 80) bool, the data set's ground truth
s_one, e_one = inference.predict(net, motor[None])
pred_one = masks.body_mask(e_one, T)  # (1, 60, 80, 3) bool, the paper's mask
iou_one = metrics.mask_match(pred_one, true_one[None])[0]
print(f"posture [{', '.join(f'{a:+.2f}' for a in motor)}] rad:")
print(
    f"the true arm covers {percent(true_one.mean())} of the image, the predicted {percent(pred_one.mean())}; IoU {percent(iou_one)}"
)

# %% [markdown]
# `analysis.sweep_against_truth` does exactly this for every posture. Each joint's sweep, scored:

# %%
truth = {
    name: analysis.sweep_against_truth(net, T, scene, sweep_postures(base, j, N_STEPS))
    for j, name in enumerate(ARM.joint_names)
}
assert np.isclose(truth["RShoulderPitch"]["iou"][1], iou_one)  # the same as step by step
fig = figures.sweep_truth_figure(truth)

# %% [markdown]
# Top: the mask match of each posture (1 where no arm is in view and none is predicted). Bottom: how much of the
# image is body, in the render and in the network's mask. Where the two curves agree, the network has learnt *how
# much* of its arm it sees; the IoU says whether it is in the right place.
#
# > **Think! 6.2** Which joint's sweep is the hardest for the network, and why there? (Look at where along the sweep the
# > IoU drops, and at the body fraction there.)
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-62).

# %% [markdown]
# ### Exercise 6.2: the worst posture
# Write `worst_posture(motors, ious)`: the index and the motor row of the posture with the lowest IoU.

# %% tags=["solution"]
# Exercise 6.2: the posture with the lowest IoU
import numpy as np


def worst_posture(motors, ious):
    """motors (n, 4), ious (n,) -> (index, motor row) of the posture with the lowest IoU."""
    index = int(np.argmin(ious))
    return index, motors[index]


# %% tags=["nbval-check-output"]
checks.worst_posture(worst_posture)

# %% [markdown]
# Over all four sweeps, the worst posture, its true render beside the prediction:

# %%
motors = np.concatenate([r["motor"] for r in truth.values()])
ious = np.concatenate([r["iou"] for r in truth.values()])
i, m = worst_posture(motors, ious)
joint = ARM.joint_names[i // N_STEPS]
k = i % N_STEPS
r = truth[joint]
render, _ = scene.render(m)
angles = ", ".join(f"{a:+.2f}" for a in m)
title = f"worst: {joint} sweep, step {k + 1} of {N_STEPS}, [{angles}] rad, IoU {percent(ious[i], 0)}"
fig = figures.posture_truth_figure(
    render, r["true_mask"][k], r["s_hat"][k], r["pred_mask"][k], title, zoom=True
)
print(f"true body {percent(r['true_fraction'][k])} of the image, predicted {percent(r['pred_fraction'][k])}")

# %% [markdown]
# > **Think! 6.3** Fig. 7 looked consistent "throughout the motor space". Does the scored sweep agree? Which postures
# > would you add to the paper's figure to show its weak spots?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-63).

# %% [markdown]
# ## Summary
#
# *About 1 min; about 21 min in all.*
# - The network is a deterministic conditional generative model: any posture in range gives an image, an error and
#   a mask (Sec. IV, Fig. 7); the explorer refuses postures outside the babbling ranges, naming joint and range.
# - A sweep holds all joints but one; `sweep_postures` crosses that one over its whole range.
# - The simulator gives the truth for any posture: rendering each posture of a sweep and scoring the mask (Eq. 5)
#   turns Fig. 7's judgement by eye into a measurement, and finds the worst posture.
