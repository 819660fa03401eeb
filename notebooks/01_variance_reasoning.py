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
# 2. estimate the conditional variance $\mathrm{Var}(s_i \mid \mathbf m)$ from data with k nearest neighbours
#    (Exercise 1.1), and use it on a toy world and on Pepper's images;
# 3. turn a low variance into a body mask with a threshold (Exercise 1.2);
# 4. compute how fast the data needed grows with the number of joints (Exercise 1.3);
# 5. name two things that break the method: a world that does not vary, and too few samples for the motor dimension.
#
# **Time:** about 38 minutes for a first reading, timed section by section ([how](../docs/teaching.md#how-the-lessons-were-timed)): 3 coding exercises, 4 Think! questions.
#
# **Prerequisites:** numpy (broadcasting, `argsort`, `var`), what a variance and a conditional variance are.
# No neural network yet: that comes in lesson 3.
#
# **Paper:** Laflaquière & Hafner (2019), Sec. II-A (Eq. 1) and the conclusion (Sec. V).

# %% [markdown]
# ## 0. Setup
#
# *About 1 min; about 2 of 38 min by the end of this section.*
# The lesson's data sets: the kit's full ones when you made them, else small ones generated once (a minute or two).

# %%
# %matplotlib inline
# Setup. With the environment variable BODYIMAGE_FAST=1, lesson_data() loads small sets
# (240 training, 120 test samples) so that the notebook runs in seconds; otherwise the kit's full sets.
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import checks, figures, lesson_setup, metrics, variance
from bodyimage_lite.config import ARM
from bodyimage_lite.experiments import ceiling

lesson_setup.use_projector_style()  # 120 dpi, 12 pt: figures for a projector (figures/lesson.mplstyle)
train_ds, test_ds = lesson_setup.lesson_data()

# %% [markdown]
# ## 1. The hypothesis (Sec. II-A, Eq. 1)
#
# *About 1 min; about 3 of 38 min by the end of this section.*
#
# A motor state $\mathbf m$ (4 joint angles) and a sensory state $\mathbf s$ (an image; each R, G and B value of each
# pixel is one component $s_i$). If component $s_i$ shows the body, it is a fixed function of $\mathbf m$; if it shows
# the world, it changes with the world:
#
# $$s_i \in \mathcal B_{\mathbf m} \Rightarrow \mathrm{Var}(s_i \mid \mathbf m) \to 0, \qquad s_i \in \overline{\mathcal B_{\mathbf m}} \Rightarrow \mathrm{Var}(s_i \mid \mathbf m) \to \epsilon \gg 0.$$
#
# The agent does not know $\mathcal B$. It can only measure variances, so it reads the arrows backwards
# ("symmetrising the implication", Sec. II-A): *low variance $\Rightarrow$ body*.

# %% [markdown]
# ## 2. A toy world
#
# *About 1 min; about 4 of 38 min by the end of this section.*
# Two joints, three body components and three world components (uniform random in [0, 1]). Body component $j$ is a
# smooth function of $\mathbf m$: $s_j = 0.5 + 0.5 \sin(3\, \mathbf u_j \cdot \mathbf m + \varphi_j)$, with a fixed random
# unit direction $\mathbf u_j$ and phase $\varphi_j$ (`variance.body_function`): as $\mathbf m$ moves over $[-1, 1]^2$
# it sweeps most of [0, 1], more than once.

# %%
toy = variance.toy_world(n=2000, n_motor=2, n_body=3, n_world=3, seed=0)
print("motor", toy.motor.shape, "sensors", toy.sensors.shape, "body components:", toy.is_body)

# %%
fig, axes = plt.subplots(1, 2, figsize=(8, 2.8), sharey=True, layout="constrained")
for ax, i, name in zip(axes, (0, 3), ("body component 0", "world component 3")):
    ax.scatter(toy.motor[:, 0], toy.sensors[:, i], s=2, alpha=0.4)
    ax.set_title(name)
    ax.set_xlabel("m_1 (the other joint varies too)")
axes[0].set_ylabel("s_i")
plt.show()

# %% [markdown]
# In a simulation we may revisit **one** motor state many times: that is Eq. 1 measured directly.
# The world's variance is that of a uniform value, 1/12 ≈ 0.083.

# %% tags=["nbval-check-output"]
v_direct = variance.repeated_variance(toy, motor=[0.3, -0.2], n_repeats=1000, seed=0)
print("Var(s_i | m) at m = (0.3, -0.2):", np.round(v_direct, 3))
print("1/12 =", round(variance.UNIFORM_VARIANCE, 3))

# %% [markdown]
# ## 3. Without revisiting: k nearest neighbours (Eq. 1 from data)
#
# *About 15 min; about 19 of 38 min by the end of this section.*
#
# A robot never meets exactly the same $\mathbf m$ twice. Instead, for each sample take the $k$ samples whose motor
# states are nearest (Euclidean distance, each joint normalised to [-1, 1]) and treat them as "the same $\mathbf m$".
# The variance of a component over them estimates $\mathrm{Var}(s_i \mid \mathbf m)$.
#
# ### Exercise 1.1: the kNN conditional variance
# Write `knn_variance(motor, sensors, k)`: for every sample, find its k nearest samples in motor space (the sample
# itself is one of them: its distance to itself is 0), and return the sample variance (`ddof=1`) of each sensor
# component over those k samples. Shapes: motor (N, d), sensors (N, S) → (N, S).
# Hint: from the distances between all pairs of motor states, find *which* samples are nearest to each one
# (their indices, not their distances); their sensor values make an (N, k, S) array.

# %% tags=["solution"]
# Exercise 1.1: the kNN conditional variance
import numpy as np


def knn_variance(motor, sensors, k):
    """motor (N, d) float in [-1, 1], sensors (N, S) float, k int -> (N, S) float.

    The sample variance (ddof=1) of each sensor component over the k nearest samples in motor
    space (Euclidean distance), each sample counting itself as one of its k neighbours.
    """
    dist = np.linalg.norm(motor[:, None, :] - motor[None, :, :], axis=-1)  # (N, N)
    neighbours = np.argsort(dist, axis=1, kind="stable")[:, :k]  # (N, k), each sample first
    return sensors[neighbours].var(axis=1, ddof=1)  # (N, k, S) -> (N, S)


# %% tags=["nbval-check-output"]
checks.knn_variance(knn_variance)

# %% [markdown]
# Your estimate on the toy world, k = 10: one variance per sample and component; here their mean per component.

# %% tags=["nbval-check-output"]
v_toy = knn_variance(toy.motor, toy.sensors, k=10)
body, world = variance.body_world_variance(v_toy, toy.is_body)
print("estimate:", v_toy.shape, f"| mean kNN variance: body {body:.3f}, world {world:.3f}")

# %%
fig, ax = plt.subplots(figsize=(5, 2.6), layout="constrained")
ax.bar(range(6), v_toy.mean(0), color=np.where(toy.is_body, "tab:blue", "tab:orange"))
ax.axhline(variance.UNIFORM_VARIANCE, color="k", ls=":")
ax.set(xlabel="component (blue: body, orange: world)", ylabel="mean kNN variance", title="k = 10")
plt.show()

# %% [markdown]
# ### 3.1 How many neighbours?
# The same estimate with k from 2 to 1000 (of 2000 samples), with your function.

# %%
ks = [2, 5, 10, 30, 100, 300, 1000]
by_k = np.array(
    [variance.body_world_variance(knn_variance(toy.motor, toy.sensors, k), toy.is_body) for k in ks]
)
fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
ax.plot(ks, by_k[:, 0], "o-", label="body components")
ax.plot(ks, by_k[:, 1], "s-", label="world components")
ax.axhline(variance.UNIFORM_VARIANCE, color="k", ls=":", label="1/12")
ax.set(xscale="log", xlabel="k (neighbours)", ylabel="mean kNN variance")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1))
plt.show()

# %% [markdown]
# **About small k.** The `ddof=1` sample variance is unbiased when its values are independent draws from *one*
# distribution. The k neighbours are not draws at one motor state: they are k different postures near $\mathbf m$.
# For a world component that does not matter (the world does not depend on $\mathbf m$). For a body component the
# estimate also contains how much the body itself changes between those postures: the body's motion between
# neighbours. k = 2 keeps that motion smallest, but even then the estimate is biased upwards (it is 0 only if the
# two postures coincide), and from only two values it is very noisy, for the world as much as for the body.
#
# > **Think! 1.1** The world's estimate stays near 1/12 for every k, but the body's grows with k, and at k = 1000 it
# > is above the world's. Why does it grow? What value does it approach when k reaches all 2000 samples, and why can
# > that be larger than 1/12?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-11).

# %% [markdown]
# ### 3.2 On Pepper's images
# The same estimate, with your function, for six training images in which the arm covers at least 5 % of the view
# (k = 5). Each image has 60 × 80 × 3 = 14,400 components. To keep it small, each image's 200 nearest postures are
# looked up first (`variance.local_knn_variance`); its 5 nearest among all training samples are among those 200, so
# your function, run on the 200, gives the same answer as over the whole set.

# %%
true_all = train_ds.true_mask()
idx = np.flatnonzero(true_all.mean((1, 2)) > 0.05)[:6]
var_maps = variance.local_knn_variance(
    knn_variance, train_ds.motor, train_ds.images, k=5, query=idx, ranges=ARM.joint_ranges
)
true_mask = true_all[idx]
print("variance maps:", var_maps.shape, "(sample, height, width, RGB), in (image units in [0, 1])^2")

# %%
fig = figures.variance_maps_figure(train_ds.images[idx], var_maps, true_mask, vmax=0.08)

# %%
body, world = variance.body_world_variance(var_maps, true_mask[..., None])
print(f"{len(train_ds)} training samples, k = 5: mean kNN variance body {body:.3f}, world {world:.3f}")

# %% [markdown]
# The separation needs many samples. With the kit's 8000 training samples the arm shows up as a calm (dark) region
# (for these six images: body about 0.04, world about 0.07 at k = 5), though far from zero: in 4 dimensions the
# 5 nearest postures are still not the same posture, so the body's own motion leaks in. With only a few hundred
# samples the nearest postures are so far apart that body and world hardly differ. Section 5.2 says why.
#
# > **Think! 1.2** In the variance maps the arm is calmest inside and brighter along its outline. Give two reasons
# > why the outline is less predictable than the inside of the arm.
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-12).

# %% [markdown]
# ### 3.3 The exact answer: revisit the posture
# A simulator can do what a robot cannot: return to exactly the same posture and look again. Render each of the six
# postures once, composite it with many backgrounds (drawn as the data set draws them), and take the variance over
# those images: that is Var(s_i | m) itself, with no neighbour's motion mixed in (`ceiling.revisit`, about a second a
# posture). The row "exact variance" is on the same colour scale as the kNN row above it.

# %%
exact = ceiling.revisit(train_ds.motor[idx], k=16 if lesson_setup.is_fast() else 64, progress=False)
fig = figures.variance_maps_figure(
    train_ds.images[idx], var_maps, true_mask, vmax=0.08, exact_maps=exact["variance"]
)
body_x, world_x = variance.body_world_variance(exact["variance"], true_mask[..., None])
print(
    f"exact (revisited) variance: body {body_x:.4f}, world {world_x:.3f}; kNN: body {body:.3f}, world {world:.3f}"
)

# %% [markdown]
# Inside the arm the exact variance is zero: the same posture draws the same pixels under any background, so those
# components are perfectly predictable from m. What is left of the body's variance sits on its outline, where a
# 60 × 80 pixel mixes arm and background. So the kNN estimate's calm-but-not-zero arm (about 0.04) is the neighbours'
# motion, not the body; and the world's exact variance is the backgrounds' own, what the network's error branch has to
# learn to predict. (The same revisiting gives the best mask any network could reach: `bodyimage ceiling`, lesson 5.)

# %% [markdown]
# ## 4. Symmetrising the implication (Sec. II-A)
#
# *About 7 min; about 26 of 38 min by the end of this section.*
#
# Eq. 1 says *body ⇒ low variance*. To **find** the body we use *low variance ⇒ body*: a threshold $T$ on the
# variance. The paper does exactly this, with the network's predicted error in place of the kNN variance (lessons 3–4).
#
# ### Exercise 1.2: body from variance
# Write `body_from_variance(variance, threshold)`: average each component's conditional variance over the N samples
# and call it body where that mean is at most the threshold. Shapes: (N, S) → (S,) bool.


# %% tags=["solution"]
# Exercise 1.2: body from variance
def body_from_variance(variance, threshold):
    """variance (N, S) float, threshold float -> (S,) bool.

    A component is body where its conditional variance, averaged over the N samples, is <= threshold.
    """
    return variance.mean(axis=0) <= threshold


# %% tags=["nbval-check-output"]
checks.body_from_variance(body_from_variance)

# %% [markdown]
# On the toy world the components are the same at every posture, so averaging over all samples is right:

# %% tags=["nbval-check-output"]
T_toy = 0.02
print("body by variance:", body_from_variance(v_toy, T_toy))
print("truly body:      ", toy.is_body)

# %% [markdown]
# In an image the arm moves: a pixel is body in one posture and world in another. So on images we apply the rule to
# one posture at a time (N = 1: that posture's variance map), which gives a mask per image like the paper's, and score
# it against the true body with the mask match (IoU, paper Eq. 5; R, G and B count as separate components).


# %%
def masks_at(T):
    """Your rule on each image's variance map (one posture at a time): (6, 60, 80, 3) bool."""
    return np.stack([body_from_variance(v.reshape(1, -1), T).reshape(v.shape) for v in var_maps])


T_img = 0.02
iou = metrics.mask_match(masks_at(T_img), true_mask)
fig = figures.agreement_figure(true_mask, masks_at(T_img), titles=[f"IoU {x:.2f}" for x in iou])
print(f"T = {T_img}: mean mask match (IoU) {iou.mean():.2f}")

# %% [markdown]
# Which threshold is best on these six images? The mean IoU for a range of T:

# %%
thresholds = np.linspace(0.002, 0.07, 35)
mean_iou = [metrics.mask_match(masks_at(t), true_mask).mean() for t in thresholds]
best = thresholds[int(np.argmax(mean_iou))]
fig, ax = plt.subplots(figsize=(5.5, 2.8), layout="constrained")
ax.plot(thresholds, mean_iou, "o-", ms=3)
ax.axvline(best, color="r", ls=":")
ax.set(xlabel="threshold T on the kNN variance", ylabel="mean IoU (6 images)")
plt.show()
print(f"best T here: {best:.3f}, mean IoU {max(mean_iou):.2f}")

# %% [markdown]
# Too small a T keeps only the calmest components; too large a T lets in the parts of the world where the five
# neighbours' backgrounds happened to agree (smooth backgrounds agree over whole regions). The mask is rough: five
# neighbours give a noisy variance per component, and this T was chosen by looking at the true body, which the robot
# cannot do. Lesson 3 replaces the kNN estimate by a network that predicts its own error, and lesson 4 places T
# between the two modes of that error without any ground truth.

# %% [markdown]
# ## 5. What breaks it
#
# *About 11 min; about 37 of 38 min by the end of this section.*
# ### 5.1 A world that does not vary (Sec. II-A: "an environment which exhibits a sufficient amount of variability")
#
# > **Think! 1.3** Before you run the next cell: if the green wall were never replaced (a static world), which
# > components would your `body_from_variance` call body at T = 0.02? Which half of Eq. 1 still holds, and which
# > step of the method fails?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-13).

# %% tags=["nbval-check-output"]
flat = variance.toy_world(n=2000, n_motor=2, world="constant", seed=0)
v_flat = knn_variance(flat.motor, flat.sensors, k=10)
body, world = variance.body_world_variance(v_flat, flat.is_body)
print(f"static world: mean kNN variance body {body:.3f}, world {world:.3f}")
print("body by variance:", body_from_variance(v_flat, T_toy))
print("truly body:      ", flat.is_body)

# %% [markdown]
# This is why the paper replaces the green wall by varied backgrounds (lesson 2).
#
# ### 5.2 Too few samples for the motor dimension (Sec. V)
# The neighbourhood that stands in for "the same $\mathbf m$" shrinks like $n^{-1/d}$: with n fixed, more joints mean
# farther neighbours, and the body's own motion fills its estimate. On the toy world with 2000 samples:

# %% tags=["nbval-check-output"]
dist = variance.knn_distance_vs_dimension(dims=(1, 2, 4, 8, 16), n=2000, k=10, seed=0)
sep = variance.separability_vs_dimension(dims=(1, 2, 4, 8, 16), n=2000, k=10, seed=0)
print("dimension          ", dist["dims"])
print("10th-NN distance   ", np.round(dist["mean_kth_distance"], 2))
print("body / world var.  ", np.round(sep["ratio"], 2))

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 2.9), layout="constrained")
axes[0].plot(dist["dims"], dist["mean_kth_distance"], "o-")
axes[0].set(xlabel="motor dimension d", ylabel="distance to 10th neighbour", xscale="log")
axes[1].plot(sep["dims"], sep["ratio"], "o-")
axes[1].axhline(1, color="k", ls=":")
axes[1].set(xlabel="motor dimension d", ylabel="body / world variance", xscale="log")
plt.show()

# %% [markdown]
# ### Exercise 1.3: samples needed
# In a unit cube the distance to the k-th nearest of n uniform samples scales like $n^{-1/d}$. Write
# `samples_needed(n_ref, d_ref, d)`: how many samples in d dimensions keep the neighbour distance that n_ref samples
# give in d_ref dimensions? (Set $n^{-1/d} = n_{ref}^{-1/d_{ref}}$ and solve for n.)


# %% tags=["solution"]
# Exercise 1.3: samples needed
def samples_needed(n_ref, d_ref, d):
    """The number of samples (float) that keeps the kNN distance of n_ref samples in d_ref dimensions
    when there are d dimensions; the kNN distance in a unit cube scales as n ** (-1 / d).
    """
    return n_ref ** (d / d_ref)


# %% tags=["nbval-check-output"]
checks.samples_needed(samples_needed)

# %% [markdown]
# The paper's arm has 4 joints and 8000 training samples. Add the head's two joints (the conclusion's suggested
# extension) and you have 6:

# %% tags=["nbval-check-output"]
print(f"samples needed at 6 motor dimensions to match 8000 at 4: {samples_needed(8000, 4, 6):,.0f}")

# %%
dims = np.arange(1, 11)
fig, ax = plt.subplots(figsize=(5.5, 2.9), layout="constrained")
ax.semilogy(dims, [samples_needed(8000, 4, d) for d in dims], "o-")
ax.semilogy(6, samples_needed(8000, 4, 6), "r*", ms=14, label="arm + head: 6 joints")
ax.axhline(8000, color="k", ls=":")
ax.legend(loc="upper left")
ax.set(xlabel="motor dimension d", ylabel="samples needed", title="to match 8000 samples at d = 4")
plt.show()

# %% [markdown]
# Does it hold? The 10th-neighbour distance with 2000 samples at d = 4, with 2000 at d = 6, and with your
# `samples_needed(2000, 4, 6)` at d = 6:

# %% tags=["nbval-check-output"]
n6 = round(samples_needed(2000, 4, 6))
for d, n in ((4, 2000), (6, 2000), (6, n6)):
    kth = variance.knn_distance_vs_dimension(dims=(d,), n=n, k=10, seed=0)["mean_kth_distance"][0]
    print(f"d = {d}, n = {n:6,d}: 10th-NN distance {kth:.2f}")

# %% [markdown]
# > **Think! 1.4** The paper's conclusion calls the number of samples "the only theoretical limitation" of extending
# > the method to more joints. Lesson 3's network learns from the same 8000 samples as the kNN estimate. Why may a
# > network need far fewer samples than kNN for the same number of joints, and what must be true of the body for that
# > to work?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-14).

# %% [markdown]
# ## Summary
#
# *About 1 min; about 38 min in all.*
# - Eq. 1 (Sec. II-A): body components have (near) zero variance given the motor state; world components do not.
# - A kNN estimate (your `knn_variance`) measures it without revisiting postures; k trades noise against the body's
#   own motion between neighbours, which biases the body's estimate upwards for every k.
# - Reading Eq. 1 backwards (your `body_from_variance`, low variance ⇒ body) finds the body, but only if the world varies.
# - The samples needed grow as $n_{ref}^{d/d_{ref}}$ (your `samples_needed`): about 716,000 at 6 joints to match
#   8000 at 4. On real images the separation already needs thousands of samples.
# - Next: lesson 2 builds the data; lesson 3 replaces kNN by a network that predicts the image and its own error.
