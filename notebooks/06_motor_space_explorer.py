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
# # Lesson 6 — Exploring the motor space: the network as a generative model
#
# **Objectives.** After this lesson you can
# 1. drive the network with four joint sliders and read its four outputs (image, error, mask, masked image);
# 2. explain what the sliders refuse, and why the network should not be asked outside its ranges;
# 3. reproduce the paper's Fig. 7: each joint swept from one end of its range to the other.
#
# **Estimated time:** 15 minutes.

# %% [markdown]
# ## 0. Setup

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import lessons

train_ds, test_ds = lessons.lesson_data()
from bodyimage_lite import widgets
from bodyimage_lite.config import ARM

net, T, source = lessons.lesson_model(train_ds)

# %% [markdown]
# ## 1. The explorer
# Move the sliders (radians, each joint within its babbling range). Panels: the predicted image ŝ, the predicted error ê,
# the mask ê ≤ T and the masked prediction. The last slider moves T itself.

# %% tags=["nbval-ignore-output"]
explorer = widgets.MotorExplorer(net, T)
explorer.widget()

# %% [markdown]
# The same explorer without sliders, from code:

# %%
explorer.set_joint("RShoulderPitch", 0.5)
views = explorer.views()
print({name: a.shape for name, a in views.items()})
print(explorer.caption())

# %% [markdown]
# The network only saw postures inside the babbling ranges; the explorer refuses others, and says which joint and range:

# %% tags=["nbval-check-output"]
try:
    explorer.set_joint("RElbowRoll", 1.5)
except ValueError as err:
    print("refused:", err)

# %% [markdown]
# ## 2. The paper's Fig. 7
# From the reference posture (the middle of every range), each joint in turn swept over its range; two rows per joint: ŝ and the masked ŝ.

# %%
fig = widgets.sweep(net, T, n_steps=9)

# %%
for joint in ARM.joint_names:
    motor, s_hat, e_hat = widgets.sweep_views(net, joint, n_steps=9)
    print(f"{joint:15s} body fraction along the sweep:", np.round((e_hat <= T).mean((1, 2, 3)), 2))

# %% [markdown]
# With a well-trained model the arm moves smoothly and the mask follows it: the network generalises over the whole motor
# space, including postures it never saw exactly. A barely-trained model shows nearly the same blur everywhere.

# %% [markdown]
# ### Exercise 1
# Find, among 500 random postures, the one whose predicted body covers the most of the image. Set the explorer to it.

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# from bodyimage_lite.inference import predict
# cand = ARM.sample(np.random.default_rng(0), 500)
# _, e = predict(net, cand)
# best = cand[np.argmax((e <= T).mean((1, 2, 3)))]
# explorer.set_motor(best)
# print(explorer.caption())
# ```
# Usually the shoulder pitched down and the elbow bent, bringing the upper arm close to the camera.
#
# </details>

# %% [markdown]
# ### Exercise 2
# What does the network predict *outside* its ranges? Bypass the checks with the raw network (normalised input 1.5 on one joint).

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# import torch
# with torch.no_grad():
#     s, e = net(torch.tensor([[1.5, 0.0, 0.0, 0.0]]))
# e = e[0].permute(1, 2, 0).numpy()
# print(f"body fraction at T: {(e <= T).mean():.1%}")
# plt.imshow(s[0].permute(1, 2, 0).clamp(0, 1).numpy()); plt.show()
# ```
# Extrapolation is not controlled by any training data: the image may still look like an arm, or not, and the predicted
# error has no reason to be right there. That is why `predict` and the explorer refuse such postures.
#
# </details>

# %% [markdown]
# ## Summary
# - The network is a deterministic conditional generative model: any posture in range gives an image, an error and a mask.
# - The explorer refuses postures outside the babbling ranges, naming the joint and the range.
# - Fig. 7: sweeping each joint shows whether the body image stays consistent across the motor space.
