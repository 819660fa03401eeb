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
# 2. render Pepper's view of its arm with the exact body mask, and say why the arm is perfectly predictable from $\mathbf m$;
# 3. composite the arm over a background (Exercise 2.1), shrink 240×320 to 60×80 by block means (Exercise 2.2) and
#    make the ground-truth mask (Exercise 2.3), and check them against the kit's `dataset.synthesize`;
# 4. explain what area averaging does to the arm's outline, and how the authors' nearest-neighbour pipeline differs;
# 5. explain why the green wall is replaced by backgrounds that vary at every component.
#
# **Time:** about 31 minutes for a first reading, timed section by section ([how](../docs/teaching.md#how-the-lessons-were-timed)): 3 coding exercises, 3 Think! questions.
#
# **Prerequisites:** lesson 1 (Eq. 1: the world must vary); numpy (`np.where`, `reshape`, `mean` over axes).
#
# **Paper:** Laflaquière & Hafner (2019), Sec. III-A (data generation, Fig. 3) and Sec. II-A (the assumption that no
# sensory component mixes body and world). The authors' code: [docs/authors_pipeline.md](../docs/authors_pipeline.md).

# %% [markdown]
# ## 0. Setup
#
# *About 1 min; about 2 of 31 min by the end of this section.*

# %%
# %matplotlib inline
# Setup. With the environment variable BODYIMAGE_FAST=1, lesson_data() loads small sets
# (240 training, 120 test samples) so that the notebook runs in seconds; otherwise the kit's full sets.
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import analysis, backgrounds, checks, dataset, figures, lesson_setup, masks
from bodyimage_lite.config import ARM, SCENE
from bodyimage_lite.formatting import percent
from bodyimage_lite.scene import PepperScene
from bodyimage_lite.simulator import require_simulator

require_simulator("Lesson 02 (it renders Pepper)")  # where pybullet has no wheel: says what to do instead

lesson_setup.use_projector_style()  # 120 dpi, 12 pt: figures for a projector (figures/lesson.mplstyle)
train_ds, test_ds = lesson_setup.lesson_data()

# %% [markdown]
# ## 1. Motor babbling (Sec. III-A)
#
# *About 1 min; about 3 of 31 min by the end of this section.*
# Each posture draws the four right-arm joints uniformly and independently in the paper's ranges (radians).

# %% tags=["nbval-check-output"]
for name, (lo, hi) in zip(ARM.joint_names, ARM.joint_ranges):
    print(f"{name:15s} [{lo:+.1f}, {hi:+.1f}] rad")

# %% tags=["nbval-check-output"]
rng = np.random.default_rng(0)
motor = ARM.sample(rng, 3)
print(np.round(motor, 3))

# %%
fig, axes = plt.subplots(1, 4, figsize=(11, 2.3), sharey=True, layout="constrained")
for j, ax in enumerate(axes):
    ax.hist(train_ds.motor[:, j], bins=20, color="0.6")
    ax.set_title(ARM.joint_names[j])
    ax.set_xlabel("rad")
axes[0].set_ylabel("samples")
plt.show()

# %% [markdown]
# ## 2. The scene (Sec. III-A)
#
# *About 2 min; about 5 of 31 min by the end of this section.*
# qibullet's Pepper, turned by yaw 1.25π, head pitched and turned right towards the arm, the bottom camera at
# 320×240, and a green wall behind. Everything in view is either the wall or the arm; pybullet's segmentation buffer
# gives the body mask exactly. `scene.render(m)` sets the posture and returns the RGB frame and that mask.

# %%
scene = PepperScene()
print(
    f"head pitch {SCENE.head_pitch}, yaw {SCENE.head_yaw} rad; camera {SCENE.camera_width} x {SCENE.camera_height}"
)

# %%
posture = ARM.denormalise(np.zeros(4))  # the middle of every range: the paper's reference posture
render, mask = scene.render(posture)
fig = figures.panels_figure(
    [(f"render at {np.round(posture, 2)}", render), (f"body mask ({percent(mask.mean())} of pixels)", mask)]
)

# %% [markdown]
# The arm is drawn by pybullet's TinyRenderer with a fixed light, before any background is added. So its shading
# depends on the posture alone: the lighting of the background never changes the arm's appearance (the paper notes
# this for its compositing too, Sec. III-A). Render the same posture again, after another one:

# %% tags=["nbval-check-output"]
scene.render(ARM.denormalise(np.full(4, 0.3)))
again, mask_again = scene.render(posture)
print("same pixels:", np.array_equal(again, render), "| same mask:", np.array_equal(mask_again, mask))

# %% [markdown]
# Every body component is a fixed function of $\mathbf m$: here the arm is *perfectly* predictable, its
# $\mathrm{Var}(s_i \mid \mathbf m)$ exactly 0, the ideal case of Eq. 1. A real camera would add noise and changing light.

# %% [markdown]
# ## 3. Compositing (Sec. III-A, Fig. 3)
#
# *About 5 min; about 10 of 31 min by the end of this section.*
# The green wall is replaced by a background. The kit draws one from a mix of photographs and drawn rooms (section 6);
# here one, at the camera's 240×320:

# %%
bgs = backgrounds.make_backgrounds("mixed")
background = bgs(np.random.default_rng(3))
print("background:", background.shape, background.dtype)

# %% [markdown]
# ### Exercise 2.1: composite the arm over the background
# Write `composite(render, mask, background)`: the render's pixel where the mask is True (the arm), the background's
# pixel everywhere else. All (H, W, 3) uint8 images, the mask (H, W) bool; return uint8.
# Hint: the mask is (H, W), the images (H, W, 3): for numpy to broadcast them, the mask needs a colour axis too.

# %% tags=["solution"]
# Exercise 2.1: composite the arm over the background
import numpy as np


def composite(render, mask, background):
    """render (H, W, 3) uint8, mask (H, W) bool (True on the body), background (H, W, 3) uint8
    -> (H, W, 3) uint8: the render where mask is True, the background elsewhere.
    """
    return np.where(mask[..., None], render, background)


# %% tags=["nbval-check-output"]
checks.composite(composite)

# %% [markdown]
# Your function on the real render:

# %% tags=["nbval-check-output"]
full = composite(render, mask, background)
print(
    "the same as the kit's dataset.composite:",
    np.array_equal(full, dataset.composite(render, mask, background)),
)

# %%
fig = figures.panels_figure(
    [
        ("render (arm on green)", render),
        ("body mask", mask),
        ("background", background),
        ("your composite", full),
    ],
    cell=2.2,
)

# %% [markdown]
# ## 4. From 240×320 to 60×80 (Sec. III-A)
#
# *About 9 min; about 19 of 31 min by the end of this section.*
# The paper feeds the network 60×80 images. The kit composites at full size, then shrinks by 4 in each direction,
# each output pixel the **mean** of a 4×4 block of the camera's pixels (area averaging, a box filter).
#
# ### Exercise 2.2: area downsampling
# Write `area_downsample(image, factor)`: the mean of each factor × factor block, as floats.
# Shapes: (H, W, C) with H and W multiples of factor → (H / factor, W / factor, C).
# Hint: a reshape can give a block's rows and a block's columns axes of their own, keeping each block together;
# then average over those two axes.


# %% tags=["solution"]
# Exercise 2.2: area downsampling
def area_downsample(image, factor):
    """image (H, W, C) float or uint8, H and W multiples of factor -> (H / factor, W / factor, C) float64:
    each output pixel is the mean of its factor x factor block.
    """
    h, w = image.shape[:2]
    blocks = image.reshape(h // factor, factor, w // factor, factor, *image.shape[2:])
    return blocks.mean(axis=(1, 3))


# %% tags=["nbval-check-output"]
checks.area_downsample(area_downsample)

# %% [markdown]
# ### Exercise 2.3: the ground-truth mask
# At 60×80 a pixel may be partly arm. The kit calls it body when at least half of its 4×4 block is body.
# Write `ground_truth_mask(mask, factor)`: (H, W) bool → (H / factor, W / factor) bool.
# Hint: the fraction of body in a block is the mean of the mask over it (True counts 1): the same block reshape as
# in 2.2, without the colour axis (or reuse your 2.2 on the mask given a colour axis of length 1).


# %% tags=["solution"]
# Exercise 2.3: the ground-truth mask
def ground_truth_mask(mask, factor):
    """mask (H, W) bool at full resolution -> (H / factor, W / factor) bool:
    True where at least half of the factor x factor block is body.
    """
    h, w = mask.shape
    blocks = mask.reshape(h // factor, factor, w // factor, factor)
    coverage = blocks.mean(axis=(1, 3))  # the fraction of each block that is body
    return coverage >= 0.5


# %% tags=["nbval-check-output"]
checks.ground_truth_mask(ground_truth_mask)

# %% [markdown]
# Now the whole sample with your functions, against the kit's `dataset.synthesize` for the same posture and the same
# background (it draws the background from the same random stream):

# %% tags=["nbval-check-output"]
kit = dataset.synthesize(scene, bgs, posture, np.random.default_rng(3))
yours_image = area_downsample(full, 4)
yours_mask = ground_truth_mask(mask, 4)
print("same background:", np.array_equal(kit["background"], background))
print(
    f"image: yours {yours_image.shape} {yours_image.dtype}, the kit's {kit['image'].shape} {kit['image'].dtype}"
)
print(
    f"largest difference: {np.abs(yours_image - kit['image']).max():.1f} of 255 (the kit rounds to whole values)"
)
print(
    "ground truth the same as the kit's coverage >= 0.5:",
    np.array_equal(yours_mask, masks.true_mask(kit["coverage"])),
)

# %%
window = analysis.outline_window(kit["coverage"], size=(15, 20))
fig = figures.panels_figure(
    [
        ("yours: 2.1, then 2.2", yours_image / 255),
        ("dataset.synthesize", kit["image"]),
        ("yours: 2.3", yours_mask),
        ("coverage (kit)", kit["coverage"]),
    ],
    window=window,
    colorbars={"coverage (kit)": "fraction of the pixel that is arm"},
    cell=2.2,
)

# %% [markdown]
# ## 5. Mixed pixels, and the authors' pipeline (Sec. II-A, docs/authors_pipeline.md)
#
# *About 4 min; about 24 of 31 min by the end of this section.*
# Look at the zoom: along the arm's outline a 60×80 pixel averages arm and background pixels. Its value is partly
# the arm's and partly the background's. That breaks an assumption of the paper: that no sensory component is "due to
# a mixed contribution of the body and the environment" (Sec. II-A). The authors' own code did not mix: it resized
# with nearest neighbour (`cv2.INTER_NEAREST`, the top-left pixel of each 4×4 block) and composited at 60×80,
# replacing the exact green pixels. The kit does the same with `pipeline="paper"` in `dataset.synthesize` and
# `dataset.generate_arrays`. The same posture and background, both ways:

# %% tags=["nbval-check-output"]
paper = dataset.synthesize(scene, bgs, posture, np.random.default_rng(3), pipeline="paper")
for name, s in (("kit  ", kit), ("paper", paper)):
    partly = ((s["coverage"] > 0) & ~masks.fully_covered(s["coverage"])).sum()
    print(f"{name}: {partly:4d} mixed pixels, {masks.true_mask(s['coverage']).sum()} body pixels")
disagree = (masks.true_mask(kit["coverage"]) != masks.true_mask(paper["coverage"])).sum()
print(f"the two ground truths differ at {disagree} pixels, all on the outline")

# %%
fig = figures.panels_figure(
    [
        ('kit: area mean ("kit")', kit["image"]),
        ('authors: nearest ("paper")', paper["image"]),
        ("body mask (paper)", masks.true_mask(paper["coverage"])),
        ("coverage (kit)", kit["coverage"]),
    ],
    window=window,
    colorbars={"coverage (kit)": "fraction of the pixel that is arm"},
    cell=2.2,
)

# %% [markdown]
# The kit's default keeps area averaging: the images look like a real camera's (anti-aliased), and the ground truth
# comes from the exact segmentation. Nearest neighbour keeps every component pure (body or world, as Sec. II-A
# assumes) but gives a jagged outline whose pixels jump between arm and world as the arm moves.
#
# > **Think! 2.1** Under the kit's pipeline an outline pixel that is 30 % arm has the value 0.3 × arm + 0.7 × background.
# > Roughly what is its $\mathrm{Var}(s_i \mid \mathbf m)$, compared with a pure arm pixel and a pure world pixel? On
# > which side of the threshold will it tend to fall, and what does that do to the mask along the outline?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-21).

# %% [markdown]
# ## 6. Backgrounds (Sec. III-A)
#
# *About 5 min; about 29 of 31 min by the end of this section.*
# The paper replaced the green by photographs a real Pepper took in an office (not public). The kit draws from
# photographs shipped with installed packages (cropped, flipped, colour-jittered) and procedurally drawn rooms,
# half and half (`mixed`).

# %%
samples = np.stack([bgs(np.random.default_rng(10 + i)) for i in range(6)])
fig = figures.legible(figures.image_grid([("backgrounds", samples)], cell=(1.6, 1.2)))

# %% [markdown]
# Lesson 1 said the world must vary. How much does it, component by component? The standard deviation of every
# component over many backgrounds at 60×80:

# %%
n_bg = 100 if lesson_setup.is_fast() else 400
stack = backgrounds.background_samples("mixed", n=n_bg, seed=2)
fig = figures.legible(figures.background_stats_figure(stack))

# %% [markdown]
# > **Think! 2.2** Suppose the backgrounds were only two photographs (each used for half of the samples). What would
# > the kNN variance of lesson 1, or a network, find for the world's components, and what would the body mask look like?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-22).
# >
# > **Think! 2.3** Why is a high *average* variability of the backgrounds not enough: why must the background vary
# > at every single component? Think of a ceiling lamp that sits at the same place in most photographs.
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-23).

# %% [markdown]
# ## 7. The data set (like the paper's Fig. 3)
#
# *About 1 min; about 30 of 31 min by the end of this section.*
# The arm on green, the background drawn for it, the composite, and the ground-truth mask, for the lesson's training set.

# %%
fig = figures.legible(figures.dataset_figure(train_ds, dataset.drawn_backgrounds(train_ds, 6)))

# %%
visible = train_ds.true_mask().any((1, 2))
print(
    f"{len(train_ds)} samples; arm visible in {percent(visible.mean(), 0)}; "
    f"body covers {percent(train_ds.true_mask()[visible].mean())} of the image when visible"
)

# %%
scene.close()

# %% [markdown]
# ## Summary
#
# *About 1 min; about 31 min in all.*
# - Motor babbling (Sec. III-A): 4 joints, uniform and independent, in the paper's ranges.
# - pybullet renders the view with a fixed light and gives the exact body mask: the arm is a fixed function of $\mathbf m$.
# - Your `composite` pastes the arm over a background; your `area_downsample` and `ground_truth_mask` make the 60×80
#   image and its mask, the same as `dataset.synthesize` (up to rounding).
# - Area averaging mixes arm and background along the outline, against Sec. II-A's assumption; the authors'
#   nearest-neighbour pipeline (`pipeline="paper"`) keeps every component pure.
# - Backgrounds must vary at every component, or parts of the world look like body.
# - The full sets: `bodyimage generate --n 8000 --seed 0 --out data/pepper_train.npz` (and `--n 2000 --seed 1` for the
#   test set).
