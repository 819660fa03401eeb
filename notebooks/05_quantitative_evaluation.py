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
# **Objectives.** After this lesson you can
# 1. compute the paper's two measures (IoU of masks; 1 − mean |ŝ − s| inside them) and their edge cases;
# 2. evaluate the lesson model on the test set and put the numbers beside the paper's;
# 3. draw the paper's Fig. 6;
# 4. say where the masks fail (the arm's edge, the hand, small or absent arms) and why.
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
from IPython.display import Markdown, display

from bodyimage_lite import figures, metrics

net, T, source = lessons.lesson_model(train_ds)

# %% [markdown]
# ## 1. The two measures, on a case you can check by hand
# - *mask match* = #(predicted ∩ true) / #(predicted ∪ true), over components (R, G, B separately); 1 when both are empty.
# - *appearance match* = 1 − mean |ŝ − s| over the intersection, s being the clean image (arm on green); 1 when the intersection is empty.

# %% tags=["nbval-check-output"]
true = np.array([[[True, True], [False, False]]])  # 1 sample, 2x2 pixels: the top row is body
pred = np.zeros((1, 2, 2, 3), bool)
pred[0, 0] = True
pred[0, 1, 0] = [True, False, False]  # + one extra R component
s_true = np.full((1, 2, 2, 3), 0.5)
s_hat = s_true + 0.1
print("mask match:", metrics.mask_match(pred, true).round(3), "(6 / 7)")
print("appearance match:", metrics.appearance_match(s_hat, s_true, pred, true).round(3))

# %% [markdown]
# ## 2. The test set
# The threshold comes from training motor states (lesson 4); the measures from test samples the network never saw.

# %%
ev = lessons.evaluate_lesson(net, T, test_ds)
print(
    f"{len(test_ds)} test samples, T = {T:.3f}: mask match {ev.mask_match.mean():.1%} ± {ev.mask_match.std():.1%}, "
    f"appearance match {ev.appearance_match.mean():.1%} ± {ev.appearance_match.std():.1%}"
)

# %%
display(Markdown(lessons.comparison_table(ev)))

# %% [markdown]
# The paper trained for 5 M images. The kit's pretrained model is much shorter; a CI-mode model (seconds) is near chance.
# Read your numbers with the model's source (printed by the setup cell) in mind.

# %% [markdown]
# ## 3. The paper's Fig. 6
# Rows: true mask, predicted mask, their agreement (white both, red extra, blue missed), the arm in the intersection, predicted, and the difference ×5.

# %%
rng = np.random.default_rng(0)
vis = np.flatnonzero(ev.arm_visible)
idx = rng.choice(vis, min(6, len(vis)), replace=False)
fig = figures.evaluation_figure(
    test_ds.clean[idx],
    ev.true_mask[idx],
    ev.s_hat[idx],
    ev.pred_mask[idx],
    ev.mask_match[idx],
    ev.appearance_match[idx],
)

# %% [markdown]
# ## 4. Where it fails
# Which wrong components lie on the arm's edge (within 1 pixel of the true boundary), inside the body, or out in the world?

# %%
fails = lessons.where_masks_fail(ev, width=1)
print(
    f"wrong components: {fails['edge']:.0%} on the edge band (which is only {fails['edge_area']:.0%} of the image), "
    f"{fails['body_interior']:.0%} missed inside the body, {fails['world']:.0%} extra in the world"
)

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 2.8))
im = axes[0].imshow(lessons.error_rate_map(ev), cmap="magma", vmin=0, vmax=1)
axes[0].set_title("how often each pixel's mask is wrong")
fig.colorbar(im, ax=axes[0], fraction=0.04)
axes[1].imshow(ev.true_mask.mean(0), cmap="gray")
axes[1].set_title("how often each pixel is body")
for row in lessons.mask_match_by_arm_size(ev):
    print(
        f"arm covers {row['from']:.0%}-{row['to']:.0%}: n = {row['n']:4d}, mask match {row['mask_match']:.1%}"
    )

# %% [markdown]
# Why there?
# - **Edges.** A pixel on the arm's outline is part arm, part background after area averaging (lesson 2), so its value
#   depends on the unpredictable world; and a small change of posture moves the outline across it. Its predicted error is
#   in between the two modes.
# - **The hand.** It is farthest from the shoulder: a small change of any joint moves it the most, so its appearance is the
#   hardest to predict as a function of m (the paper makes the same observation). The upper arm, near the camera, is the most stable.
# - **Small or absent arms.** IoU of a tiny mask is fragile (a few wrong components are a large share), and with no arm in
#   view, any predicted body component makes the IoU 0.

# %% [markdown]
# ### Exercise 1
# Show Fig. 6 for the four worst test samples in which the arm is visible. What do they have in common?

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# worst = vis[np.argsort(ev.mask_match[vis])[:4]]
# fig = figures.evaluation_figure(test_ds.clean[worst], ev.true_mask[worst], ev.s_hat[worst], ev.pred_mask[worst],
#                                 ev.mask_match[worst], ev.appearance_match[worst])
# print("arm area:", ev.true_mask[worst].mean((1, 2)).round(3))
# ```
# Usually small arms (a hand or forearm entering at the image border) or postures where the prediction is blurred.
#
# </details>

# %% [markdown]
# ### Exercise 2
# Is the GMM's T the best threshold for mask match on the test set? Try 0.6 T to 1.6 T. (Careful: choosing T on the test set is cheating for a reported number.)

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# from bodyimage_lite.inference import body_mask
# for f in (0.6, 0.8, 1.0, 1.2, 1.6):
#     pm = body_mask(ev.e_hat, f * T)
#     print(f"{f:.1f} T = {f * T:.3f}: mask match {metrics.mask_match(pm, ev.true_mask).mean():.1%}")
# ```
# The GMM's T is chosen without labels; the best fixed T (with labels) is often a little different. The developers measured
# a 9-point gap on an early model (60 % vs 69 %). The paper's T needs no ground truth at all — that is the point.
#
# </details>

# %% [markdown]
# ## Summary
# - Mask match is an IoU over components; appearance match is 1 − mean |ŝ − s| inside the matched mask.
# - The paper reached 88.8 ± 13.3 % and 98.3 ± 0.7 % after 5 M training images; compare your model knowing how long it trained.
# - Errors concentrate on the edges and the hand, where the image changes fastest with the posture, and on small arms.
