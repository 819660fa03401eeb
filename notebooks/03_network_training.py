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
# 1. trace a motor state through every layer of the two-branch network (the paper's Fig. 2) and account for its
#    162,918 parameters;
# 2. write the paper's two losses (Eqs. 2-4) and say what the gradient of $L_{err}$ does to the predicted image;
# 3. write the learning-rate and α schedules, and say why α starts at 0;
# 4. train the network with **your** loss, watch the predicted errors change, and read the pretrained model's
#    loss curves.
#
# **Time:** about 38 minutes for a first reading, timed section by section ([how](../docs/teaching.md#how-the-lessons-were-timed)): 2 coding exercises, 5 Think! questions.
#
# **Prerequisites.** Lesson 1 (Eq. 1: the body is the predictable part) and lesson 2 (the images $\mathbf s$, in
# [0, 1], and the motor states $\mathbf m$). PyTorch tensors and `.abs()`, `.mean()`, autograd.
#
# The paper: Laflaquière & Hafner (2019), Sec. II-B (the network, Eqs. 2-4, the training schedule) and Sec. III-B
# (why the predicted error $\hat{\mathbf e}$ matters: it is what the body mask is made from, lesson 4).

# %% [markdown]
# ## 0. Setup
#
# *About 1 min; about 2 of 38 min by the end of this section.*

# %%
# %matplotlib inline
# Setup. With BODYIMAGE_FAST=1 set, the lesson uses small data sets (240 training samples) and a
# training run of seconds (the kit's "ci" profile); otherwise the kit's data sets and a run of a few minutes.
# The pretrained model is used either way.
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

from bodyimage_lite import checks, figures, inference, lesson_setup, masks, runs, threshold, training
from bodyimage_lite.config import ModelConfig, profile
from bodyimage_lite.model import BodyImageNet, count_parameters, format_layer_table, layer_table

train_ds, test_ds = lesson_setup.lesson_data()
net, T, source = lesson_setup.lesson_model(train_ds)
lesson_setup.use_projector_style()  # 120 dpi, 12 pt: figures for a projector (figures/lesson.mplstyle)

# %% [markdown]
# ## 1. The architecture (Sec. II-B, Fig. 2)
#
# *About 4 min; about 6 of 38 min by the end of this section.*
#
# The motor state (4 joint angles, each scaled to [-1, 1]) goes through two fully connected layers (FC, 4 → 192 →
# 576), is reshaped (R) into a tiny 3-channel image of 12 × 16, and then feeds **two branches with separate
# weights**: one predicts the image $\hat{\mathbf s}$, the other the absolute prediction error $\hat{\mathbf e}$.
# Each branch has three "deconvolutions" (D: nearest-neighbour upsampling, then a 3 × 3 convolution; the paper
# follows Odena et al. here) and three convolutions (C) that bring 32 channels down to 3 (R, G, B). Every layer uses
# SELU except the last of each branch, a ReLU, so that both outputs are ≥ 0. The convolutions use no padding.
#
# The diagram below is drawn from the model itself (a forward pass records every layer's shapes).

# %%
torch.manual_seed(0)
net0 = BodyImageNet(ModelConfig())  # untrained, the paper's size: 60 x 80 images, 32 filters
fig = figures.architecture_figure(net0)

# %% [markdown]
# The same, as a table. Shapes are (channels, height, width) for one motor state.

# %% tags=["nbval-check-output"]
print(format_layer_table(layer_table(net0)))

# %% tags=["nbval-check-output"]
print(f"trainable parameters: {count_parameters(net0):,}")

# %% [markdown]
# > **Think! 3.1** The first upsampling goes to 17 × 22, not to 15 × 20 = (60/4) × (80/4). Why? Where do the
# > 9,248 parameters of D2 come from? Which single layer holds about two thirds of all the parameters?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-31).

# %% [markdown]
# ## 2. The two losses (Sec. II-B, Eqs. 2-4)
#
# *About 8 min; about 15 of 38 min by the end of this section.*
#
# For a batch of $N$ images with $N_s = 3 \cdot 60 \cdot 80$ components each (R, G and B of each pixel):
#
# $$L_{rec} = \frac{1}{N N_s}\sum_{k,i} \lvert \hat s_{i,k} - s_{i,k}\rvert, \qquad
# L_{err} = \frac{1}{N N_s}\sum_{k,i} \big\lvert \hat e_{i,k} - \lvert \hat s_{i,k} - s_{i,k}\rvert \big\rvert, \qquad
# L = L_{rec} + \alpha\, L_{err}.$$
#
# The image branch learns $\hat s$; the error branch learns to predict how wrong the image branch is. Both are
# absolute (L1) errors, not squared ones. In Eq. 3, and in the authors' code, the target $\lvert \hat s - s\rvert$ is
# an ordinary tensor, **not detached**: the gradient of $L_{err}$ flows into $\hat s$ as well.

# %% [markdown]
# ### Exercise 3.1: the paper's two losses
# Write `paper_losses(s_hat, e_hat, s)` returning the pair `(L_rec, L_err)` as scalar torch tensors. Stay with torch
# operations (no `.item()`, no numpy, no `.detach()`) so that both losses carry their gradients.

# %% tags=["solution"]
# Exercise 3.1: the paper's two losses
import torch


def paper_losses(s_hat, e_hat, s):
    """s_hat, e_hat, s: torch tensors (B, 3, h, w) -> (L_rec, L_err), two scalar tensors.

    L_rec = mean |s_hat - s|;  L_err = mean |e_hat - |s_hat - s||, with the target |s_hat - s|
    not detached (the gradient of L_err reaches s_hat too).
    """
    error = (s_hat - s).abs()
    return error.mean(), (e_hat - error).abs().mean()


# %%
checks.paper_losses(paper_losses)

# %% [markdown]
# **What the gradient of $L_{err}$ does to $\hat s$.** Take one component, $d = \hat s - s$. The part of
# $\partial L / \partial \hat s$ that comes from $L_{err}$ is $-\alpha\,\mathrm{sign}(\hat e - \lvert d\rvert)\,
# \mathrm{sign}(d)$: a gradient step moves $\hat s$ so that $\lvert \hat s - s\rvert$ goes **towards $\hat e$**.
# When the error is smaller than predicted, it pushes $\hat s$ away from $s$; when it is larger, towards $s$.
# Your function, on one pixel with $s = 0.5$ and $\hat s = 0.6$ (so $\lvert d\rvert = 0.1$):

# %% tags=["nbval-check-output"]
s = torch.full((1, 3, 1, 1), 0.5)
for e in (0.3, 0.02):
    s_hat = torch.full((1, 3, 1, 1), 0.6, requires_grad=True)
    _, l_err = paper_losses(s_hat, torch.full((1, 3, 1, 1), e), s)
    (grad,) = torch.autograd.grad(l_err, s_hat)
    way = "up: |s_hat - s| grows" if grad.sum() < 0 else "down: |s_hat - s| shrinks"
    print(
        f"e_hat = {e}: dL_err/ds_hat = {grad.sum().item():+.2f} (the 3 components summed); a step moves s_hat {way}"
    )

# %% [markdown]
# At α = 1 (the whole second half of training) this part is as large as $L_{rec}$'s own pull towards $s$: components
# that are already closer than predicted stop pulling on $\hat s$, and the others pull twice as hard
# (docs/losses.md works it out). Your losses on the untrained network, for 8 training images:

# %%
data = training.TrainingData(train_ds, torch.device("cpu"))
m, s = data.batch(torch.arange(8))
with torch.no_grad():
    l_rec, l_err = paper_losses(*net0(m), s)
print(f"untrained network: L_rec {l_rec:.3f}, L_err {l_err:.3f} (mean absolute errors, in image units)")

# %% [markdown]
# > **Think! 3.2** The check above fails a version that detaches the target, `(e_hat - error.detach())`. Why does
# > that matter for reproducing the paper? What would detaching change in what $\hat s$ and $\hat e$ learn, and
# > would the body still be found?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-32).

# %% [markdown]
# ## 3. The schedules (Sec. II-B)
#
# *About 10 min; about 25 of 38 min by the end of this section.*
#
# The paper minimises $L$ with Adam for 50,000 iterations of 100 images, the learning rate falling **linearly** from
# $10^{-3}$ to $10^{-5}$, and α rising **linearly** from 0 to 1 over the first 25,000 iterations, then staying at 1.
# The kit counts iterations from 0: the LR is `lr_start` at `it = 0` and `lr_end` at the last iteration,
# `it = iterations - 1`; α reaches 1 at `it = fraction * iterations` (fraction 0.5 in the paper).

# %% [markdown]
# ### Exercise 3.2: the learning-rate and α schedules
# Write both functions; one check tests them together.


# %% tags=["solution"]
# Exercise 3.2: the learning-rate and alpha schedules
def lr_schedule(it, iterations, lr_start, lr_end):
    """The LR at iteration it (0-based): linear from lr_start at it = 0 to lr_end at it = iterations - 1."""
    return lr_start + (lr_end - lr_start) * it / (iterations - 1)


def alpha_schedule(it, iterations, fraction):
    """The weight alpha of L_err at iteration it: linear from 0 at it = 0 to 1 at
    it = fraction * iterations, then 1.
    """
    return min(1.0, it / (fraction * iterations))


# %%
checks.schedules(lr_schedule, alpha_schedule)

# %% tags=["nbval-check-output"]
cfg = profile("paper")
for it in (0, 12_500, 25_000, 49_999):
    lr = lr_schedule(it, cfg.iterations, cfg.lr_start, cfg.lr_end)
    alpha = alpha_schedule(it, cfg.iterations, cfg.alpha_fraction)
    print(f"paper, iteration {it:6,d}: lr {lr:.2e}, alpha {alpha:.2f}")

# %% [markdown]
# The kit's profiles keep both shapes and change the length, the batch, the LR peak and, for the quick one, the
# network's width (`config.PROFILES`):
#
# | profile | iterations × batch | images | LR peak | 2-core Xeon with AMX-BF16 | 2-core EPYC, AVX2 only |
# |---|---|---|---|---|---|
# | `paper`: the pretrained model | 50,000 × 100 | 5 M | 1e-3 | about 4.5-6 h at the 240-330 images/s it was trained at on 2 threads; 89.3 % mask match | about 21 h (66 images/s) |
# | `quick` (`make reproduce`), 16 filters | 33,000 × 32 | 1.06 M | 2e-3 | not measured | 91 min of training measured in a fresh clone (2 threads), 83.8 % mask match; the shipped run of the same settings 84.6 % (86.5 % on the validation set) |
# | `quick32`, the paper's 32 filters (the quick profile until 2026-12-24) | 11,000 × 32 | 352 k | 2e-3 | 16.8 min measured; 82.4 % mask match | 94 min of training measured (81.5 % mask match; docs/speed.md) |
# | `lesson` (section 4), 30 × 40 images, 16 filters | 3,500 × 32 | 112 k | 2e-3 | not measured | 3.8 min measured |
#
# (docs/speed.md has the commands: the images/s come from `benchmarks/bench_training.py`.)

# %%
pretrained_cfg = profile("paper", **runs.read_json(runs.PRETRAINED / "config.json")["train"])
fig = figures.schedules_figure(
    {"paper": profile("paper"), "quick": profile("quick"), "pretrained": pretrained_cfg}
)

# %% [markdown]
# > **Think! 3.3** Why does α start at 0 and rise slowly, instead of being 1 from the first iteration?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-33).
# >
# > **Think! 3.4** The quick profile uses an LR peak of 2e-3, twice the paper's. Why might a run with five times fewer
# > images want a higher peak, and what can go wrong if it is too high? (docs/experiments.md, "Choosing the quick profile"
# > has the measurements.)
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-34).

# %% [markdown]
# ## 4. Train it yourself, with your loss (Sec. II-B)
#
# *About 9 min; about 33 of 38 min by the end of this section.*
#
# `training.train(data, folder, cfg, loss_fn=paper_losses)` runs the kit's training loop (Adam, the LR and α
# schedules you wrote, batches drawn with replacement) with **your** `paper_losses` in place of the kit's. The run
# here is the kit's `lesson` profile, made to fit a class: **30 × 40 images instead of 60 × 80** (each 2 × 2 block
# of the data averaged, `train_ds.halved()`) and **16 filters instead of 32**, about a sixteenth of the arithmetic an
# image, so that 112 k images (3,500 iterations of 32) fit in about four minutes on a 2-core laptop. The losses, the schedules and the rest
# of the network are the paper's; everything after this section goes back to the paper's 60 × 80 and 32 filters.
# The run is stopped twice on the way (`until=`, which writes a checkpoint) and resumed, and each time we look at
# the predicted errors $\hat{\mathbf e}$ of the same 100 training motor states that lesson 4 uses.

# %%
small_ds = train_ds.halved()  # 30 x 40: a quarter of the pixels
cfg_live = profile("ci") if lesson_setup.is_fast() else profile("lesson")
stops = [cfg_live.iterations // 3, 2 * cfg_live.iterations // 3, cfg_live.iterations]
run_dir = Path(tempfile.mkdtemp(prefix="lesson03_")) / "run"
states = threshold.threshold_states(train_ds.motor, n_states=100, seed=0)
errors_at = {}
for stop in stops:
    result = training.train(
        small_ds, run_dir, cfg_live, resume=stop != stops[0], until=stop, progress=False, loss_fn=paper_losses
    )
    errors_at[f"your run, iteration {result.iteration:,}"] = inference.run_errors(run_dir, states)
    last = runs.read_losses(run_dir)[-1]
    print(f"iteration {result.iteration:5,d}: L_rec {last[2]:.3f}, L_err {last[3]:.3f}, alpha {last[5]:.2f}")
print(f"{result.iteration * cfg_live.batch_size:,} images seen; finished: {result.finished}")

# %%
history = runs.read_losses(run_dir)
fig = figures.losses_figure(
    history, title=f"your run: {cfg_live.iterations:,} iterations of {cfg_live.batch_size}", window=10
)

# %% [markdown]
# **The body mode appearing.** Below, the histogram of all $100 \times 30 \times 40 \times 3$ predicted errors at
# each stop of your run, and, on the right, the pretrained model's ($100 \times 60 \times 80 \times 3$) after the
# paper's 50,000 iterations of 100 (its intermediate checkpoints are not shipped, so only its end point is shown). The
# y axis is logarithmic so that a small mode shows. At the first stop the errors form one broad lump: the world's.
# Then a low-error mode, the body, grows on the left of it: by the end of your run the kit's GMM test (lesson 4)
# finds it, about a tenth of the components. Lesson 4 puts the threshold between the two modes.

# %%
_, pretrained_errors = inference.predict(net, states)
fig = figures.error_histograms_figure({**errors_at, "pretrained, iteration 50,000": pretrained_errors})

# %% [markdown]
# And what the two models predict for four training samples (the paper's Fig. 4 layout), each with its body mask
# $\hat{\mathbf e} \le T$ (lesson 4 finds each model's $T$ from its own errors; all three colour channels under $T$
# shown white): your short run's image is a blur of the average scene with a grey ghost of the arm, yet its
# predicted error is already low along the arm, and its mask already has the arm's shape, only thinner (the outline
# and the hand are still missing); the pretrained model's image is sharp and its mask covers the whole arm.

# %%
your_net, _ = runs.load_model(result.model_file)
your_T = threshold.threshold_for_model(your_net, small_ds.motor, lesson_setup.LENIENT)[0].threshold
print(f"your run's T = {your_T:.3f}; the pretrained model's T = {T:.3f}")
idx = np.flatnonzero(train_ds.true_mask().mean((1, 2)) > 0.05)[:4]
yours_s, yours_e = inference.predict(your_net, train_ds.motor[idx])
pre_s, pre_e = inference.predict(net, train_ds.motor[idx])
fig = figures.legible(
    figures.image_grid(
        [
            ("ground truth s", train_ds.images[idx]),
            ("your ŝ", yours_s),
            ("your ê (0-0.3)", yours_e.mean(-1) / 0.3),
            ("your mask", masks.body_mask(yours_e, your_T).all(-1).astype(np.float32)),
            ("pretrained ŝ", pre_s),
            ("pretrained ê\n(0-0.3)", pre_e.mean(-1) / 0.3),
            ("pretrained mask", masks.body_mask(pre_e, T).all(-1).astype(np.float32)),
        ],
        vmax={"your ê (0-0.3)": 1.0, "pretrained ê\n(0-0.3)": 1.0},
        cell=(1.8, 1.4),
    )
)

# %% [markdown]
# ## 5. The pretrained model (what lessons 4-6 use)
#
# *About 3 min; about 37 of 38 min by the end of this section.*
#
# `data/pretrained/` holds a model the kit trained with the paper's network, losses (target not detached) and
# schedule: Adam, the LR falling linearly from 1e-3 to 1e-5 over 50,000 iterations of 100 images (the paper's 5 M)
# and α rising over the first 25,000. On the 2000 test samples it reaches 89.3 % mask match (the paper: 88.8 %).
# Its loss curves, from `data/pretrained/losses.csv`:

# %%
pre_history = runs.read_losses(runs.PRETRAINED)
fig = figures.losses_figure(pre_history, title="the pretrained model: 50,000 iterations of 100", window=50)

# %% [markdown]
# The losses fall in the first few thousand iterations and then hardly move: $L_{rec}$ averaged 0.184 over
# iterations 20,001-25,000 and 0.183 over the last 5,000. Most components are background, whose error no posture can
# explain, so they dominate the mean; the body is a small share of the image. Yet the mask match grew all the way:
# on the 500 validation samples 86.1 % at iteration 20,000 and 90.7 % at 50,000 (docs/fidelity.md).
#
# > **Think! 3.5** If the loss hardly moves, how could you tell, during training and without ground truth, that the
# > network is still improving its body image?
# >
# > *After your own attempt:* [an answer in the teacher's guide](../docs/teaching.md#think-35).

# %% [markdown]
# ## Summary
#
# *About 2 min; about 38 min in all.*
# - The network (Fig. 2): 4 → 192 → 576 → 3 × 12 × 16, then two branches of upsample + 3 × 3 convolution (× 3) and
#   3 × 3 convolutions (× 3): 162,918 parameters at 60 × 80 with 32 filters; SELU everywhere, a ReLU at each output.
# - Eqs. 2-4: $L = L_{rec} + \alpha L_{err}$, both mean absolute errors; the target $\lvert \hat s - s\rvert$ is not
#   detached, so $L_{err}$'s gradient pulls $\lvert \hat s - s\rvert$ towards $\hat e$.
# - Adam; the LR falls linearly to 1e-5; α rises linearly from 0 over the first half, so the image branch learns
#   first and the error branch gets a meaningful target.
# - The paper's 5 M images take hours on a CPU (the pretrained model was trained so, over several sittings); the
#   quick profile is 33,000 × 32 at an LR peak of 2e-3 with 16 filters, which in the same time beats the paper's
#   network trained on a third of the images.
# - A short run predicts a blur and one lump of errors; the body's low-error mode grows with training.
# - Next, lesson 4: the histogram of $\hat{\mathbf e}$, a 2-component Gaussian mixture, and the threshold T.
