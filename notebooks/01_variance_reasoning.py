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
# # Lesson 1 — Why the body is the predictable part: Eq. 1 without a network
#
# **Objectives.** After this lesson you can
# 1. state the paper's working hypothesis (Eq. 1) and say what "symmetrising the implication" means;
# 2. estimate the conditional variance $\mathrm{Var}(s_i \mid \mathbf m)$ from data with k nearest neighbours;
# 3. use it to find the body in a toy world and in Pepper's images;
# 4. name two things that break the method: a world that does not vary, and too few samples for the motor dimension.
#
# **Estimated time:** 25 minutes. No neural network yet: that comes in lesson 3.

# %% [markdown]
# ## 0. Setup
# The data sets: the kit's full ones when you made them, else small ones generated once (a minute or two).

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import lessons

train_ds, test_ds = lessons.lesson_data()
from bodyimage_lite import metrics, variance

# %% [markdown]
# ## 1. The hypothesis (Eq. 1)
#
# A motor state $\mathbf m$ (4 joint angles) and a sensory state $\mathbf s$ (an image, each R, G and B value of each pixel a component $s_i$).
# If component $s_i$ shows the body, it is a fixed function of $\mathbf m$; if it shows the world, it changes with the world:
#
# $$s_i \in \mathcal B_{\mathbf m} \Rightarrow \mathrm{Var}(s_i \mid \mathbf m) \to 0, \qquad s_i \in \overline{\mathcal B_{\mathbf m}} \Rightarrow \mathrm{Var}(s_i \mid \mathbf m) \to \epsilon \gg 0.$$
#
# The agent does not know $\mathcal B$. It can only measure variances, so it reads the arrows backwards: *low variance $\Rightarrow$ body*.

# %% [markdown]
# ## 2. A toy world
# Two joints, three body components (a smooth function of m) and three world components (uniform random in [0, 1]).

# %%
toy = variance.toy_world(n=2000, n_motor=2, n_body=3, n_world=3, seed=0)
print("motor", toy.motor.shape, "sensors", toy.sensors.shape, "body components:", toy.is_body)

# %%
fig, axes = plt.subplots(1, 2, figsize=(8, 2.8), sharey=True)
for ax, i, name in zip(axes, (0, 3), ("body component 0", "world component 3")):
    ax.scatter(toy.motor[:, 0], toy.sensors[:, i], s=2, alpha=0.4)
    ax.set_title(name)
    ax.set_xlabel("m_1 (the other joint varies too)")

# %% [markdown]
# In a simulation we may revisit **one** motor state many times: that is Eq. 1 measured directly. The world's variance is that of a uniform value, 1/12 ≈ 0.083.

# %% tags=["nbval-check-output"]
v_direct = variance.repeated_variance(toy, motor=[0.3, -0.2], n_repeats=1000, seed=0)
print("Var(s_i | m) at m = (0.3, -0.2):", np.round(v_direct, 3))
print("1/12 =", round(variance.UNIFORM_VARIANCE, 3))

# %% [markdown]
# ## 3. Without revisiting: k nearest neighbours
#
# A robot never meets exactly the same $\mathbf m$ twice. Instead: take the $k$ samples whose motor states are nearest (each joint normalised to [-1, 1]) and treat them as "the same m". The variance over them estimates $\mathrm{Var}(s_i \mid \mathbf m)$.

# %% tags=["nbval-check-output"]
v_knn = variance.knn_conditional_variance(toy.motor, toy.sensors, k=10)
body, world = variance.body_world_variance(v_knn, toy.is_body)
print(f"mean kNN variance: body {body:.3f}, world {world:.3f}")

# %%
plt.figure(figsize=(5, 2.5))
plt.bar(range(6), v_knn.mean(0), color=np.where(toy.is_body, "tab:blue", "tab:orange"))
plt.xlabel("component (blue: body, orange: world)")
plt.ylabel("mean kNN variance")
plt.show()

# %% [markdown]
# ### Exercise 1
# Before running anything: what happens to the body's and the world's estimated variance when k is 2, 10, 100 and 1000? Then check.

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# for k in (2, 10, 100, 1000):
#     v = variance.knn_conditional_variance(toy.motor, toy.sensors, k=k)
#     print(k, np.round(variance.body_world_variance(v, toy.is_body), 4))
# ```
# The world stays near 1/12 (it does not depend on m at all). The body's variance grows with k: far neighbours have other
# postures, so the body's own motion leaks in. With k = 1000 of 2000 the "neighbourhood" is half the motor space and the body
# looks almost as variable as the world. Small k (2) is unbiased for the body but noisy for everything.
#
# </details>

# %% [markdown]
# ## 4. On Pepper's images
# The same estimate, component by component, on the lesson's training images (k = 5).

# %%
idx = np.flatnonzero(train_ds.body_mask().any((1, 2)))[:6]  # six samples where the arm is in view
var_maps = variance.knn_conditional_variance(train_ds.motor, train_ds.images, k=5, query=idx)
print("variance maps:", var_maps.shape, "(sample, height, width, RGB), in (image units in [0, 1])^2")

# %%
fig = lessons.image_grid(
    [
        ("image", train_ds.images[idx]),
        ("kNN Var(s|m)\n(mean RGB)", var_maps.mean(-1)),
        ("true body", train_ds.body_mask()[idx].astype(float)),
    ],
    vmax={"kNN Var(s|m)\n(mean RGB)": 0.08},
)

# %%
body, world = variance.body_world_variance(var_maps, train_ds.body_mask()[idx][..., None])
print(f"mean kNN variance: body {body:.3f}, world {world:.3f} ({len(train_ds)} training samples)")

# %% [markdown]
# How many samples you have matters a lot here. With the kit's 8000 training samples the body comes out clearly calmer
# (measured: body about 0.025, world about 0.065 at k = 5), though far from zero: in 4 dimensions the 5 nearest postures
# are still not the same posture, so the body's own motion leaks in, most at the arm's edges. With the 240-sample set that
# CI uses (`BODYIMAGE_FAST=1`) the neighbours are so far apart that body and world hardly differ — section 6b explains why.

# %% [markdown]
# ## 5. Symmetrising the implication
#
# Eq. 1 says *body ⇒ low variance*. To **find** the body we use *low variance ⇒ body*, i.e. a threshold $T$ on the variance.
# This is only right if nothing else has a low variance: the world must vary. The paper does exactly this, with the
# network's predicted error in place of the kNN variance (lessons 3–4).

# %%
T_var = 0.01
pred = variance.variance_mask(var_maps, T_var)
iou = metrics.mask_match(pred, train_ds.body_mask()[idx])
print(f"mask match (IoU) at T = {T_var}:", np.round(iou, 2))

# %% [markdown]
# ### Exercise 2
# Which threshold gives the best mean IoU on these six samples? Try a range of values.

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# true = train_ds.body_mask()[idx]
# for t in (0.002, 0.005, 0.01, 0.02, 0.04):
#     print(t, metrics.mask_match(variance.variance_mask(var_maps, t), true).mean().round(3))
# ```
# Too small a T keeps only the most stable components (the upper arm near the shoulder); too large a T lets in the
# calm parts of the world (uniform walls in some backgrounds). The best T sits between the two modes — lesson 4 finds it
# without ground truth, with a Gaussian mixture.
#
# </details>

# %% [markdown]
# ## 6. What breaks it
# ### 6a. A world that does not vary
# If the green wall were never replaced, the world would be as predictable as the body.

# %% tags=["nbval-check-output"]
flat = variance.toy_world(n=2000, n_motor=2, world="constant", seed=0)
v_flat = variance.knn_conditional_variance(flat.motor, flat.sensors, k=10)
body, world = variance.body_world_variance(v_flat, flat.is_body)
print(f"constant world: body {body:.3f}, world {world:.3f}")

# %% [markdown]
# The world now has **zero** variance, less than the body: the symmetrised rule calls the whole world "body". This is why the paper composites varied backgrounds (lesson 2).

# %% [markdown]
# ### 6b. Too few samples for the motor dimension
# The neighbourhood standing in for "the same m" grows like $n^{-1/d}$: with n fixed, more joints mean farther neighbours.

# %% tags=["nbval-check-output"]
dist = variance.knn_distance_vs_dimension(dims=(1, 2, 4, 8, 16), n=2000, k=10, seed=0)
sep = variance.separability_vs_dimension(dims=(1, 2, 4, 8, 16), n=2000, k=10, seed=0)
print("dimension          ", dist["dims"])
print("10th-NN distance   ", np.round(dist["mean_kth_distance"], 2))
print("body / world var.  ", np.round(sep["ratio"], 2))

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 2.8))
axes[0].plot(dist["dims"], dist["mean_kth_distance"], "o-")
axes[0].set(xlabel="motor dimension d", ylabel="distance to 10th neighbour", xscale="log")
axes[1].plot(sep["dims"], sep["ratio"], "o-")
axes[1].axhline(1, color="k", ls=":")
axes[1].set(xlabel="motor dimension d", ylabel="body / world variance", xscale="log")
fig.tight_layout()

# %% [markdown]
# ### Exercise 3
# In 8 dimensions, how many samples do you need for the body/world ratio to fall to what 4 dimensions gave with 2000?

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# for n in (2000, 8000, 32000):
#     print(n, np.round(variance.separability_vs_dimension(dims=(8,), n=n)["ratio"], 2))
# ```
# The ratio falls slowly: a 4-fold increase of n shrinks the neighbourhood only by 4^(1/8) ≈ 1.19 in 8 dimensions.
# This is the paper's "only theoretical limitation" (conclusion): the samples needed to estimate conditional statistics
# grow fast with the motor dimension. A network that generalises smoothly (lesson 3) needs fewer than a kNN estimate.
#
# </details>

# %% [markdown]
# ## Summary
# - Eq. 1: body components have (near) zero variance given the motor state; world components do not.
# - Reading it backwards (low variance ⇒ body) finds the body, but only if the world varies.
# - kNN in normalised motor space estimates Var(s_i | m) without revisiting postures; k trades noise against the body's own motion.
# - It degrades with the motor dimension for a fixed number of samples.
# - Next: lesson 2 builds the data; lesson 3 replaces kNN by a network that predicts the image and its own error.
