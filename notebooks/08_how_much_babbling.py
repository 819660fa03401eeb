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
# # Lesson 8 — How much babbling? Samples, motor dimensions, and what the network shares
#
# The paper's conclusion (Sec. V) names one limit of extending the method to more joints: the number of
# samples, "the only theoretical limitation". Lesson 01 showed why a model-free estimate of Eq. 1 suffers from
# it: the k nearest babbled postures drift apart as the motor space grows. This lesson measures what that
# means for a body mask, for lesson 01's estimate and for the paper's network, at 4 motor dimensions (the arm)
# and at 6 (the arm and the head), and lets you add a run of your own to the measurement.
#
# **Objectives.** After this lesson you can
# 1. say how far apart the nearest babbled postures are for a number of samples and a motor dimension, and
#    what lesson 01's $n^{d/d_{ref}}$ rule predicts;
# 2. compute lesson 01's body mask at postures the robot never babbled (Exercise 8.1);
# 3. read the sample-efficiency curves (network against kNN, 4 against 6 motor dimensions) and compute how
#    many samples reach a given mask match (Exercise 8.2);
# 4. train the network on a few hundred samples yourself and place your run on the curves;
# 5. explain why the network can need fewer samples than the kNN estimate, and what a fixed number of
#    optimiser steps means for a small data set.
#
# **Time:** about 42 minutes for a first reading, timed section by section ([how](../docs/teaching.md#how-the-lessons-were-timed)): 2 coding exercises, 4 Think! questions. Your training run in section 5
# takes about 10 minutes on a 2-core laptop without AMX (30 × 40 images; docs/speed.md) and holds the notebook while
# it runs: read sections 1-4 first, then start it and think about Think! 8.3-8.4 meanwhile (or set
# `MY_ITERATIONS = 1000`: about 3 minutes, a less telling point).
#
# **Prerequisites.** Lessons 01 (Eq. 1, the kNN estimate, $n^{d/d_{ref}}$), 03 (training), 04 (the threshold
# T) and 05 (mask match). The experiment is `bodyimage babbling` (`bodyimage_lite/experiments/sample_efficiency.py`).

# %% [markdown]
# ## 0. Setup
#
# *About 1 min; about 3 of 42 min by the end of this section.*
# The results of the sample-efficiency experiment shipped with the kit (`data/pretrained/babbling/babbling.json`),
# and the lesson's data sets (the arm's 4 joints) at the experiment's image size. The experiment works at
# **30 × 40 images**, a quarter of the paper's pixels (like lesson 03's run): that trains about 3.4 times faster,
# which pays for enough optimiser steps that the small sets are limited by their samples, not by the steps
# (section 4). Its numbers are therefore not lesson 05's at 60 × 80: compare its curves with each other.

# %%
# %matplotlib inline
# With BODYIMAGE_FAST=1 the data sets are small (240 training, 120 test samples) and your training run in
# section 5 takes seconds (the kit's "ci" profile); the shipped results are the same either way.
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from bodyimage_lite import checks, evaluation, figures, lesson_setup, metrics, training, variance
from bodyimage_lite.config import profile
from bodyimage_lite.experiments import sample_efficiency
from bodyimage_lite.formatting import percent
from bodyimage_lite.threshold import ThresholdError

lesson_setup.use_projector_style()  # 120 dpi, 12 pt: figures for a projector (figures/lesson.mplstyle)
results = sample_efficiency.load_results()
size = results.get("size", "60x80")
train_ds, test_ds = lesson_setup.lesson_data(size=None if size == "60x80" else size)
curves = sample_efficiency.curves(results)
k = results["k"]
sizes = sorted({row["n"] for row in results["rows"].values()})
print(
    f"the shipped experiment: {len(results['rows'])} runs at {sorted(curves)} motor dimensions, "
    f"{results['iterations']:,} iterations of 32 each on {size} images, n = {', '.join(f'{n:,}' for n in sizes)}; "
    f"kNN: k = {k}"
)

# %% [markdown]
# ## 1. Lesson 01 recalled: the neighbours drift apart
#
# *About 4 min; about 6 of 42 min by the end of this section.*
#
# The kNN estimate of $\mathrm{Var}(s_i \mid \mathbf m)$ treats the k babbled postures nearest to $\mathbf m$ as
# "the same $\mathbf m$". Pepper babbles uniformly, each joint over its range; mapped to [-1, 1] (as the
# estimate does) that is the toy world's motor space of lesson 01. Here is the distance to the k-th nearest of
# n uniform motor states, for the experiment's n, at 4 and at 6 dimensions:

# %%
dist = {
    d: np.array(
        [
            variance.knn_distance_vs_dimension(dims=(d,), n=n, k=k, seed=0)["mean_kth_distance"][0]
            for n in sizes
        ]
    )
    for d in (4, 6)
}
n_rule = sizes[0] ** (6 / 4)  # lesson 01's rule: n_ref ** (d / d_ref)
at_rule = variance.knn_distance_vs_dimension(dims=(6,), n=round(n_rule), k=k, seed=0)["mean_kth_distance"][0]
fig, ax = plt.subplots(figsize=(6, 3.2), layout="constrained")
for d, colour in zip(dist, ("tab:blue", "tab:orange")):
    ax.plot(sizes, dist[d], "o-", color=colour, label=f"d = {d}")
ax.plot([n_rule], [at_rule], "*", color="tab:orange", ms=14, label=f"d = 6, n = {sizes[0]:,}^1.5")
ax.set_xscale("log", base=2)
ax.set(xlabel="babbled samples n", ylabel=f"distance to the {k}th neighbour", ylim=(0, None))
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1))
plt.show()
print(f"d = 4, n = {sizes[0]:7,d}: {k}th-neighbour distance {dist[4][0]:.2f}")
print(f"d = 6, n = {sizes[0]:7,d}: {k}th-neighbour distance {dist[6][0]:.2f}")
print(f"d = 6, n = {round(n_rule):7,d} (lesson 01's rule): {k}th-neighbour distance {at_rule:.2f}")

# %% [markdown]
# Every doubling of n brings the neighbours closer by a factor $2^{-1/d}$: less at 6 dimensions than at 4. To
# give a 6-D estimate the neighbours that $n$ samples give at 4 dimensions, lesson 01's rule asks for
# $n^{6/4}$ samples (the star, for the experiment's smallest n; compare it with its largest, the last point).
#
# > **Think! 8.1.** Before you look at the experiment (section 3): if the network suffered the same curse as the
# > kNN estimate, how many doublings of n to the right of its 4-D curve would its 6-D curve lie, near the
# > experiment's smallest n? Write your guess down, and what you expect instead.
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-81).

# %% [markdown]
# ## 2. Lesson 01's estimate at postures never babbled
#
# *About 8 min; about 14 of 42 min by the end of this section.*
#
# In lesson 01 each sample looked at its own neighbourhood. To compare the estimate with the network it must
# work where the network works: at a test posture the robot has never babbled. For a new posture, take its k
# nearest babbled postures, the variance of each component over their images, and call body what is at most T.
#
# ### Exercise 8.1: the kNN body mask at new postures
# Map each joint to [-1, 1] by its range (`ranges`, a (lo, hi) pair per joint, in radians), the training and the
# query postures alike, and use Euclidean distances there. The images are uint8: scale them to [0, 1] first
# (T is in those units). Use the sample variance (`ddof=1`), as in lesson 01.

# %% tags=["solution"]
# Exercise 8.1: the kNN body mask at new postures
import numpy as np


def knn_body_mask(train_motor, train_images, query_motor, k, ranges, threshold):
    """train_motor (N, d) rad, train_images (N, h, w, 3) uint8, query_motor (Q, d) rad, k int,
    ranges [(lo, hi)] * d rad, threshold float -> (Q, h, w, 3) bool.

    Each joint mapped to [-1, 1] by its range; for each query posture its k nearest training
    postures (Euclidean distance); the sample variance (ddof=1) of each component of their images,
    scaled to [0, 1]; body where that variance is <= threshold.
    """
    lo, hi = np.asarray(ranges, dtype=float).T
    train = 2 * (train_motor - lo) / (hi - lo) - 1
    query = 2 * (query_motor - lo) / (hi - lo) - 1
    dist = np.linalg.norm(query[:, None, :] - train[None, :, :], axis=-1)  # (Q, N)
    nearest = np.argsort(dist, axis=1)[:, :k]  # (Q, k)
    images = train_images[nearest] / 255.0  # (Q, k, h, w, 3)
    return images.var(axis=1, ddof=1) <= threshold


# %%
checks.knn_body_mask(knn_body_mask)

# %% [markdown]
# Now on Pepper: six test images with the arm in view, and your mask from the first n training samples, for a
# growing n. Which T? The experiment uses the paper's rule (lesson 04) on the estimate itself: a GMM on the
# kNN variances at 100 training postures (`sample_efficiency.knn_scores`, which also scores the mask on the whole test
# set). Where that rule finds no body mode, there is no mask. So that you can see what the estimate holds at
# all, the rows below use instead the T that does best on the true masks of 300 *training* samples
# (`sample_efficiency.knn_scores_truth_t`): the robot has no true masks, so this is a help the network never gets,
# the kNN estimate's best case. The test images are only scored.

# %%
true_all = test_ds.true_mask()
arm_share = true_all.mean((1, 2))
show = np.flatnonzero((arm_share > 0.05) & (arm_share < 0.25))[:6]  # arms that fill 5-25 % of the view
ranges = train_ds.arm.joint_ranges
everything = metrics.mask_match(np.ones(test_ds.images[show].shape, bool), true_all[show]).mean()
print(f"calling every component body scores a mean IoU of {percent(everything)} on these six")
rows = [("test image", test_ds.images[show]), ("true body", true_all[show].astype(np.float32))]
for n in (len(train_ds) // 16, len(train_ds) // 4, len(train_ds)):
    sub = train_ds.subset(n)
    rule = sample_efficiency.knn_scores(sub, test_ds, k)
    said = (
        "no body mode"
        if "failed" in rule
        else f"T = {rule['threshold']:.3f}, mask match {percent(rule['mask_match']['mean'])}"
    )
    helped = sample_efficiency.knn_scores_truth_t(sub, test_ds, k)
    mask = knn_body_mask(sub.motor, sub.images, test_ds.motor[show], k, ranges, helped["threshold"])
    print(
        f"n = {n:5,d}: the paper's rule: {said}; T from training truth {helped['threshold']:.4f}: mask match "
        f"{percent(helped['mask_match']['mean'])} on {len(test_ds)} test samples, "
        f"{percent(metrics.mask_match(mask, true_all[show]).mean())} on the six"
    )
    rows.append((f"kNN mask\nn = {n:,}", mask.astype(np.float32)))
fig = figures.image_grid(rows, cell=(1.6, 1.25))
figures.legible(fig)
plt.show()

# %% [markdown]
# White: R, G and B all called body; a colour: some of them. Read the rows from top to bottom: does the mask
# gather on the arm as n grows? Does it beat calling everything body (the first line printed), and does the
# paper's rule find a body mode? A component is calm only where all k neighbours show the arm in nearly the
# same place, and in 4 dimensions even the nearest of thousands of postures are visibly different postures
# (lesson 01 found the arm a calm region at 8000 samples, but far from zero variance). This is the estimate the
# experiment puts beside the network.

# %% [markdown]
# ## 3. The experiment: the same network on more and more babbling
#
# *About 11 min; about 25 of 42 min by the end of this section.*
#
# `bodyimage babbling` trained the paper's network (profile `quick32`: batches of 32, LR peak 2e-3, 32 filters;
# 30 × 40 images) for **the same number of optimiser steps** on the first n babbled samples of one data set, for
# each n, at 4 motor dimensions (the paper's arm) and at 6 (the arm and the head: `HeadYaw` and `HeadPitch` are
# babbled too, and the camera moves with the head; `docs/scenarios.md`, scenario `head`). Each network is scored on a test set
# of its own dimension (seed 1), with T from its own training states as always. Beside it, the kNN
# estimate of section 2 on the same samples, twice: with T by the paper's rule (dashed), and with T chosen on
# training samples' true masks (dotted, its best case). An x at 0 marks a run that found no body mode.

# %%
display(Markdown(sample_efficiency.babbling_table(results)))
fig = figures.sample_efficiency_figure(curves, results)
plt.show()

# %% [markdown]
# Read the plot before you go on: at the same n, which method gives the better mask, and by how much? How does
# each method's curve move from 4 to 6 dimensions? Compare with your guess of Think! 8.1.
#
# > **Think! 8.2.** Both methods see exactly the same babbled samples. Where the network's curve lies above the
# > kNN estimate's, what does the network do with them that the kNN estimate cannot? What must be true of the
# > body for that to work (lesson 01's Think! 1.4)?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-82).

# %% [markdown]
# ### Exercise 8.2: how many samples reach a mask match?
# A curve is a few points (n, mask match). Between two points, interpolate on the plot's x axis: linearly in
# $\log_2 n$. Return the first place where the curve reaches the target (`n[0]` if the first point already
# does; `None` if it never does). A run with no body mode (NaN) counts as a mask match of 0, as the plot draws it.


# %% tags=["solution"]
# Exercise 8.2: the fewest samples that reach a mask match
import numpy as np


def samples_to_reach(n, match, target):
    """n (R,) numbers of samples, increasing; match (R,) mask matches, NaN (no body mode) counting
    as 0; target float -> float or None: the first point at or above target, interpolated linearly
    in log2(n) from the point before it; n[0] if the first point reaches it; None if none does.
    """
    n = np.asarray(n, dtype=float)
    match = np.nan_to_num(np.asarray(match, dtype=float), nan=0.0)
    reached = np.flatnonzero(match >= target)
    if len(reached) == 0:
        return None
    i = reached[0]
    if i == 0:
        return float(n[0])
    f = (target - match[i - 1]) / (match[i] - match[i - 1])
    return float(2 ** (np.log2(n[i - 1]) + f * (np.log2(n[i]) - np.log2(n[i - 1]))))


# %%
checks.samples_to_reach(samples_to_reach)

# %% [markdown]
# With your function, the samples each curve needs to reach a mask match of 25 %, 50 % and 75 %, and what
# lesson 01's rule would ask at 6 dimensions from the 4-D network's number:


# %%
def reach(c, what, target):
    """Your samples_to_reach on one curve, in words."""
    got = samples_to_reach(c["n"], c[what], target)
    if got is None:
        return f"not within {c['n'][-1]:,.0f}"
    return f"≤ {got:,.0f}" if c[what][0] >= target else f"{got:,.0f}"


dims = sorted(curves)
names = {"network": "network", "knn": "kNN, paper's rule", "knn_truth_t": "kNN, T from truth"}
head = [f"{d} dims: {names[what]}" for what in names for d in dims]
lines = ["| target | " + " | ".join(head) + " | lesson 01's rule at 6 dims |", "|---" * (len(head) + 2) + "|"]
for target in (0.25, 0.5, 0.75):
    cells = [reach(curves[d], what, target) for what in names for d in dims]
    n4 = samples_to_reach(curves[4]["n"], curves[4]["network"], target) if 4 in curves else None
    rule = "-" if n4 is None or curves[4]["network"][0] >= target else f"{n4 ** (6 / 4):,.0f}"
    lines.append(f"| {percent(target, 0)} | " + " | ".join(cells) + f" | {rule} |")
display(Markdown("\n".join(lines)))

# %% [markdown]
# "≤ n" means the curve's first point is already there (the experiment did not try fewer samples); the last
# column is $n_4^{6/4}$, what the 6-D network would need if it needed what lesson 01's rule asks of the kNN
# estimate (a dash where the 4-D number is only a bound or missing).
#
# > **Think! 8.3.** Where the 6-D network needs more samples than the 4-D one, give two reasons, one from the
# > motor space and one from the image (what does moving the head do to the picture?). Why is the gap far
# > smaller than the last column?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-83).

# %% [markdown]
# ## 4. The same steps for every n
#
# *About 3 min; about 28 of 42 min by the end of this section.*
#
# Every run made the same number of optimiser steps, so the small sets are seen many more times over:

# %%
for n in sizes:
    print(f"n = {n:6,d}: each sample seen about {results['iterations'] * 32 / n:5.1f} times (epochs)")

# %% [markdown]
# > **Think! 8.4.** What can a network do with a small set that it sees many times over, and why does that not
# > help at a test posture? T is fitted on the predicted errors at *training* postures: what happens to those
# > errors, and so to T, when the network has memorised its training images? And what does the fixed budget
# > mean at the other end, for the largest sets?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-84).

# %% [markdown]
# ## 5. Your own run
#
# *About 13 min; about 41 of 42 min by the end of this section.*
#
# Train the network yourself on a few hundred samples (compare with the experiment's smallest set), with the
# experiment's settings (profile `quick32`, the same number of steps), score it like the experiment does
# (`evaluation.evaluate`: T from your training states, the mask match on the lesson's test set), and put your
# point on the plot. Change `MY_SAMPLES` (and, if your machine is slow, `MY_ITERATIONS`; fewer steps than the
# experiment's put your point on another footing) and run it again.

# %%
MY_SAMPLES = 500  # the first MY_SAMPLES training samples; try 250 or 1000
MY_ITERATIONS = results["iterations"]  # the experiment's number of optimiser steps
minutes = np.median([row["minutes"] for row in results["rows"].values() if row["dims"] == 4])
if lesson_setup.is_fast():  # CI: the kit's tiny "ci" profile, seconds; it has barely learnt anything
    cfg = profile("ci")
else:
    cfg = profile("quick32", iterations=MY_ITERATIONS, checkpoint_every=500)
    print(f"the experiment's 4-D runs took about {minutes:.0f} min each on the machine that made them")
mine = train_ds.subset(min(MY_SAMPLES, len(train_ds)))
run_dir = Path(tempfile.mkdtemp(prefix="lesson08_")) / "run"
training.train(mine, run_dir, cfg, progress=not lesson_setup.is_fast())
print(f"trained: {cfg.iterations:,} iterations of {cfg.batch_size} on {len(mine):,} samples")

# %%
try:
    scored = evaluation.evaluate(run_dir, test_ds, mine, figures=False, progress=False)
    my_match = scored["protocols"]["kit"]["mask_match"]["mean"]
    print(
        f"your network: T = {scored['threshold']:.3f}, mask match {percent(my_match)} on {len(test_ds)} test samples"
    )
except ThresholdError:
    my_match = np.nan
    print(
        "your network has no body mode yet: its predicted errors have no low mode of their own, so the "
        "paper's rule finds no T and there is no mask to score. That is a result, not a bug: the plot "
        "marks it with an x at 0, like the experiment's runs that got there."
    )
my_knn = sample_efficiency.knn_scores(mine, test_ds, k)
knn_match = my_knn["mask_match"]["mean"] if "mask_match" in my_knn else np.nan
print(
    "the kNN estimate on your samples:",
    "no body mode" if np.isnan(knn_match) else f"mask match {percent(knn_match)}",
)

# %%
fig = figures.sample_efficiency_figure(curves, results)
ax = fig.axes[0]
for value, style, failed, label in ((my_match, "*", "x", "your network"), (knn_match, "P", "+", "kNN")):
    if np.isnan(value):  # no body mode: a cross at 0, as for the experiment's runs
        style, value, label = failed, 0.0, label + ", no body mode"
    ax.plot(
        [len(mine)], [100 * value], style, color="k", ms=13, mew=2, label=f"{label} (your n = {len(mine):,})"
    )
ticks = sorted(set(sizes) | {len(mine)})
ax.set_xticks(ticks, [f"{n:,}" for n in ticks], rotation=45)
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1))
fig.set_size_inches(9.5, 4.0)
fig.tight_layout()
plt.show()
if lesson_setup.is_fast():
    print("BODYIMAGE_FAST=1: this run used the tiny 'ci' profile, so it does not belong on these curves.")

# %% [markdown]
# Where does your point lie: on the line the experiment's 4-D network would continue to the left, or off it?
# Your samples are the first `MY_SAMPLES` of the same babbling (seed 0, the paper's scene) that the experiment's
# 4-D runs took their first n from, and both test sets are seed 1 of that scene, so the scores measure the same
# thing. Try a second `MY_SAMPLES` and see whether the points make a curve.

# %% [markdown]
# ## Summary
#
# *About 1 min; about 42 min in all.*
# - The kNN estimate needs neighbours that are close in every joint: their distance falls only like
#   $n^{-1/d}$, and lesson 01's rule asks $n^{d/d_{ref}}$ samples to keep it when joints are added.
# - At a posture never babbled, the kNN body mask (your `knn_body_mask`) is the variance over the k nearest
#   babbled images, thresholded; the experiment scores it beside the network on the same samples.
# - The sample-efficiency curves (`bodyimage babbling`) show what the network does with the same samples, at 4
#   and 6 motor dimensions; your `samples_to_reach` reads off how many samples a mask match takes.
# - A fixed number of optimiser steps means many epochs for a small set (memorising) and few for a large one.
# - A small run of your own can be placed on the curve: the method is cheap enough to test on a laptop.
