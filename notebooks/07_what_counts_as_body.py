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
# 4. say the limit of reading Eq. 1 backwards: anything the motor state predicts becomes body.
#
# **Estimated time:** about 20 minutes (2 coding exercises, 3 Think! questions).
#
# **Prerequisites.** Lessons 1 (Eq. 1), 4 (the threshold T) and 5 (mask match). The scenarios are described in
# `docs/scenarios.md`.

# %% [markdown]
# ## 0. Setup
# Two models shipped with the kit, each trained by the kit on its own scenario (`data/pretrained/scenarios/`),
# and test samples of each scenario (seed 1, a seed their training never saw), made once and reused.

# %%
# %matplotlib inline
# With BODYIMAGE_FAST=1 each scenario's test set has 120 samples instead of 600; the models are the same.
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import checks, figures, lessons, metrics, threshold

plt.rcParams.update({"figure.dpi": 90, "font.size": 10})
tool_net, tool_T, tool_ds = lessons.scenario_lesson("tool")
dis_net, dis_T, dis_ds = lessons.scenario_lesson("distractor")

# %% [markdown]
# ## 1. Think first
#
# > **Think! 7.1.** Write down, before you look further, what you expect the method to call body in each scene,
# > and why, using only Eq. 1 ("a sensory component belongs to the body if its conditional variance given the
# > motor state is small"):
# > (a) Pepper holds a 25 cm stick that continues its forearm;
# > (b) a ball and a box float in front of the camera at random places, whatever the arm does;
# > (c) the light's direction and colour change from image to image.

# %% [markdown]
# ## 2. The held tool
#
# The stick is placed every posture by the hand's forward kinematics: where it is in the image is a function of
# the motor state m, exactly like the arm. Its pixels are *not* body in the ground truth (that is the robot's
# segmentation), so the kit stores them apart: `tool_ds.extra_coverage["tool"]`, the share of each 60x80 pixel
# the stick covers.

# %%
scores = metrics.score_model(tool_net, tool_T, tool_ds)
in_view = np.argsort(-tool_ds.extra_coverage["tool"].sum((1, 2)))[:6]  # the six with the most tool in view
tool_pixels = np.repeat((tool_ds.extra_coverage["tool"][in_view] >= 0.5)[..., None], 3, -1).astype(np.float32)
fig = figures.image_grid(
    [
        ("image", tool_ds.images[in_view]),
        ("tool pixels", tool_pixels),
        ("body mask\nê ≤ T", scores.pred_mask[in_view].astype(np.float32)),
        ("masked ŝ", figures.masked_on_white(scores.s_hat[in_view], scores.pred_mask[in_view])),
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
    the object's components (pixels at least half covered, x 3 channels) that pred_mask calls body."""
    obj = np.broadcast_to((object_coverage >= 0.5)[..., None], pred_mask.shape)
    return float((obj & pred_mask).sum() / obj.sum())


# %%
checks.object_share(object_share)

# %% [markdown]
# Now on the shipped tool model, beside the arm's own mask match (the kit's `bodyimage evaluate` reports the
# same numbers on the 2000-sample test set: see the README's scenario table):

# %%
tool_share = object_share(scores.pred_mask, tool_ds.extra_coverage["tool"])
print(f"tool components inside the body mask: {tool_share:.1%}")
print(f"the arm's mask match: {scores.mask_match.mean():.1%} ± {scores.mask_match.std():.1%}")

# %% [markdown]
# Look at the numbers before reading on. The shipped tool model saw 128 k images (4000 iterations of 32, a
# fortieth of the paper's 5 M): its arm is learnt about as well as the paper scenario's model at that budget,
# but the stick is barely in its mask. The predicted image shows why: the network draws the big forearm first,
# then the hand, and the stick, which is in view in only about half the images and then covers some 40 pixels
# against the arm's 750, last of all (lesson 05 found the same for small arms). Eq. 1 says nothing about *when*:
# the stick's pixels are as predictable from m as the hand's, so their conditional variance is as small, and a
# network trained long enough should take them into the body mask, as tool use extends a monkey's body schema
# (Maravita and Iriki). Whether it does at the paper's budget is the open experiment of this lesson:
# `bodyimage train --data data/scenarios/tool_train.npz --profile quick` (see `docs/scenarios.md`).

# %%
ordered = np.argsort(-tool_ds.extra_coverage["tool"].sum((1, 2)))[:6]
fig = figures.image_grid(
    [("image", tool_ds.images[ordered]), ("predicted ŝ", np.clip(scores.s_hat[ordered], 0, 1))],
    cell=(1.8, 1.4),
)
figures.legible(fig)
plt.show()

# %% [markdown]
# ## 3. The distractor
#
# A ball and a box float 0.35-0.6 m in front of the camera at poses drawn independently of m. Their colours are
# fixed; where they are is not predictable from the motor state.

# %%
dscores = metrics.score_model(dis_net, dis_T, dis_ds)
dis_cov = dis_ds.extra_coverage["distractor"]
print(f"distractor components inside the body mask: {object_share(dscores.pred_mask, dis_cov):.1%}")
print(f"the arm's mask match: {dscores.mask_match.mean():.1%} ± {dscores.mask_match.std():.1%}")

# %% [markdown]
# > **Think! 7.2.** The distractor hides the arm at times. What does the body mask do where the arm is hidden:
# > does it follow the image (the arm is not visible there) or the motor state (the arm is there, behind the
# > ball)? Predict first, then run the next exercise.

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
print(f"mask match where it touches: {dscores.mask_match[touch].mean():.1%}")
print(f"mask match, arm in view and untouched: {dscores.mask_match[apart].mean():.1%}")
pick = np.argsort(-(touch * dis_cov.sum((1, 2))))[:6]  # touching samples first, most distractor first
hidden = (dscores.pred_mask.any(-1) & (dis_cov >= 0.5))[pick]  # predicted body where the distractor is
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
arm = lit[0]["coverage"] >= 0.5
spread = np.std([s["clean"][arm].astype(float) / 255 for s in lit], axis=0).mean()
print(f"spread of the arm's components across the lights: {spread:.3f} (the paper's scene: 0.000)")
fig = figures.image_grid([("one posture,\nsix lights", np.stack([s["clean"] for s in lit]))], cell=(1.8, 1.4))
figures.legible(fig)
plt.show()

# %% [markdown]
# > **Think! 7.3.** Train a model on lit data (`bodyimage generate --scenario lighting`, then `bodyimage train`).
# > Which parts of the arm would you expect to leave the body image first, and what would happen to T?
# > The kit does not ship this model yet: this is your experiment.

# %% [markdown]
# ## 5. Reading Eq. 1 backwards
#
# Eq. 1 says: a body component has a small conditional variance given the motor state. The method reads it
# backwards: a component with a small (predicted) variance is body. The tool shows where that reading stops
# being a definition of "my body": **anything the motor state predicts becomes body**, a held stick included
# once the network has learnt it,
# and a part of the robot that m does not predict (a lit arm, an arm hidden by a ball) can fall out of it. What
# the method learns is the *sensorimotor* body: what moves with my commands.
#
# ## Summary
# - A tool fixed in the hand is as predictable from m as the hand itself; at the shipped budget the network has
#   not drawn it yet (small parts come last), and Eq. 1 predicts that longer training takes it into the body.
# - A distractor that moves independently of m stays world; where it hides the arm, the mask follows m and keeps
#   the hidden arm.
# - Light that the motor state does not predict makes the arm's own appearance unpredictable.
# - Body, for this method, is whatever the motor state predicts.
