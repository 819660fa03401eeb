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
# 2. fit a 2-component Gaussian mixture and place T where the two posteriors are equal;
# 3. compare T with the paper's 0.056 and check that the low mode really is a body;
# 4. turn T into masks and masked predictions (the paper's Fig. 4).
#
# **Estimated time:** 20 minutes.

# %% [markdown]
# ## 0. Setup

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import lessons

train_ds, test_ds = lessons.lesson_data()
from bodyimage_lite import figures, inference
from bodyimage_lite.config import PAPER_RESULTS
from bodyimage_lite.threshold import fit_threshold

net, T, source = lessons.lesson_model(train_ds)

# %% [markdown]
# ## 1. The predicted errors
# The paper takes 100 random training motor states and looks at **every** component of ê: 100 × 60 × 80 × 3 values.

# %%
states = inference.threshold_states(train_ds.motor, n_states=100, seed=0)
_, errors = inference.predict(net, states)
print(
    "errors:",
    errors.shape,
    f"= {errors.size:,} values; min {errors.min():.3f}, median {np.median(errors):.3f}",
)

# %%
plt.figure(figsize=(6, 2.6))
plt.hist(errors.ravel(), bins=200, density=True, color="0.6")
plt.xlabel("predicted error ê")
plt.ylabel("density")
plt.yscale("log")
plt.show()

# %% [markdown]
# A well-trained model gives two modes: a narrow one near 0 (the body, predictable) and a broad one (the world).
# A model trained for seconds (CI mode) has no body mode yet: expect one lump.

# %% [markdown]
# ## 2. A mixture where we know the answer
# Before trusting the GMM on the network, try it where the truth is known: 20 % "body" errors around 0.03, 80 % "world" around 0.2.
# T is where $w_1\,\mathcal N(e; \mu_1, \sigma_1) = w_2\,\mathcal N(e; \mu_2, \sigma_2)$ between the two means.

# %% tags=["nbval-check-output"]
rng = np.random.default_rng(0)
known = np.concatenate([rng.normal(0.03, 0.01, 20_000), rng.normal(0.20, 0.06, 80_000)]).clip(0)
r_known = fit_threshold(known, "gmm")
print(
    f"means {np.round(r_known.means, 2)}, weights {np.round(r_known.weights, 2)}, T = {r_known.threshold:.2f}"
)
print("body mode found:", r_known.body_mode_ok)

# %% [markdown]
# ## 3. The GMM on the network's errors

# %%
result = lessons.fit_lesson_threshold(errors)
if result is None:
    print("no mixture has a crossing: the errors are not bimodal (a model that has not learnt yet)")
else:
    print(
        f"{result.method}: T = {result.threshold:.3f} (paper: {PAPER_RESULTS['threshold']}); {result.diagnosis}"
    )

# %%
if result is not None:
    fig = figures.histogram_figure(errors, result)

# %% [markdown]
# **Is the low mode a body?** `body_mode_ok` checks, without any ground truth, that the low component is a minority,
# with a mean far below the upper one and narrower. The kit's developers met a failure: with lumpy background errors the raw GMM
# split the *background* in two and swallowed the body (T = 0.23). A GMM on log(ê) separated them. Both, side by side:

# %%
for method in ("gmm", "gmm-log"):
    try:
        r = fit_threshold(errors, method)
        print(
            f"{method:8s} T = {r.threshold:.3f}  means {np.round(r.from_domain(r.means), 3)}  ok={r.body_mode_ok}"
        )
    except Exception as e:
        print(f"{method:8s} failed: {e}")

# %% [markdown]
# ### Exercise 1
# Re-run the known mixture with a lumpy world: two world modes (0.16 and 0.29, 40 % each). What does the raw GMM do, and the log GMM?

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# rng = np.random.default_rng(1)
# lumpy = np.concatenate([rng.normal(0.03, 0.01, 20_000), rng.normal(0.16, 0.03, 40_000),
#                         rng.normal(0.29, 0.04, 40_000)]).clip(0)
# for method in ("gmm", "gmm-log"):
#     r = fit_threshold(lumpy, method)
#     print(method, round(r.threshold, 3), r.diagnosis)
# ```
# With two components and three lumps, the raw mixture may spend both components on the two big world lumps and put T
# between them (the failure above); `body_mode_ok` flags it. On the log scale the small body mode sits far from the rest and
# gets its own component.
#
# </details>

# %% [markdown]
# ## 4. Masks (the paper's Fig. 4)
# A component (pixel *and* channel) is body where ê ≤ T; R, G and B are decided separately.

# %%
T_use = result.threshold if result is not None else T
idx = np.random.default_rng(0).choice(len(train_ds), 8, replace=False)
s_hat, e_hat = inference.predict(net, train_ds.motor[idx])
fig = figures.results_figure(train_ds.images[idx], s_hat, e_hat, T_use)

# %% [markdown]
# ### Exercise 2
# How much of the image does the mask keep at T/2, T and 2T? Which mistakes grow at 2T?

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# for t in (T_use / 2, T_use, 2 * T_use):
#     print(f"T = {t:.3f}: {inference.body_mask(e_hat, t).mean():.1%} of components called body")
# ```
# A larger T lets in world components whose predicted error is lowish: calm regions of the background statistics
# (the bright wall band, the dark floor band). A smaller T loses the arm's edges first, where ê is higher.
#
# </details>

# %% [markdown]
# ## Summary
# - The paper thresholds the network's **own predicted error**, with no ground truth: T at equal posteriors of a 2-component GMM.
# - A bimodal histogram is the sign that the network found a predictable body.
# - Check the low mode is a body (minority, low, narrow); fit on log(ê) when the world's errors are lumpy.
# - The mask is per component: R, G, B may disagree at the edges.
