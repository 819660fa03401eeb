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
# # Lesson 3 — The network: predicting the image and its own error
#
# **Objectives.** After this lesson you can
# 1. trace a motor state through every layer of the two-branch network and account for its 162,918 parameters;
# 2. write the two losses and explain why the weight α starts at 0;
# 3. plot the learning-rate and α schedules;
# 4. run a short training yourself and load the lesson's trained model.
#
# **Estimated time:** 30 minutes (the live training takes seconds in CI mode, under a minute otherwise).

# %% [markdown]
# ## 0. Setup

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite import lessons

train_ds, test_ds = lessons.lesson_data()
import tempfile
from pathlib import Path

import torch

from bodyimage_lite import figures, inference, training
from bodyimage_lite.config import ModelConfig, profile
from bodyimage_lite.model import BodyImageNet, count_parameters

# %% [markdown]
# ## 1. The architecture
# A dense trunk (4 → 192 → 576, SELU) reshaped to 3×12×16, then two branches with separate weights, one for the image ŝ and
# one for the error ê. Each branch: three "deconvolutions" (nearest upsampling, then a 3×3 valid convolution) and three
# convolutions; SELU everywhere except the last layer, a ReLU so that both outputs are ≥ 0. Shapes are (channels, height, width).

# %% tags=["nbval-check-output"]
print(lessons.format_layer_table(lessons.layer_table()))

# %% tags=["nbval-check-output"]
print("trainable parameters:", count_parameters(BodyImageNet(ModelConfig())))

# %% [markdown]
# ### Exercise 1
# Why does the first upsampling go to 17×22 and not 15×20? And where do the 9,248 parameters of a 32→32 convolution come from?

# %% [markdown]
# <details><summary>Solution</summary>
#
# A 3×3 convolution without padding ("valid") eats one pixel on each side: 17×22 becomes 15×20 (= 60/4 × 80/4).
# The same for 32×42 → 30×40 and 68×88 → 66×86; the three final convolutions take 66×86 → 60×80.
#
# A 3×3 convolution from 32 to 32 channels has 3·3·32·32 weights plus 32 biases:
# ```python
# print(3 * 3 * 32 * 32 + 32)
# ```
#
# </details>

# %% [markdown]
# ## 2. The two losses
# $$L_{rec} = \mathrm{mean}\,|\hat s - s|, \qquad L_{err} = \mathrm{mean}\,\big|\hat e - |\hat s - s|\big|, \qquad L = L_{rec} + \alpha L_{err}.$$
# The error branch learns to predict how wrong the image branch is. In the authors' code the target $|\hat s - s|$ is not
# detached, so $L_{err}$'s gradient also reaches the image branch (`detach_error_target=False`, the kit's default).

# %%
torch.manual_seed(0)
net0 = BodyImageNet(ModelConfig())
data = training.TrainingData(train_ds, torch.device("cpu"))
m, x = data.batch(torch.arange(8))
total, l_rec, l_err = training.losses(net0, m, x, alpha=0.5)
print(f"untrained network on 8 samples: L_rec {l_rec:.3f}, L_err {l_err:.3f}, L (alpha 0.5) {total:.3f}")

# %% [markdown]
# ## 3. Schedules
# Adam, the learning rate falling linearly from 1e-3 to 1e-5; α rising linearly from 0 to 1 over the first half. The paper's values:

# %% tags=["nbval-check-output"]
cfg = profile("paper")
for it in (0, 12_500, 25_000, 49_999):
    print(f"iteration {it:6d}: lr {training.lr_at(cfg, it):.2e}, alpha {training.alpha_at(cfg, it):.2f}")

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 2.6))
for name in ("paper", "quick"):
    c = lessons.schedule_curves(profile(name))
    axes[0].plot(c["iteration"], c["lr"], label=name)
    axes[1].plot(c["iteration"], c["alpha"], label=name)
axes[0].set(xlabel="iteration", ylabel="learning rate", yscale="log")
axes[1].set(xlabel="iteration", ylabel="alpha")
axes[1].legend()
fig.tight_layout()

# %% [markdown]
# Why start α at 0? Early on ŝ is poor, so |ŝ − s| is a moving, meaningless target for the error branch.
# First the image branch learns; then the error branch learns to predict the image branch's (now stable) errors.

# %% [markdown]
# ## 4. A short live training run
# The `ci` profile under `BODYIMAGE_FAST=1` (30 iterations, 8 filters: seconds), else 200 iterations of 16 at the paper's size.

# %%
cfg_live = (
    profile("ci")
    if lessons.is_fast()
    else profile("quick", iterations=200, batch_size=16, checkpoint_every=100)
)
run_dir = Path(tempfile.mkdtemp(prefix="lesson03_")) / "run"
model_file = training.train(train_ds, run_dir, cfg_live)
print("wrote", model_file.name, "in a temporary folder")

# %%
history = np.loadtxt(run_dir / "losses.csv", delimiter=",", skiprows=1, ndmin=2)
fig = figures.loss_figure(history, cfg_live)

# %% [markdown]
# A few dozen iterations do not make a body image: the prediction is a blur. The paper trained 50,000 iterations of 100 images (≈ 8 CPU hours).

# %% [markdown]
# ## 5. The lesson's trained model
# The pretrained model when the kit ships one; otherwise a small model trained once for the lessons and cached.

# %%
net, T, source = lessons.lesson_model(train_ds)

# %%
idx = np.flatnonzero(train_ds.body_mask().any((1, 2)))[:6]
s_hat, e_hat = inference.predict(net, train_ds.motor[idx])
fig = figures.results_figure(train_ds.images[idx], s_hat, e_hat, T)

# %% [markdown]
# ### Exercise 2
# Train the live profile again with `detach_error_target=True`. Does L_rec change at the end? Why would it?

# %% [markdown]
# <details><summary>Solution</summary>
#
# ```python
# cfg_d = profile("ci", detach_error_target=True) if lessons.is_fast() else \
#     profile("quick", iterations=200, batch_size=16, checkpoint_every=100, detach_error_target=True)
# d_dir = Path(tempfile.mkdtemp(prefix="lesson03_detach_")) / "run"
# training.train(train_ds, d_dir, cfg_d)
# h_d = np.loadtxt(d_dir / "losses.csv", delimiter=",", skiprows=1, ndmin=2)
# print("L_rec at the end: attached", history[-1, 2].round(4), "detached", h_d[-1, 2].round(4))
# ```
# With the target attached, L_err also pushes ŝ so that |ŝ − s| becomes easier to predict; detached, only L_rec trains
# the image branch. Early in training (α small) the two runs hardly differ; over a long run the authors' choice slightly
# couples the branches.
#
# </details>

# %% [markdown]
# ## Summary
# - 4 → 192 → 576 → 3×12×16, then two branches of upsample+conv (×3) and conv (×3): 162,918 parameters at 60×80, 32 filters.
# - L = L_rec + α L_err; α ramps from 0 so the error branch learns a stable target.
# - LR falls linearly 1e-3 → 1e-5; the kit's `quick` profile compresses this into 6,000 iterations.
# - `lessons.lesson_model()` gives you a trained model for lessons 4–6.
