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
# # Lesson 2 — Making the data: Pepper, a green wall, and many backgrounds
#
# **Objectives.** After this lesson you can
# 1. describe the motor babbling (4 joints, uniform in the paper's ranges);
# 2. render Pepper's view of its arm with the exact body mask;
# 3. explain why the green wall is replaced by varied backgrounds, and check how variable they are;
# 4. follow one sample through compositing at 240×320 and area downsampling to 60×80, and read the ground-truth mask.
#
# **Estimated time:** 25 minutes.

# %% [markdown]
# ## 0. Setup

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import lessons

train_ds, test_ds = lessons.lesson_data()
from bodyimage_lite import backgrounds, dataset, figures
from bodyimage_lite.config import ARM, SCENE

# %% [markdown]
# ## 1. Motor babbling
# Each posture draws the four right-arm joints uniformly and independently in the paper's ranges (radians).

# %% tags=["nbval-check-output"]
for name, (lo, hi) in zip(ARM.joint_names, ARM.joint_ranges):
    print(f"{name:15s} [{lo:+.1f}, {hi:+.1f}] rad")

# %% tags=["nbval-check-output"]
rng = np.random.default_rng(0)
motor = ARM.sample(rng, 3)
print(np.round(motor, 3))

# %%
fig, axes = plt.subplots(1, 4, figsize=(11, 2.2), sharey=True)
for j, ax in enumerate(axes):
    ax.hist(train_ds.motor[:, j], bins=20, color="0.6")
    ax.set_title(ARM.joint_names[j], fontsize=9)
fig.tight_layout()

# %% [markdown]
# ## 2. The scene
# qibullet's Pepper, turned by yaw 1.25π, head pitched down and turned right towards the arm, the bottom camera at 320×240,
# and a green wall behind. Everything in view is either the wall or the arm; pybullet's segmentation buffer gives the body mask exactly.

# %%
from bodyimage_lite.scene import PepperScene

scene = PepperScene()
print(
    "head pitch, yaw:",
    SCENE.head_pitch,
    SCENE.head_yaw,
    "| camera",
    SCENE.camera_width,
    "x",
    SCENE.camera_height,
)

# %%
rest = ARM.denormalise(np.zeros(4))  # the middle of every range: the paper's reference posture
rgb, mask = scene.render(rest)
fig, axes = plt.subplots(1, 2, figsize=(7, 2.6))
for ax, img, title in (
    (axes[0], rgb, f"render at {np.round(rest, 2)}"),
    (axes[1], mask, f"body mask ({mask.mean():.1%} of pixels)"),
):
    ax.imshow(img, cmap="gray")
    ax.set_title(title, fontsize=9)

# %% [markdown]
# ### Exercise 1
# Find a posture in the ranges where the arm is completely out of view (about one posture in five).

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# rng = np.random.default_rng(1)
# for m in ARM.sample(rng, 30):
#     _, msk = scene.render(m)
#     if not msk.any():
#         print("out of view:", np.round(m, 2))
#         break
# ```
# The network must learn these too: an empty arm region is also a prediction (the paper's Fig. 4, last column).
#
# </details>

# %% [markdown]
# ## 3. Backgrounds
# The paper replaced the green by photos a real Pepper took in an office (not public). The kit draws from photographs shipped
# with installed packages (cropped, flipped, colour-jittered) and procedurally drawn rooms, half and half (`mixed`).

# %%
bgs = backgrounds.make_backgrounds("mixed")
rng = np.random.default_rng(2)
samples = np.stack([bgs(rng) for _ in range(6)])
fig = lessons.image_grid([("backgrounds", samples)])

# %% [markdown]
# Lesson 1 said the world must vary. How much does it, per component? (std over many backgrounds at 60×80.)

# %%
n_bg = 100 if lessons.is_fast() else 400
stack = np.stack([dataset.area_downsample(bgs(rng), (60, 80)) for _ in range(n_bg)]) / 255.0
fig = figures.background_stats_figure(stack)

# %% [markdown]
# A component whose background rarely changes would look "predictable" and be mistaken for body. The kit's developers saw it
# with only two photos: a flower in the middle of the frame came out as body. A large, varied pool keeps every std well above 0.15.

# %% [markdown]
# ## 4. Compositing and downsampling
# One sample: render, mask, background, composite at 240×320, then a box filter down to 60×80.

# %%
s = dataset.synthesize(scene, bgs, motor[0], np.random.default_rng(3))
fig = lessons.image_grid(
    [
        (
            "full size",
            np.stack(
                [
                    s["render"],
                    np.repeat(s["mask"][..., None] * 255, 3, -1).astype(np.uint8),
                    s["background"],
                    s["composite"],
                ]
            ),
        )
    ]
)

# %%
fig = lessons.image_grid(
    [
        (
            "60x80",
            np.stack([s["clean"] / 255.0, np.repeat(s["coverage"][..., None], 3, -1), s["image"] / 255.0]),
        )
    ]
)
print("clean = arm over green; coverage = body fraction per pixel; image = what the network must predict")

# %% [markdown]
# Area averaging keeps the edges honest: a pixel half covered by the arm is half arm, half background (so its value
# depends on the background: the edges are where the body is least predictable — remember this in lesson 5).
# The ground-truth mask is *coverage ≥ 0.5*.

# %%
partial = ((s["coverage"] > 0) & (s["coverage"] < 1)).sum()
print(f"body pixels (coverage >= 0.5): {(s['coverage'] >= 0.5).sum()}, partly covered edge pixels: {partial}")

# %% [markdown]
# ## 5. The data set (like the paper's Fig. 3)
# The arm on green, the background drawn for it, the composite, and the ground-truth mask.

# %%
fig = figures.dataset_figure(train_ds, n=6)

# %%
visible = train_ds.body_mask().any((1, 2))
print(
    f"{len(train_ds)} samples; arm visible in {visible.mean():.0%}; "
    f"body covers {train_ds.body_mask()[visible].mean():.1%} of the image when visible"
)

# %% [markdown]
# ### Exercise 2
# Which source is more variable per component: `photos` or `rooms`? Compare the median std of 100 backgrounds of each at 60×80.

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# for name in ("photos", "rooms"):
#     src, r = backgrounds.make_backgrounds(name), np.random.default_rng(0)
#     st = np.stack([dataset.area_downsample(src(r), (60, 80)) for _ in range(100)]) / 255.0
#     print(name, "median std", np.median(st.std(0)).round(3), "min std", st.std(0).min().round(3))
# ```
# Both vary a lot; rooms are more structured (a bright wall above a darker floor, like the paper's office images),
# photos add texture and colour. Mixing them gives both the paper's statistics and high per-pixel variance.
#
# </details>

# %%
scene.close()

# %% [markdown]
# ## Summary
# - Motor babbling: 4 joints, uniform, independent, in the paper's ranges.
# - pybullet renders the view and gives the exact body mask; the green wall is then replaced by a background.
# - Backgrounds must vary at every component, or parts of the world look like body.
# - Compositing happens at 240×320; area averaging to 60×80 makes edge pixels mixtures; the ground truth is coverage ≥ 0.5.
# - Make the full sets with `bodyimage generate --n 8000 --seed 0 --out data/pepper_train.npz` (and `--n 2000 --seed 1` for the test set).
