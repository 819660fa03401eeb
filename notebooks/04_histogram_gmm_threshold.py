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
# # Lesson 4 — From predicted errors to a body mask: histogram, GMM, threshold
#
# **Objectives.** After this lesson you can
# 1. compute the predicted errors of 100 training motor states and read their histogram (the paper's Fig. 5);
# 2. find in closed form where two weighted Gaussians cross, and use it on a 2-component Gaussian mixture to get the
#    paper's threshold T;
# 3. check, without ground truth, that the low mode is a body, and explain why the kit's T (0.073) differs from the
#    paper's 0.056 and why that matters little;
# 4. turn T into masks (Fig. 4), and say what $\hat e$ estimates compared with lesson 1's conditional variance.
#
# **Time:** about 32 minutes for a first reading, timed section by section ([how](../docs/teaching.md#how-the-lessons-were-timed)): 2 coding exercises, 4 Think! questions.
#
# **Prerequisites.** Lesson 1 (Eq. 1 and its kNN estimate) and lesson 3 (the network, its L1 losses, the predicted
# error $\hat{\mathbf e}$). The Gaussian density; `sklearn.mixture.GaussianMixture` is introduced here.
#
# The paper: Laflaquière & Hafner (2019), Sec. III-B (a threshold between the two modes of $\hat e$) and Sec. IV
# (the 2-component GMM, T = 0.056, Figs. 4 and 5); Sec. II-A (Eq. 1) and II-B (Eqs. 2-3) for section 6.

# %% [markdown]
# ## 0. Setup
#
# *About 1 min; about 2 of 32 min by the end of this section.*

# %%
# %matplotlib inline
# Setup. With BODYIMAGE_FAST=1 set, the lesson uses small data sets (240 training samples) and scores fewer
# samples in section 4; the model is the pretrained one either way.
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import analysis, checks, figures, inference, lesson_setup, metrics, threshold, variance
from bodyimage_lite.config import ARM, PAPER_RESULTS
from bodyimage_lite.formatting import percent
from bodyimage_lite.subsets import random_subset

train_ds, test_ds = lesson_setup.lesson_data()
net, T_stored, source = lesson_setup.lesson_model(train_ds)
lesson_setup.use_projector_style()  # 120 dpi, 12 pt: figures for a projector (figures/lesson.mplstyle)

# %% [markdown]
# ## 1. The predicted errors (Sec. IV, Fig. 5)
#
# *About 2 min; about 4 of 32 min by the end of this section.*
#
# The paper takes 100 random motor states of the **training** set, predicts $\hat{\mathbf e}$ for each, and looks at
# every component: 100 × 60 × 80 × 3 = 1.44 M values. No ground truth is involved: only motor states the robot has
# been in, and its own network. `threshold.threshold_for_model` does exactly this; it also fits the kit's own
# mixtures, which we keep to compare with yours.

# %%
choice, errors = threshold.threshold_for_model(net, train_ds.motor)
print(f"errors: shape {errors.shape} = {errors.size:,} values; median {np.median(errors):.3f}")

# %%
fig, ax = plt.subplots(figsize=(7, 2.8))
ax.hist(errors.ravel(), bins=200, range=(0, 0.3), density=True, color="0.6")
ax.set(
    xlabel="predicted error ê", ylabel="density", title="all predicted errors of 100 training motor states"
)
fig.tight_layout()

# %% [markdown]
# Two modes: a small one near 0.03, the components the network can predict (the body), and a large one near 0.18,
# those it cannot (the world). Where would you put the threshold? The paper's answer (Sec. IV): fit a mixture of two
# Gaussians and put T "at the intersection of the two components", where a value is as likely to come from one as
# from the other.

# %% [markdown]
# ## 2. Where two weighted Gaussians cross (Sec. IV; docs/threshold.md)
#
# *About 5 min; about 9 of 32 min by the end of this section.*
#
# A mixture has weights $w_1 + w_2 = 1$, means $m_1 < m_2$ and standard deviations $s_1, s_2$. The posteriors
# $P(1 \mid x)$ and $P(2 \mid x)$ share the denominator (the mixture's density), so they are equal exactly where
# $w_1\,\mathcal N(x; m_1, s_1) = w_2\,\mathcal N(x; m_2, s_2)$. Taking logs:
#
# $$\ln\frac{w_1}{s_1} - \frac{(x - m_1)^2}{2 s_1^2} = \ln\frac{w_2}{s_2} - \frac{(x - m_2)^2}{2 s_2^2}.$$
#
# Multiply by $2 s_1^2 s_2^2$ and collect the powers of $x$: a quadratic $a x^2 + b x + c = 0$ (linear when
# $s_1 = s_2$). With $s_1 \ne s_2$ it has two roots: T is the one **between the means**; the other lies out in a
# tail, where the broader Gaussian wins again. (docs/threshold.md has the coefficients, if you get stuck.)

# %% [markdown]
# ### Exercise 4.1: where two weighted Gaussians are equal
# Write `equal_posterior_threshold(weights, means, stds)`. The components may come in any order.

# %% tags=["solution"]
# Exercise 4.1: where two weighted Gaussians are equal
import numpy as np


def equal_posterior_threshold(weights, means, stds):
    """Two Gaussian components (arrays of 2, in any order) -> float T between the two means where
    weights[0] * N(T; means[0], stds[0]) == weights[1] * N(T; means[1], stds[1]) (a quadratic in T).
    """
    order = np.argsort(np.asarray(means, np.float64))
    (w1, w2), (m1, m2), (s1, s2) = (np.asarray(v, np.float64)[order] for v in (weights, means, stds))
    a = s2**2 - s1**2
    b = 2 * (m2 * s1**2 - m1 * s2**2)
    c = m1**2 * s2**2 - m2**2 * s1**2 - 2 * s1**2 * s2**2 * np.log(w1 * s2 / (w2 * s1))
    if abs(a) < 1e-12 * abs(b):  # equal stds: the equation is linear
        return float(-c / b)
    root = np.sqrt(b * b - 4 * a * c)
    roots = np.array([(-b - root) / (2 * a), (-b + root) / (2 * a)])
    return float(roots[(roots >= m1) & (roots <= m2)][0])


# %%
checks.equal_posterior_threshold(equal_posterior_threshold)

# %% [markdown]
# A worked example with invented numbers (docs/threshold.md): a body component of weight 0.2 around 0.03, a world
# component of weight 0.8 around 0.20, the world eight times as wide as the body.

# %% tags=["nbval-check-output"]
t_example = equal_posterior_threshold([0.2, 0.8], [0.03, 0.20], [0.01, 0.08])
print(f"T = {t_example:.4f}: between the means 0.03 and 0.20, and much nearer the narrow body mode")

# %% [markdown]
# ## 3. The paper's threshold: a 2-component GMM (Sec. IV)
#
# *About 7 min; about 16 of 32 min by the end of this section.*
#
# `GaussianMixture(n_components=2, n_init=5, random_state=0)` fits the mixture by expectation-maximisation (5
# restarts, seeded). It wants one value per row, `errors.reshape(-1, 1)`; afterwards `gmm.weights_` is (2,),
# `gmm.means_` is (2, 1) and `gmm.covariances_` holds the **variances**, (2, 1, 1).

# %% [markdown]
# ### Exercise 4.2: the paper's threshold from a 2-component GMM
# Write `gmm_threshold(errors)`: fit the mixture, then use your `equal_posterior_threshold`.

# %% tags=["solution"]
# Exercise 4.2: the paper's threshold from a 2-component GMM
import numpy as np
from sklearn.mixture import GaussianMixture


def gmm_threshold(errors):
    """errors: float array of any shape -> T (float): fit
    sklearn.mixture.GaussianMixture(n_components=2, n_init=5, random_state=0) to the values,
    then return the point between the two means where both weighted densities are equal.
    """
    gmm = GaussianMixture(n_components=2, n_init=5, random_state=0).fit(np.reshape(errors, (-1, 1)))
    stds = np.sqrt(gmm.covariances_.ravel())
    return equal_posterior_threshold(gmm.weights_, gmm.means_.ravel(), stds)


# %%
checks.gmm_threshold(gmm_threshold)

# %% [markdown]
# Now on the network's 1.44 M predicted errors (a few seconds):

# %%
T = gmm_threshold(errors)
print(
    f"your T = {T:.3f}; the kit's GMM: {choice.fits['gmm'].threshold:.3f}; the paper: {PAPER_RESULTS['threshold']}"
)

# %% [markdown]
# The paper's Fig. 5 for this model: the histogram, the fitted mixture, both posteriors, and T. (The kit fits the
# same mixture to a seeded random subset of 200,000 of the values, so its T differs from yours in the third decimal
# at most.)

# %%
fig = figures.legends_below(figures.histogram_figure(errors, choice.fit))

# %% [markdown]
# > **Think! 4.1** T comes from 100 *training* motor states and no ground truth at all. Why is that allowed, while
# > choosing T with the test set's ground truth would not be? What would the robot need in order to find T on its own?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-41).

# %% [markdown]
# ## 4. Is the low mode a body? And why 0.073, not 0.056? (Sec. III-B, IV)
#
# *About 8 min; about 24 of 32 min by the end of this section.*
#
# A GMM always returns two components, even when the errors have one lump. The kit checks, still without ground
# truth (`threshold.check_body_mode`), that the low component
# 1. holds a **minority** of the components (weight below 0.5);
# 2. has a mean at most **half** the upper mean;
# 3. does not spread into the world mode: its **mean + 2 sd lies below the upper mean**.
#
# The kit also fits the mixture to $\log(\hat e + 10^{-3})$ (`gmm-log`) and uses it when the paper's raw GMM fails
# the check. Both fits of this model:

# %%
for method, fit in choice.fits.items():
    means = fit.from_domain(fit.means)
    print(
        f"{method:8s} T = {fit.threshold:.3f}, weights {np.round(fit.weights, 2)}, means {np.round(means, 3)}"
    )
    print(f"{'':8s} {fit.diagnosis}")
print(f"used: {choice.method}")

# %% [markdown]
# Where the check earns its keep: errors whose world part is lumpy. Here, invented, a body mode (20 %) and a world
# with two lumps at 0.16 and 0.29. The raw mixture spends both components on the world and swallows the body; the
# log-domain mixture does not.

# %%
rng = np.random.default_rng(1)
lumpy = np.concatenate(
    [rng.normal(0.03, 0.01, 20_000), rng.normal(0.16, 0.03, 40_000), rng.normal(0.29, 0.04, 40_000)]
).clip(0)
for method in ("gmm", "gmm-log"):
    fit = threshold.fit_gmm(lumpy, method)
    print(f"{method:8s} T = {fit.threshold:.3f}: {fit.diagnosis}")

# %% [markdown]
# **Why the kit's T is 0.073 and the paper's 0.056.** T is where the two modes' *weighted densities* cross, so it
# depends on both modes. The world mode comes from the backgrounds: the authors composited the arm over their own
# office photos, the kit over a mix of public photos and procedural rooms, so the world's errors have another mean,
# spread and weight (here: mean 0.174, sd 0.021, 88 % of the components), and the crossing lands elsewhere.
#
# **Does it matter?** Scoring masks needs ground truth, so the curve below is **for insight only: T is never chosen
# this way.** It scores training samples (never choose anything with the test set), for a range of T.

# %%
n_scored = 100 if lesson_setup.is_fast() else 500
idx = random_subset(len(train_ds), n_scored, 1)
_, e_train = inference.predict(net, train_ds.motor[idx])
curve = metrics.mask_match_vs_threshold(e_train, train_ds.true_mask()[idx], np.linspace(0, 0.2, 41))
fig = figures.threshold_curve_figure(
    curve,
    {"your GMM": T, "paper": PAPER_RESULTS["threshold"]},
    title=f"{n_scored} training samples scored with ground truth: for insight only, T is never chosen this way",
)

# %%
for t in (PAPER_RESULTS["threshold"], T):
    i = np.argmin(abs(curve["threshold"] - t))
    print(f"T = {curve['threshold'][i]:.3f}: mean mask match {percent(curve['mean'][i])}")
print(
    f"best on this curve: {percent(curve['mean'].max())} at T = {curve['threshold'][curve['mean'].argmax()]:.3f}"
)

# %% [markdown]
# The curve is nearly flat between the two modes (measured on 500 training samples: about 88 % at 0.056, 89 % at
# 0.073, at most 89 %), and falls steeply outside them. Between the modes there are hardly any errors (only about
# 0.3 % of the components of section 1 lie between 0.056 and 0.073), so moving T through the gap changes few
# components.
# When the modes are far apart, *where* in the gap T sits matters little; what matters is that it lies in the gap.
#
# > **Think! 4.2** What would a 3-component GMM do with these errors? Where would you put T then?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-42).
# >
# > **Think! 4.3** What if the arm covered half of every image? Which of the three checks would complain, and where
# > would the crossing move?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-43).

# %% [markdown]
# ## 5. Masks (the paper's Fig. 4)
#
# *About 1 min; about 25 of 32 min by the end of this section.*
# A component (pixel *and* channel) is body where $\hat e \le T$: R, G and B are decided separately
# (`masks.body_mask`). Eight random training samples, with your T:

# %%
idx8 = random_subset(len(train_ds), 8, 0)
s_hat, e_hat = inference.predict(net, train_ds.motor[idx8])
fig = figures.legible(figures.results_figure(train_ds.images[idx8], s_hat, e_hat, T))

# %% [markdown]
# The masked prediction keeps the arm and drops the unpredictable world (white). The predicted image's background
# is two smooth bands, the average of all backgrounds (a bright upper part, a darker floor), as in the paper. Where
# R, G and B disagree, at the arm's edges, the mask shows colour.

# %% [markdown]
# ## 6. Back to lesson 1: what $\hat e$ estimates (Sec. II-A, Eq. 1; Sec. II-B, Eqs. 2-3)
#
# *About 5 min; about 30 of 32 min by the end of this section.*
#
# Eq. 1 speaks of the conditional **variance**. The network does not estimate a variance: its losses are L1, and an
# L1 fit lands on a median (minimising $E\lvert c - X\rvert$ over $c$ gives the median of $X$). With the target
# detached (or α = 0) $\hat s$ tends to the conditional **median** of $s$ and $\hat e$ to the conditional median of
# $\lvert s - \hat s\rvert$, the **median absolute deviation**. With the authors' attached target at α = 1 it is
# slightly different: $\hat s$ tends to the midpoint of the quartiles and $\hat e$ to half the interquartile range
# (docs/losses.md; derived from the losses, assuming enough capacity, not measured). None of these is the variance,
# but all are 0 for a body component that is a fixed function of $\mathbf m$ and large for a varied background, so
# Eq. 1's argument carries over.
#
# Lesson 1 estimated the spread from the k nearest postures. Here is the same estimate in $\hat e$'s units: the mean
# absolute deviation from the median over the k = 5 nearest training samples in motor space
# (`variance.knn_abs_deviation`), at the six postures lesson 1 used, beside the network's $\hat e$.

# %%
true_all = train_ds.true_mask()
idx6 = np.flatnonzero(true_all.mean((1, 2)) > 0.05)[:6]
knn_dev = variance.knn_abs_deviation(train_ds.motor, train_ds.images, 5, query=idx6, ranges=ARM.joint_ranges)
_, e6 = inference.predict(net, train_ds.motor[idx6])
fig = figures.dispersion_figure(train_ds.images[idx6], knn_dev, e6, true_all[idx6])

# %%
body6 = np.broadcast_to(true_all[idx6][..., None], e6.shape)
for name, v in (("kNN mean |s - median|", knn_dev), ("network's e_hat", e6)):
    print(f"{name:22s} body {v[body6].mean():.3f}, world {v[~body6].mean():.3f}")

# %% [markdown]
# On the world the two agree (with the kit's 8000 training samples: about 0.175 both): both measure how much the
# background varies, which no posture explains. On the body they do not: the kNN estimate (about 0.12) is five times
# the network's (about 0.02), because the 5 nearest samples are 5 *different* postures, and the arm moves between
# them. The network interpolates smoothly between postures, so its error on the body is far lower; that is what makes
# the body stand out in the histogram, and why a network needs fewer samples than a kNN estimate (lesson 1, the curse
# of dimensionality).
#
# > **Think! 4.4** Picture a background pixel that shows the same white wall in 70 % of all images. Where would its
# > components land on the figure's right-hand scatter plot (ê against the kNN estimate, one dot a component), what
# > would Eq. 1's variance say about it, and what would the mask do there?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-44).

# %% [markdown]
# ## Summary
#
# *About 2 min; about 32 min in all.*
# - The paper thresholds the network's **own predicted error**, with no ground truth: all $\hat e$ of 100 training
#   motor states, a 2-component GMM, and T where the weighted densities (so the posteriors) are equal, the root of a
#   quadratic that lies between the means.
# - Without ground truth the kit checks that the low mode is a body: a minority, its mean at most half the upper
#   mean, and its mean + 2 sd below the upper mean; a log-domain GMM is the fallback for lumpy worlds.
# - The kit's T (0.073) differs from the paper's 0.056 because its backgrounds make another world mode; with the
#   modes far apart, the mask match is nearly flat across the gap, so it matters little.
# - The mask is per component (Fig. 4): R, G and B may disagree at the edges.
# - L1 losses make $\hat e$ a median-type spread (half the interquartile range with the authors' target, the median
#   absolute deviation with a detached one), not Eq. 1's variance; it agrees
#   with a kNN estimate on the world, and beats it on the body by generalising across postures.
# - Next, lesson 5: mask match and appearance match on the test set.
