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
# # Lesson 7 — What counts as body? A held tool, a distractor, a changing light
#
# Beyond Laflaquière & Hafner (2019): the paper defines the body as what the motor state predicts (Sec. II-A,
# Eq. 1) and leaves open whether lighting that changes the arm's appearance breaks the method (Sec. V).
# Developmental robotics asks two more questions this method answers directly: does a tool held in the hand
# join the body image (as in Maravita and Iriki's monkeys), and does something that moves in view, but not by
# the robot's command, stay world?
#
# **Objectives.** After this lesson you can
# 1. predict, from Eq. 1 alone, what the method will call body in a new scene, and check your prediction;
# 2. measure how much of an object the body mask takes (Exercise 7.1);
# 3. find the samples where a distractor touches the arm and see what the mask does there (Exercise 7.2);
# 4. read what a network draws at an object's pixels (ŝ and ê there) to tell "not body" from "not learnt yet";
# 5. read a model's error histograms over arm and world pixels, and say why light that m does not predict
#    leaves no body mode;
# 6. say the limit of reading Eq. 1 backwards: anything the motor state predicts becomes body.
#
# **Time:** about 33 minutes for a first reading, timed section by section ([how](../docs/teaching.md#how-the-lessons-were-timed)): 2 coding exercises, 4 Think! questions.
#
# **Prerequisites.** Lessons 1 (Eq. 1), 4 (the threshold T) and 5 (mask match). The scenarios are described in
# `docs/scenarios.md`.

# %% [markdown]
# ## 0. Setup
#
# *About 2 min; about 3 of 33 min by the end of this section.*
# Models shipped with the kit, each trained by the kit on its own scenario (`data/pretrained/scenarios/`),
# and test samples of each scenario (seed 1, a seed their training never saw), made once and reused. The tool
# and the distractor models are loaded now; the lighting model in section 4, after you have predicted what it
# does. Every scenario's test set has the same postures for a seed: only the scene around the arm differs.

# %%
# %matplotlib inline
# With BODYIMAGE_FAST=1 each scenario's test set has 120 samples instead of 600; the models are the same.
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import checks, evaluation, figures, lesson_setup, masks, metrics, threshold
from bodyimage_lite.formatting import mean_std, percent

lesson_setup.use_projector_style()  # 120 dpi, 12 pt: figures for a projector (figures/lesson.mplstyle)
tool_net, tool_T, tool_ds = lesson_setup.scenario_lesson("tool")
dis_net, dis_T, dis_ds = lesson_setup.scenario_lesson("distractor")

# %% [markdown]
# ## 1. Think first
#
# *About 2 min; about 6 of 33 min by the end of this section.*
#
# > **Think! 7.1.** Write down, before you look further, what you expect the method to call body in each scene,
# > and why, using only Eq. 1 ("a sensory component belongs to the body if its conditional variance given the
# > motor state is small"):
# > (a) Pepper holds a 25 cm stick that continues its forearm;
# > (b) a ball and a box float in front of the camera at random places, whatever the arm does;
# > (c) the light's direction and colour change from image to image.
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-71).

# %% [markdown]
# ## 2. The held tool
#
# *About 12 min; about 17 of 33 min by the end of this section.*
#
# The stick is placed every posture by the hand's forward kinematics: where it is in the image is a function of
# the motor state m, exactly like the arm. Its pixels are *not* body in the ground truth (that is the robot's
# segmentation), so the kit stores them apart: `tool_ds.extra_coverage["tool"]`, the share of each 60x80 pixel
# the stick covers.

# %%
scores = evaluation.score_model(tool_net, tool_T, tool_ds)
in_view = np.argsort(-tool_ds.extra_coverage["tool"].sum((1, 2)))[:6]  # the six with the most tool in view
tool_in_view = masks.object_pixels(tool_ds.extra_coverage["tool"][in_view])  # (6, 60, 80) bool
tool_pixels = np.repeat(tool_in_view[..., None], 3, -1).astype(np.float32)
fig = figures.image_grid(
    [
        ("image", tool_ds.images[in_view]),
        ("tool pixels", tool_pixels),
        ("body mask\nê ≤ T", scores.pred_mask[in_view].astype(np.float32)),
        ("masked ŝ", masks.masked_on_white(scores.s_hat[in_view], scores.pred_mask[in_view])),
    ],
    cell=(1.8, 1.4),
)
figures.legible(fig)
plt.show()

# %% [markdown]
# ### Exercise 7.1: how much of the tool does the body mask take?
# Count as in the mask match (Eq. 5): R, G and B are separate components, and an object pixel is one the object
# covers at least half of.

# %% tags=["solution"]
# Exercise 7.1: the share of an object's components inside the body mask
import numpy as np


def object_share(pred_mask, object_coverage):
    """pred_mask (N, h, w, 3) bool, object_coverage (N, h, w) float in [0, 1] -> float: the share of
    the object's components (pixels at least half covered, x 3 channels) that pred_mask calls body,
    counted over all N samples together (one division, not a mean of per-sample shares)."""
    obj = np.broadcast_to((object_coverage >= 0.5)[..., None], pred_mask.shape)
    return float((obj & pred_mask).sum() / obj.sum())


# %%
checks.object_share(object_share)

# %% [markdown]
# Now on the shipped tool model, beside the arm's own mask match (the kit's `bodyimage evaluate` reports the
# same measures on the 2000-sample test set: see the scenario table in docs/scenarios.md):

# %%
tool_share = object_share(scores.pred_mask, tool_ds.extra_coverage["tool"])
print(f"tool components inside the body mask: {percent(tool_share)}")
print(f"the arm's mask match: {mean_std(scores.mask_match.mean(), scores.mask_match.std())}")

# %% [markdown]
# Look at the numbers before reading on: the arm is learnt; of the stick, most is in the mask, but not all.
# Is the rest of the stick *not body*, or *not learnt yet*? The network tells you if you look at what it draws
# there. Below, for the six samples above: the predicted image ŝ, the predicted error ê (the mean over R, G, B;
# yellow is 0.2 and above), and the stick's pixels in the body mask (green: in the mask, red: left out; grey:
# the rest of the mask). Then the mean ŝ and ê over the pixels the stick covers wholly, beside the arm's and the
# world's (the world's ŝ is what the network draws where it cannot predict: the backgrounds' mean).

# %%
stick_cov = tool_ds.extra_coverage["tool"]


def stick_in_mask(pred_mask, coverage):
    """An RGB image: the body mask in grey, the stick's pixels green where it takes them, red where not."""
    body, stick = pred_mask.any(-1), masks.object_pixels(coverage)
    rgb = np.repeat(0.35 * body[..., None], 3, -1).astype(np.float32)
    rgb[stick & body] = (0.2, 0.9, 0.2)
    rgb[stick & ~body] = (0.9, 0.2, 0.2)
    return rgb


fig = figures.image_grid(
    [
        ("image", tool_ds.images[in_view]),
        ("predicted ŝ", np.clip(scores.s_hat[in_view], 0, 1)),
        ("predicted\nerror ê", scores.e_hat[in_view].mean(-1)),
        ("the stick\nin the mask", stick_in_mask(scores.pred_mask[in_view], stick_cov[in_view])),
    ],
    vmax={"predicted\nerror ê": 0.2},
    cell=(1.8, 1.4),
)
figures.legible(fig)
plt.show()

image = tool_ds.images.astype(np.float32) / 255
places = {
    "stick": masks.fully_covered(stick_cov),
    "arm": masks.fully_covered(tool_ds.coverage),
    "world": (tool_ds.coverage == 0) & (stick_cov == 0),
}
print(f"T = {tool_T:.3f}")
for name, where in places.items():
    s_hat, truth = scores.s_hat[where], image[where]
    print(
        f"{name:>5}: ŝ RGB {np.round(s_hat.mean(0), 2)}, the image {np.round(truth.mean(0), 2)}; true error "
        f"|ŝ - s| {np.abs(s_hat - truth).mean():.3f}, predicted error ê {scores.e_hat[where].mean():.3f}"
    )

# %% [markdown]
# At the stick's pixels ŝ is close to the stick's orange, so the true error there is near the arm's, far
# below the world's, and ê, which learns that error, is below T on average: the stick is in the mask, but for
# its far tip and its outline (red in the figure), where the network's drawing is still soft. That is a stick
# being learnt, late, not a stick the method calls world.
#
# How do we know it is *late*? The shipped tool model was trained in three stages (`data/pretrained/README.md`),
# each started from the weights of the one before (`bodyimage train ... --start-from`): the whole quick profile
# of then (`quick32`: 11,000 iterations of 32, 352 k images), then 15,000 iterations more (480 k images), then
# 40,000 more (1.28 M images). All three are shipped and scored on a validation set of the tool scene (seed 2: neither the
# training nor the test seed). Here they are:

# %%
stages = lesson_setup.training_stages("tool")
for row in stages:
    print(
        f"{row['stage']:>8}: {row['images'] // 1000} k images, T = {row['threshold']:.3f}, stick in the mask "
        f"{percent(row['object_share'])}, arm mask match {percent(row['mask_match'])}"
    )
figures.training_stages_figure(stages, "stick")
plt.show()

# %% [markdown]
# The arm hardly changes between the stages; the stick's share in the body mask rises with each one, from a
# sixth to nearly three quarters. The network draws the big forearm first, then the hand, and thin, small
# things last (the stick is in view in about half the images and then covers some 80 pixels against the arm's
# 760; lesson 05 found the same order for small arms). The first stick the kit tried was thinner still (1.2 cm);
# after the `quick32` profile ŝ at its pixels was the backgrounds' grey and 6.6 % of it was in the mask
# (`docs/scenarios.md`).
#
# Eq. 1 says nothing about *when*: the stick's pixels are as predictable from m as the hand's, so their
# conditional variance is as small, and a network trained long enough takes the stick into the body mask, as
# tool use extends a monkey's body schema (Maravita and Iriki). `data/pretrained/README.md` has the commands of
# all three stages, to run a fourth one yourself.
#
# > **Think! 7.1b.** The paper's schedule is 5 M images, about 2.4 times what the shipped tool model has seen.
# > Sketch where you expect the orange line to be at 5 M, and what would make you doubt Eq. 1 if it were flat
# > from here on.
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-71b).

# %% [markdown]
# ## 3. The distractor
#
# *About 8 min; about 25 of 33 min by the end of this section.*
#
# A ball and a box float 0.35-0.6 m in front of the camera at poses drawn independently of m. Their colours are
# fixed; where they are is not predictable from the motor state.

# %%
dscores = evaluation.score_model(dis_net, dis_T, dis_ds)
dis_cov = dis_ds.extra_coverage["distractor"]
print(f"distractor components inside the body mask: {percent(object_share(dscores.pred_mask, dis_cov))}")
print(f"the arm's mask match: {mean_std(dscores.mask_match.mean(), dscores.mask_match.std())}")

# %% [markdown]
# > **Think! 7.2.** The distractor hides the arm at times. What does the body mask do where the arm is hidden:
# > does it follow the image (the arm is not visible there) or the motor state (the arm is there, behind the
# > ball)? Predict first, then run the next exercise.
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-72).

# %% [markdown]
# ### Exercise 7.2: where does the distractor touch the arm?
# A sample "touches" when some distractor pixel is an arm pixel or one of its four neighbours.

# %% tags=["solution"]
# Exercise 7.2: the samples where an object touches the arm
import numpy as np
from scipy import ndimage


def touching_samples(arm_coverage, object_coverage):
    """(N, h, w) float each -> (N,) bool: samples where some object pixel (coverage > 0) is an arm
    pixel (coverage > 0) or one of its 4 neighbours (up, down, left, right)."""
    four = ndimage.generate_binary_structure(2, 1)[None]
    return ((object_coverage > 0) & ndimage.binary_dilation(arm_coverage > 0, four)).any((1, 2))


# %%
checks.touching_samples(touching_samples)

# %%
touch = touching_samples(dis_ds.coverage, dis_cov)
print(f"{touch.sum()} of {len(touch)} test samples have the distractor touching the arm")
apart = ~touch & dscores.arm_visible
print(f"mask match where it touches: {percent(dscores.mask_match[touch].mean())}")
print(f"mask match, arm in view and untouched: {percent(dscores.mask_match[apart].mean())}")
pick = np.argsort(-(touch * dis_cov.sum((1, 2))))[:6]  # touching samples first, most distractor first
# predicted body where the distractor is
hidden = (dscores.pred_mask.any(-1) & masks.object_pixels(dis_cov))[pick]
fig = figures.image_grid(
    [
        ("image", dis_ds.images[pick]),
        ("true arm\n(visible part)", dscores.true_mask[pick].astype(np.float32)),
        ("body mask", dscores.pred_mask[pick].astype(np.float32)),
        ("mask on the\ndistractor", hidden.astype(np.float32)),
    ],
    cell=(1.8, 1.4),
)
figures.legible(fig)
plt.show()

# %% [markdown]
# The distractor stays world: almost none of its components are in the mask. Where it touches the arm, compare
# the mask match with the samples whose arm is in view and untouched (the printout above; the samples without
# an arm in view score 1 when the mask is empty, so they are not a fair comparison). The network predicts
# from m alone: where the arm would be, it predicts the arm, whatever hides it, so the last row shows how much
# of the mask lies on the distractor itself, over the hidden arm. The ground truth is the visible arm only, so
# those components count as "extra".

# %% [markdown]
# ## 4. A changing light
#
# *About 6 min; about 31 of 33 min by the end of this section.*
#
# Under the `lighting` scenario the light's direction, colour and coefficients are drawn per sample: the arm's
# own pixels now vary with something m does not predict. Here is one posture under six lights (the mask is the
# same, the appearance is not):

# %%
from bodyimage_lite.dataset import synthesize
from bodyimage_lite.scenarios import make_scenario
from bodyimage_lite.scene import PepperScene

scene = PepperScene()
lighting = make_scenario("lighting")
posture = np.array([0.2, -0.6, 0.8, 0.3])
lit = [
    synthesize(
        scene,
        lambda rng: np.full((240, 320, 3), 90, np.uint8),
        posture,
        np.random.default_rng(i),
        scenario=lighting,
    )
    for i in range(6)
]
scene.close()
same_mask = all(np.array_equal(s["mask"], lit[0]["mask"]) for s in lit)
print(f"the same mask under all six lights: {same_mask}")
arm = masks.true_mask(lit[0]["coverage"])
spread = np.std([s["clean"][arm].astype(float) / 255 for s in lit], axis=0).mean()
print(f"spread of the arm's components across the lights: {spread:.3f} (the paper's scene: 0.000)")
fig = figures.image_grid([("one posture,\nsix lights", np.stack([s["clean"] for s in lit]))], cell=(1.8, 1.4))
figures.legible(fig)
plt.show()

# %% [markdown]
# > **Think! 7.3.** The kit ships a model trained on lit data (`bodyimage generate --scenario lighting`, then
# > `bodyimage train`: 4000 iterations of 32, 128 k images, the distractor model's budget). Before you run the
# > next cell, predict: where will its predicted error ê over the arm's pixels lie, against the world's? Which
# > parts of the arm would you expect to leave the body image first, and what happens to T (lesson 04's
# > body-mode check)?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-73).

# %% [markdown]
# Now the lighting model, beside the distractor model (same budget, the paper's fixed light, the same
# postures): the histograms of ê over the pixels the arm covers wholly and over the world's (no arm at all),
# each model's T dotted, then the share of each in the body mask.

# %%
light_net, light_T, light_ds = lesson_setup.scenario_lesson("lighting")
lscores = evaluation.score_model(light_net, light_T, light_ds)
fig, axes = plt.subplots(1, 2, figsize=(9, 3), sharey=True)
for ax, (label, ds, sc, t) in zip(
    axes, [("lighting", light_ds, lscores, light_T), ("distractor (paper light)", dis_ds, dscores, dis_T)]
):
    arm3 = np.broadcast_to(masks.fully_covered(ds.coverage)[..., None], sc.e_hat.shape)
    world3 = np.broadcast_to((ds.coverage == 0)[..., None], sc.e_hat.shape)
    for name, where in (("arm", arm3), ("world", world3)):
        e = sc.e_hat[where]
        ax.hist(
            e,
            bins=80,
            range=(0, 0.4),
            density=True,
            histtype="step",
            lw=1.5,
            label=f"{name}: mean {e.mean():.3f}",
        )
    ax.axvline(t, color="k", ls=":", lw=1.2)
    ax.set_title(f"{label}, T = {t:.3f}")
    ax.set_xlabel("predicted error ê")
    ax.legend()
    print(
        f"{label}: arm components in the mask {percent(sc.pred_mask[arm3].mean())}, "
        f"world components {percent(sc.pred_mask[world3].mean())}; mask match {percent(sc.mask_match.mean())}"
    )
axes[0].set_ylabel("density")
fig.tight_layout()
figures.legible(fig)
plt.show()

big = np.argsort(-light_ds.coverage.sum((1, 2)))[:6]  # the six postures with the most arm in view
fig = figures.image_grid(
    [
        ("image (lit)", light_ds.images[big]),
        ("true arm", lscores.true_mask[big].astype(np.float32)),
        ("body mask,\nlighting model", lscores.pred_mask[big].astype(np.float32)),
        ("body mask,\ndistractor model", dscores.pred_mask[big].astype(np.float32)),
    ],
    cell=(1.8, 1.4),
)
figures.legible(fig)
plt.show()

# %% [markdown]
# The lighting model has no body mode: its ê over the arm is as high as over the world, the two histograms lie
# on each other, and T, found where the mixture's two components cross (its printout says "no clear body mode
# yet"; `bodyimage evaluate --allow-no-body-mode` scores such a model and flags it), takes about the same share
# of arm and of world into the mask: the mask is no longer an arm (in the figure it hardly follows the arm at
# all). The distractor model, which saw as many images under the paper's light, keeps its arm well below T. So
# nothing "leaves first" here: the whole arm goes. By Eq. 1 this is what should happen: under a random light
# the arm's appearance is no longer predicted by m (section 4's first cell measured its spread), its
# conditional variance given m grows towards the world's, and it stops being body. m still predicts *where* the
# arm is, but not what it looks like, and the network learns the image and its error, not the silhouette.
# Whether longer training separates arm and world again is open: a longer run on the same data (profile
# `quick32`) lost its error branch (ê near 0 almost everywhere) from about iteration 1,300 and was stopped.

# %% [markdown]
# ## 5. Reading Eq. 1 backwards
#
# *About 1 min; about 32 of 33 min by the end of this section.*
#
# Eq. 1 says: a body component has a small conditional variance given the motor state. The method reads it
# backwards: a component with a small (predicted) variance is body. The tool shows where that reading stops
# being a definition of "my body": **anything the motor state predicts becomes body**, a held stick included
# once the network has learnt it, and a part of the robot that m does not predict (a lit arm, all of it at the
# shipped budget; an arm hidden by a ball, in part) can fall out of it. What the method learns is the
# *sensorimotor* body: what moves with my commands.
#
# ## Summary
#
# *About 1 min; about 33 min in all.*
# - A tool fixed in the hand is as predictable from m as the hand itself, and the network takes it into the
#   body mask as it learns to draw it: small, thin parts come last, so the share grows with training (from a
#   sixth to nearly three quarters over the shipped stages) while the arm's mask match stays where it was.
# - A distractor that moves independently of m stays world; where it hides the arm, the mask follows m and keeps
#   the hidden arm.
# - Light that the motor state does not predict makes the arm's own appearance unpredictable: the lighting
#   model's ê over the arm is the world's, there is no body mode, and the mask is no longer the arm.
# - Body, for this method, is whatever the motor state predicts.
