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
# # Lesson 5 — How good is the body image? Mask match and appearance match
#
# Laflaquière & Hafner (2019), *Self-supervised body image acquisition using a deep neural network for
# sensorimotor prediction*, Sec. IV (Results), Eqs. 5-6 and Fig. 6.
#
# **Objectives.** After this lesson you can
# 1. write the paper's two measures yourself: *mask match* (Eq. 5, an IoU with R, G and B as separate
#    components) and *appearance match* (Eq. 6), edge cases included;
# 2. score the pretrained network on the test set with your functions, check them against the kit's, and put
#    the numbers beside the paper's;
# 3. read the per-sample distribution instead of a mean ± std alone;
# 4. draw the paper's Fig. 6 and say where the masks fail (the arm's edge, the hand, small or absent arms) and why.
#
# **Time:** about 32 minutes for a first reading, timed section by section ([how](../docs/teaching.md#how-the-lessons-were-timed)): 2 coding exercises, 4 Think! questions.
#
# **Prerequisites.** Lesson 3 (the network predicts an image ŝ and its own error ê from the motor state m) and
# lesson 4 (the threshold T: a component is body where ê ≤ T). NumPy boolean arrays and broadcasting.

# %% [markdown]
# ## 0. Setup
#
# *About 1 min; about 2 of 32 min by the end of this section.*
# The data sets and the model, as in the other lessons: the setup cell prints which ones it found.

# %%
# %matplotlib inline
# With BODYIMAGE_FAST=1 the lesson runs on small data sets (120 test samples instead of 2000); the model is the same.
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from bodyimage_lite import (
    analysis,
    checks,
    evaluation,
    figures,
    inference,
    lesson_setup,
    masks,
    metrics,
    report,
)
from bodyimage_lite.formatting import mean_std, percent
from bodyimage_lite.subsets import random_subset

lesson_setup.use_projector_style()  # 120 dpi, 12 pt: figures for a projector (figures/lesson.mplstyle)
train_ds, test_ds = lesson_setup.lesson_data()
net, T, source = lesson_setup.lesson_model(train_ds)

# %% [markdown]
# ## 1. Two measures, component by component (Sec. IV, Eqs. 5-6)
#
# *About 13 min; about 15 of 32 min by the end of this section.*
#
# The network gives, for a motor state, a predicted image ŝ and a predicted error ê, both $h \times w \times 3$.
# Its body mask $\hat{\mathcal B}$ holds the **components** (one R, G or B value of one pixel) with ê ≤ T: the
# paper treats "the R, G, and B channels of each pixel … independently" (Sec. IV). The ground truth $\mathcal B$ is a
# pixel mask (the body's pixels in the image before composition), repeated over the three channels.
#
# $$\text{mask match} = \frac{\#(\hat{\mathcal B} \cap \mathcal B)}{\#(\hat{\mathcal B} \cup \mathcal B)} \quad (5)
# \qquad\qquad
# \text{appearance match} = 1 - \frac{1}{N_{\mathcal B}} \sum_{i \in \hat{\mathcal B} \cap \mathcal B} |\hat s_i - s_i| \quad (6)$$
#
# $s$ is the *clean* image (the arm over the green wall), and $N_{\mathcal B}$ the number of components in the
# intersection. Two edge cases, as in the authors' code: an empty union (no arm, none predicted) gives mask match 1;
# an empty intersection gives appearance match 1.
#
# **A case to check by hand.** One 2 x 2 image: the top row is body. The network predicts the whole top row, and
# also the red component of pixel (1, 0).
#
# | pixel | ground truth | predicted (R, G, B) | components in ∩ | in ∪ |
# |---|---|---|---|---|
# | (0, 0) | body | ✓ ✓ ✓ | 3 | 3 |
# | (0, 1) | body | ✓ ✓ ✓ | 3 | 3 |
# | (1, 0) | world | ✓ · · | 0 | 1 |
# | (1, 1) | world | · · · | 0 | 0 |
#
# Intersection 6, union 7: mask match = 6/7 ≈ 0.857. Counted per pixel it would be 2/3 or 1, depending on whether
# one predicted component makes a pixel body. The same case, one panel a channel:

# %%
pred_case = np.zeros((2, 2, 3), bool)
pred_case[0] = True  # the top row, all three channels
pred_case[1, 0, 0] = True  # and the R component of pixel (1, 0)
true_case = np.array([[True, True], [False, False]])
fig = figures.components_figure(pred_case, true_case)

# %% [markdown]
# ### Exercise 5.1: mask match (Eq. 5)
# Write `mask_match(pred_mask, true_mask)`: one IoU per sample, over its R, G and B components. Repeat the true
# mask over the channels (`true_mask[..., None]` broadcasts), count over axes 1, 2 and 3, and return 1.0 where the
# union is empty. The check's first case is the one above.

# %% tags=["solution"]
# Exercise 5.1: mask match, R, G and B as separate components
import numpy as np


def mask_match(pred_mask, true_mask):
    """pred_mask (N, h, w, 3) bool, true_mask (N, h, w) bool -> (N,) float: the IoU of each sample,
    R, G and B counted as separate components (the true mask repeated over 3 channels);
    1.0 where the union is empty.
    """
    true3 = np.broadcast_to(true_mask[..., None], pred_mask.shape)
    inter = (pred_mask & true3).sum(axis=(1, 2, 3))
    union = (pred_mask | true3).sum(axis=(1, 2, 3))
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


# %% tags=["nbval-check-output"]
checks.mask_match(mask_match)

# %% [markdown]
# ### Exercise 5.2: appearance match (Eq. 6)
# Write `appearance_match(s_hat, clean, pred_mask, true_mask)`: 1 − the mean of |ŝ − s| over the components that
# are in **both** masks, one value per sample, 1.0 where the intersection is empty. In the case above, if ŝ is off
# by 0.1 on each of the 6 intersection components, the appearance match is 0.9, whatever ŝ says on the extra red
# component.

# %% tags=["solution"]
# Exercise 5.2: appearance match over the intersection
import numpy as np


def appearance_match(s_hat, clean, pred_mask, true_mask):
    """s_hat, clean (N, h, w, 3) float in [0, 1]; masks as in mask_match -> (N,) float:
    1 - mean |s_hat - clean| over the components in both masks (the intersection);
    1.0 where the intersection is empty.
    """
    inter = pred_mask & true_mask[..., None]
    n = inter.sum(axis=(1, 2, 3))
    total = np.where(inter, np.abs(s_hat - clean), 0.0).sum(axis=(1, 2, 3))
    return np.where(n > 0, 1.0 - total / np.maximum(n, 1), 1.0)


# %% tags=["nbval-check-output"]
checks.appearance_match(appearance_match)

# %% [markdown]
# > **Think! 5.1** The paper counts R, G and B as separate components, for the prediction *and* for the score. Why not
# > decide body or world per pixel? What does the component view allow the network to do, and what does it cost in
# > the picture above?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-51).

# %% [markdown]
# ## 2. Scoring the pretrained network on the test set (Sec. IV)
#
# *About 3 min; about 17 of 32 min by the end of this section.*
# The threshold T came from training motor states only (lesson 4); the measures come from test samples the network
# never saw. First with your two functions: predict, threshold, compare with the ground truth.

# %%
s_hat, e_hat = inference.predict(net, test_ds.motor)
pred_mask = masks.body_mask(e_hat, T)  # the paper's mask, component by component
true_mask = test_ds.true_mask()  # pixels at least half covered by the arm
clean = test_ds.clean / 255.0  # the arm over green, in [0, 1]
my_mask_match = mask_match(pred_mask, true_mask)
my_appearance_match = appearance_match(s_hat, clean, pred_mask, true_mask)
print(f"{len(test_ds)} test samples, T = {T:.3f}")
print(f"mask match       {mean_std(my_mask_match.mean(), my_mask_match.std())}")
print(f"appearance match {mean_std(my_appearance_match.mean(), my_appearance_match.std())}")

# %% [markdown]
# The kit does the same in one call, `evaluation.score_model`. Do the two agree, sample by sample?

# %% tags=["nbval-check-output"]
scores = evaluation.score_model(net, T, test_ds)
print("mask match agrees on every sample:      ", np.allclose(my_mask_match, scores.mask_match))
print("appearance match agrees on every sample:", np.allclose(my_appearance_match, scores.appearance_match))

# %% [markdown]
# Beside the paper (its numbers are over 2000 test samples, Sec. IV):

# %%
display(Markdown(report.results_table(scores.summary())))

# %% [markdown]
# The kit's pretrained model was trained on the paper's 5 million images (`data/pretrained/README.md`), but on the
# kit's own backgrounds and frames, not the authors'. Its T is not the paper's 0.056: T is read off this network's own
# error histogram, and another network on other data has another error scale (lesson 4).

# %% [markdown]
# ## 3. What mean ± std hides
#
# *About 4 min; about 22 of 32 min by the end of this section.*
# The paper reports 88.8 ± 13.3 %. A mean ± std suggests a bell around the mean. Look at the samples one by one:

# %%
mm = scores.mask_match
fig = figures.iou_histogram_figure(mm, scores.arm_visible)
print(
    f"median {percent(np.median(mm))}; above 90 %: {percent((mm > 0.9).mean(), 0)} of the samples; below 10 %: {percent((mm < 0.1).mean(), 0)}"
)

# %% [markdown]
# The distribution is **bimodal**: most samples sit high (around 0.9, and exactly 1 when no arm is in view and none
# is predicted), and a small pile sits near 0 (the arm barely in view, or not at all while a few components are
# predicted body). The mean falls between the two groups, where few samples are, and the large std does not mean the
# samples scatter around it: it measures the distance between the groups. "Mean − std" here is a value almost no
# sample has. Report the median and the share of samples above 0.9 (and below 0.1) too.
#
# Which samples are in the low pile? Mask match by how much of the image the arm covers:

# %%
fig = figures.arm_size_figure(analysis.mask_match_by_arm_size(scores))

# %% [markdown]
# A tiny arm is fragile: when it covers a few pixels, a few wrong components are a large share of the union. The
# "no arm" bar is high by convention (an empty union scores 1) and falls only when something is predicted anyway.
#
# > **Think! 5.2** The appearance match stays high even for samples whose mask match is poor, and an arm in view that
# > the mask misses completely gets an appearance match of exactly 1. Why? What does Eq. 6 leave out that Eq. 5 counts?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-52).

# %% [markdown]
# ## 4. The paper's Fig. 6
#
# *About 1 min; about 22 of 32 min by the end of this section.*
# Six random test samples with the arm in view. Rows: the true mask, the predicted mask, their agreement (white: both,
# red: extra, blue: missed), the true arm and the predicted arm inside the intersection, and their difference × 5.

# %%
visible = np.flatnonzero(scores.arm_visible)
idx = visible[random_subset(len(visible), 6, 0)]
fig = figures.evaluation_figure(
    test_ds.clean[idx],
    scores.true_mask[idx],
    scores.s_hat[idx],
    scores.pred_mask[idx],
    scores.mask_match[idx],
    scores.appearance_match[idx],
)
fig = figures.legible(fig)

# %% [markdown]
# ## 5. Where the masks fail (Sec. IV)
#
# *About 4 min; about 27 of 32 min by the end of this section.*
# The paper: "most errors happen at the edge of the arm". Where are the wrong components over the whole test set: on
# the arm's edge (within 1 pixel of the true outline), missed inside the body, or extra out in the world? And which
# pixels are wrong most often?

# %%
fails = analysis.where_masks_fail(scores, width=1)
fig = figures.where_fail_figure(fails, analysis.error_rate_map(scores), scores.true_mask.mean(0))

# %% [markdown]
# The five worst samples in which the arm covers at least 5 % of the image (the smaller ones are the low bars above),
# as agreement maps:

# %%
area = scores.true_mask.mean((1, 2))
big = np.flatnonzero(area >= 0.05)
worst = big[np.argsort(scores.mask_match[big])[:5]]
titles = [f"IoU {percent(scores.mask_match[i], 0)}, arm {percent(area[i], 0)}" for i in worst]
fig = figures.agreement_figure(scores.true_mask[worst], scores.pred_mask[worst], titles)

# %% [markdown]
# Why there?
# - **Edges.** A pixel on the arm's outline is part arm, part background after area averaging (lesson 2), so its value
#   depends on the unpredictable world; and a small change of posture moves the outline across it. Its predicted error
#   lies between the two modes of lesson 4's histogram.
# - **The hand.** It is farthest from the shoulder: a small change of any joint moves it the most, so its appearance is
#   the hardest to predict from m (the paper makes the same observation for Fig. 4). The upper arm, near the camera, is
#   the most stable.
# - **Small or absent arms.** The IoU of a tiny mask is fragile, and with no arm in view any predicted body component
#   makes the IoU 0.
#
# > **Think! 5.3** Is the GMM's T also the threshold that gives the best mask match on the test set? How would you find
# > out, and why may the best-on-test number not be reported as the model's score?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-53).

# %% [markdown]
# ## 6. The network beside the data's ceiling
#
# *About 4 min; about 31 of 32 min by the end of this section.*
# How good could any network be on these data? Revisit postures in the simulator: render each once, composite it
# with 64 backgrounds, and take each component's median and its mean absolute deviation e* over them. Under the L1
# loss the median is the best possible ŝ and e* the best possible ê (lesson 1's Eq. 1, without neighbours). The mask
# e* ≤ T, scored like a model, is the **ceiling** of the data (`bodyimage ceiling`, 100 postures). Below, the network's
# mask match on the test set against T, with the ceiling's beside it:

# %%
fid = lesson_setup.shipped_fidelity()
best = {k: np.asarray(v) for k, v in fid["ceiling"]["kit"]["curve"].items()}
mine = metrics.mask_match_vs_threshold(scores.e_hat, scores.true_mask, best["threshold"])
fig = figures.threshold_curve_figure(
    mine, {"the model's GMM": T, "paper": 0.056}, others={"the data's ceiling (e* ≤ T)": best}
)
print(
    f"at T = {T:.3f}: network {percent(np.interp(T, mine['threshold'], mine['mean']))}, "
    f"ceiling {percent(np.interp(T, best['threshold'], best['mean']))}"
)

# %% [markdown]
# Where does the network lose the difference? `bodyimage decompose` sorts the wrong components of the shipped model
# (200 validation postures, at its own T) into four classes, and asks of each whether e* ≤ T gets it right. Where it
# does, the data allowed it: the network has not learnt it yet.

# %%
display(Markdown(fid["table"]))

# %% [markdown]
# Most wrong components are ones the ceiling gets right: the gap is in what the network has learnt, not in the
# data. Missed body inside the arm, outline pixels either way, and world components whose ê fell under T all count;
# small arms (up to 2 % of the image) score far below the ceiling. The last table does the same for the appearance
# match: the median image is exact inside the arm, so what the network loses there is its own; on the outline,
# where a pixel mixes arm and background, no prediction can match the clean image.
#
# > **Think! 5.4** Which class of wrong components would you attack first, and with what change to the training
# > (longer schedule, another loss, more filters, other backgrounds)? How would you check, without touching the test
# > set, that the change helped?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-54).

# %% [markdown]
# ## Summary
#
# *About 1 min; about 32 min in all.*
# - Mask match (Eq. 5) is an IoU over components, R, G and B separately; appearance match (Eq. 6) is 1 − mean |ŝ − s|
#   inside the intersection of the two masks. Empty union or intersection: 1.
# - Your functions and the kit's `evaluation.score_model` give the same score for every test sample;
#   `report.results_table` puts them beside the paper's 88.8 ± 13.3 % and 98.3 ± 0.7 %.
# - The per-sample mask match is bimodal: report the median and the share above 0.9 with the mean ± std.
# - Errors concentrate on the arm's edge and hand, where the image changes fastest with the posture, and on arms that
#   cover only a few pixels.
