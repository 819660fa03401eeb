"""Write the lesson notebooks 01-06 from this file (the source of truth), optionally executing them.

    .venv/bin/python notebooks/build_notebooks.py            # write, execute under BODYIMAGE_FAST=1,
                                                             # keep only the checked cells' outputs
    .venv/bin/python notebooks/build_notebooks.py --no-execute   # dry run: builds and validates, writes nothing
    .venv/bin/python notebooks/build_notebooks.py 03 05      # only some notebooks

A cell whose first line is ``# NBVAL_CHECK_OUTPUT`` has its output compared by nbval (lax
mode), so its output and execution count are stored (nbval skips a cell whose reference has no
execution count); every other output is stripped so the files stay small.
Checked cells must print only numbers that do not depend on which model or data set the
lesson found (seeded toy problems, the paper's constants, the architecture).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent
CHECK = "# NBVAL_CHECK_OUTPUT"
IGNORE = "# NBVAL_IGNORE_OUTPUT"


def md(text: str):
    return new_markdown_cell(text.strip("\n"))


def code(text: str):
    return new_code_cell(text.strip("\n"))


def solution(text: str):
    """A markdown cell the student opens to see the worked solution."""
    return md(f"<details><summary>Solution</summary>\n\n{text.strip()}\n\n</details>")


SETUP_DATA = """
%matplotlib inline
import numpy as np
import matplotlib.pyplot as plt
from bodyimage_lite import lessons
train_ds, test_ds = lessons.lesson_data()
"""

# --------------------------------------------------------------------------------------------------
NB01 = [
    md(r"""
# Lesson 1 — Why the body is the predictable part: Eq. 1 without a network

**Objectives.** After this lesson you can
1. state the paper's working hypothesis (Eq. 1) and say what "symmetrising the implication" means;
2. estimate the conditional variance $\mathrm{Var}(s_i \mid \mathbf m)$ from data with k nearest neighbours;
3. use it to find the body in a toy world and in Pepper's images;
4. name two things that break the method: a world that does not vary, and too few samples for the motor dimension.

**Estimated time:** 25 minutes. No neural network yet: that comes in lesson 3.
"""),
    md("## 0. Setup\nThe data sets: the kit's full ones when you made them, else small ones generated once (a minute or two)."),
    code(SETUP_DATA + "from bodyimage_lite import variance, metrics\n"),
    md(r"""
## 1. The hypothesis (Eq. 1)

A motor state $\mathbf m$ (4 joint angles) and a sensory state $\mathbf s$ (an image, each R, G and B value of each pixel a component $s_i$).
If component $s_i$ shows the body, it is a fixed function of $\mathbf m$; if it shows the world, it changes with the world:

$$s_i \in \mathcal B_{\mathbf m} \Rightarrow \mathrm{Var}(s_i \mid \mathbf m) \to 0, \qquad s_i \in \overline{\mathcal B_{\mathbf m}} \Rightarrow \mathrm{Var}(s_i \mid \mathbf m) \to \epsilon \gg 0.$$

The agent does not know $\mathcal B$. It can only measure variances, so it reads the arrows backwards: *low variance $\Rightarrow$ body*.
"""),
    md("## 2. A toy world\nTwo joints, three body components (a smooth function of m) and three world components (uniform random in [0, 1])."),
    code("""
toy = variance.toy_world(n=2000, n_motor=2, n_body=3, n_world=3, seed=0)
print("motor", toy.motor.shape, "sensors", toy.sensors.shape, "body components:", toy.is_body)
"""),
    code("""
fig, axes = plt.subplots(1, 2, figsize=(8, 2.8), sharey=True)
for ax, i, name in zip(axes, (0, 3), ("body component 0", "world component 3")):
    ax.scatter(toy.motor[:, 0], toy.sensors[:, i], s=2, alpha=0.4)
    ax.set_title(name)
    ax.set_xlabel("m_1 (the other joint varies too)")
"""),
    md("In a simulation we may revisit **one** motor state many times: that is Eq. 1 measured directly. The world's variance is that of a uniform value, 1/12 ≈ 0.083."),
    code(f"""
{CHECK}
v_direct = variance.repeated_variance(toy, motor=[0.3, -0.2], n_repeats=1000, seed=0)
print("Var(s_i | m) at m = (0.3, -0.2):", np.round(v_direct, 3))
print("1/12 =", round(variance.UNIFORM_VARIANCE, 3))
"""),
    md(r"""
## 3. Without revisiting: k nearest neighbours

A robot never meets exactly the same $\mathbf m$ twice. Instead: take the $k$ samples whose motor states are nearest (each joint normalised to [-1, 1]) and treat them as "the same m". The variance over them estimates $\mathrm{Var}(s_i \mid \mathbf m)$.
"""),
    code(f"""
{CHECK}
v_knn = variance.knn_conditional_variance(toy.motor, toy.sensors, k=10)
body, world = variance.body_world_variance(v_knn, toy.is_body)
print(f"mean kNN variance: body {{body:.3f}}, world {{world:.3f}}")
"""),
    code("""
plt.figure(figsize=(5, 2.5))
plt.bar(range(6), v_knn.mean(0), color=np.where(toy.is_body, "tab:blue", "tab:orange"))
plt.xlabel("component (blue: body, orange: world)")
plt.ylabel("mean kNN variance")
plt.show()
"""),
    md("""
### Exercise 1
Before running anything: what happens to the body's and the world's estimated variance when k is 2, 10, 100 and 1000? Then check.
"""),
    solution("""
```python
for k in (2, 10, 100, 1000):
    v = variance.knn_conditional_variance(toy.motor, toy.sensors, k=k)
    print(k, np.round(variance.body_world_variance(v, toy.is_body), 4))
```
The world stays near 1/12 (it does not depend on m at all). The body's variance grows with k: far neighbours have other
postures, so the body's own motion leaks in. With k = 1000 of 2000 the "neighbourhood" is half the motor space and the body
looks almost as variable as the world. Small k (2) is unbiased for the body but noisy for everything.
"""),
    md("## 4. On Pepper's images\nThe same estimate, component by component, on the lesson's training images (k = 5)."),
    code("""
idx = np.flatnonzero(train_ds.body_mask().any((1, 2)))[:6]  # six samples where the arm is in view
var_maps = variance.knn_conditional_variance(train_ds.motor, train_ds.images, k=5, query=idx)
print("variance maps:", var_maps.shape, "(sample, height, width, RGB), in (image units in [0, 1])^2")
"""),
    code("""
fig = lessons.image_grid([("image", train_ds.images[idx]),
                          ("kNN Var(s|m)\\n(mean RGB)", var_maps.mean(-1)),
                          ("true body", train_ds.body_mask()[idx].astype(float))],
                         vmax={"kNN Var(s|m)\\n(mean RGB)": 0.08})
"""),
    code("""
body, world = variance.body_world_variance(var_maps, train_ds.body_mask()[idx][..., None])
print(f"mean kNN variance: body {body:.3f}, world {world:.3f} ({len(train_ds)} training samples)")
"""),
    md("""
How many samples you have matters a lot here. With the kit's 8000 training samples the body comes out clearly calmer
(measured: body about 0.025, world about 0.065 at k = 5), though far from zero: in 4 dimensions the 5 nearest postures
are still not the same posture, so the body's own motion leaks in, most at the arm's edges. With the 240-sample set that
CI uses (`BODYIMAGE_FAST=1`) the neighbours are so far apart that body and world hardly differ — section 6b explains why.
"""),
    md(r"""
## 5. Symmetrising the implication

Eq. 1 says *body ⇒ low variance*. To **find** the body we use *low variance ⇒ body*, i.e. a threshold $T$ on the variance.
This is only right if nothing else has a low variance: the world must vary. The paper does exactly this, with the
network's predicted error in place of the kNN variance (lessons 3–4).
"""),
    code("""
T_var = 0.01
pred = variance.variance_mask(var_maps, T_var)
iou = metrics.mask_match(pred, train_ds.body_mask()[idx])
print(f"mask match (IoU) at T = {T_var}:", np.round(iou, 2))
"""),
    md("### Exercise 2\nWhich threshold gives the best mean IoU on these six samples? Try a range of values."),
    solution("""
```python
true = train_ds.body_mask()[idx]
for t in (0.002, 0.005, 0.01, 0.02, 0.04):
    print(t, metrics.mask_match(variance.variance_mask(var_maps, t), true).mean().round(3))
```
Too small a T keeps only the most stable components (the upper arm near the shoulder); too large a T lets in the
calm parts of the world (uniform walls in some backgrounds). The best T sits between the two modes — lesson 4 finds it
without ground truth, with a Gaussian mixture.
"""),
    md("## 6. What breaks it\n### 6a. A world that does not vary\nIf the green wall were never replaced, the world would be as predictable as the body."),
    code(f"""
{CHECK}
flat = variance.toy_world(n=2000, n_motor=2, world="constant", seed=0)
v_flat = variance.knn_conditional_variance(flat.motor, flat.sensors, k=10)
body, world = variance.body_world_variance(v_flat, flat.is_body)
print(f"constant world: body {{body:.3f}}, world {{world:.3f}}")
"""),
    md("The world now has **zero** variance, less than the body: the symmetrised rule calls the whole world \"body\". This is why the paper composites varied backgrounds (lesson 2)."),
    md("### 6b. Too few samples for the motor dimension\nThe neighbourhood standing in for \"the same m\" grows like $n^{-1/d}$: with n fixed, more joints mean farther neighbours."),
    code(f"""
{CHECK}
dist = variance.knn_distance_vs_dimension(dims=(1, 2, 4, 8, 16), n=2000, k=10, seed=0)
sep = variance.separability_vs_dimension(dims=(1, 2, 4, 8, 16), n=2000, k=10, seed=0)
print("dimension          ", dist["dims"])
print("10th-NN distance   ", np.round(dist["mean_kth_distance"], 2))
print("body / world var.  ", np.round(sep["ratio"], 2))
"""),
    code("""
fig, axes = plt.subplots(1, 2, figsize=(9, 2.8))
axes[0].plot(dist["dims"], dist["mean_kth_distance"], "o-")
axes[0].set(xlabel="motor dimension d", ylabel="distance to 10th neighbour", xscale="log")
axes[1].plot(sep["dims"], sep["ratio"], "o-")
axes[1].axhline(1, color="k", ls=":")
axes[1].set(xlabel="motor dimension d", ylabel="body / world variance", xscale="log")
fig.tight_layout()
"""),
    md("### Exercise 3\nIn 8 dimensions, how many samples do you need for the body/world ratio to fall to what 4 dimensions gave with 2000?"),
    solution("""
```python
for n in (2000, 8000, 32000):
    print(n, np.round(variance.separability_vs_dimension(dims=(8,), n=n)["ratio"], 2))
```
The ratio falls slowly: a 4-fold increase of n shrinks the neighbourhood only by 4^(1/8) ≈ 1.19 in 8 dimensions.
This is the paper's "only theoretical limitation" (conclusion): the samples needed to estimate conditional statistics
grow fast with the motor dimension. A network that generalises smoothly (lesson 3) needs fewer than a kNN estimate.
"""),
    md("""
## Summary
- Eq. 1: body components have (near) zero variance given the motor state; world components do not.
- Reading it backwards (low variance ⇒ body) finds the body, but only if the world varies.
- kNN in normalised motor space estimates Var(s_i | m) without revisiting postures; k trades noise against the body's own motion.
- It degrades with the motor dimension for a fixed number of samples.
- Next: lesson 2 builds the data; lesson 3 replaces kNN by a network that predicts the image and its own error.
"""),
]

# --------------------------------------------------------------------------------------------------
NB02 = [
    md("""
# Lesson 2 — Making the data: Pepper, a green wall, and many backgrounds

**Objectives.** After this lesson you can
1. describe the motor babbling (4 joints, uniform in the paper's ranges);
2. render Pepper's view of its arm with the exact body mask;
3. explain why the green wall is replaced by varied backgrounds, and check how variable they are;
4. follow one sample through compositing at 240×320 and area downsampling to 60×80, and read the ground-truth mask.

**Estimated time:** 25 minutes.
"""),
    md("## 0. Setup"),
    code(SETUP_DATA + "from bodyimage_lite import backgrounds, dataset, figures\nfrom bodyimage_lite.config import ARM, SCENE\n"),
    md("## 1. Motor babbling\nEach posture draws the four right-arm joints uniformly and independently in the paper's ranges (radians)."),
    code(f"""
{CHECK}
for name, (lo, hi) in zip(ARM.joint_names, ARM.joint_ranges):
    print(f"{{name:15s}} [{{lo:+.1f}}, {{hi:+.1f}}] rad")
"""),
    code(f"""
{CHECK}
rng = np.random.default_rng(0)
motor = ARM.sample(rng, 3)
print(np.round(motor, 3))
"""),
    code("""
fig, axes = plt.subplots(1, 4, figsize=(11, 2.2), sharey=True)
for j, ax in enumerate(axes):
    ax.hist(train_ds.motor[:, j], bins=20, color="0.6")
    ax.set_title(ARM.joint_names[j], fontsize=9)
fig.tight_layout()
"""),
    md(f"""
## 2. The scene
qibullet's Pepper, turned by yaw 1.25π, head pitched down and turned right towards the arm, the bottom camera at 320×240,
and a green wall behind. Everything in view is either the wall or the arm; pybullet's segmentation buffer gives the body mask exactly.
"""),
    code("""
from bodyimage_lite.scene import PepperScene
scene = PepperScene()
print("head pitch, yaw:", SCENE.head_pitch, SCENE.head_yaw, "| camera", SCENE.camera_width, "x", SCENE.camera_height)
"""),
    code("""
rest = ARM.denormalise(np.zeros(4))  # the middle of every range: the paper's reference posture
rgb, mask = scene.render(rest)
fig, axes = plt.subplots(1, 2, figsize=(7, 2.6))
for ax, img, title in ((axes[0], rgb, f"render at {np.round(rest, 2)}"),
                       (axes[1], mask, f"body mask ({mask.mean():.1%} of pixels)")):
    ax.imshow(img, cmap="gray")
    ax.set_title(title, fontsize=9)
"""),
    md("### Exercise 1\nFind a posture in the ranges where the arm is completely out of view (about one posture in five)."),
    solution("""
```python
rng = np.random.default_rng(1)
for m in ARM.sample(rng, 30):
    _, msk = scene.render(m)
    if not msk.any():
        print("out of view:", np.round(m, 2))
        break
```
The network must learn these too: an empty arm region is also a prediction (the paper's Fig. 4, last column).
"""),
    md("""
## 3. Backgrounds
The paper replaced the green by photos a real Pepper took in an office (not public). The kit draws from photographs shipped
with installed packages (cropped, flipped, colour-jittered) and procedurally drawn rooms, half and half (`mixed`).
"""),
    code("""
bgs = backgrounds.make_backgrounds("mixed")
rng = np.random.default_rng(2)
samples = np.stack([bgs(rng) for _ in range(6)])
fig = lessons.image_grid([("backgrounds", samples)])
"""),
    md("Lesson 1 said the world must vary. How much does it, per component? (std over many backgrounds at 60×80.)"),
    code("""
n_bg = 100 if lessons.is_fast() else 400
stack = np.stack([dataset.area_downsample(bgs(rng), (60, 80)) for _ in range(n_bg)]) / 255.0
fig = figures.background_stats_figure(stack)
"""),
    md("""
A component whose background rarely changes would look "predictable" and be mistaken for body. The kit's developers saw it
with only two photos: a flower in the middle of the frame came out as body. A large, varied pool keeps every std well above 0.15.
"""),
    md("## 4. Compositing and downsampling\nOne sample: render, mask, background, composite at 240×320, then a box filter down to 60×80."),
    code("""
s = dataset.synthesize(scene, bgs, motor[0], np.random.default_rng(3))
fig = lessons.image_grid([("full size", np.stack([s["render"], np.repeat(s["mask"][..., None] * 255, 3, -1).astype(np.uint8),
                                                  s["background"], s["composite"]]))])
"""),
    code("""
fig = lessons.image_grid([("60x80", np.stack([s["clean"] / 255.0, np.repeat(s["coverage"][..., None], 3, -1),
                                             s["image"] / 255.0]))])
print("clean = arm over green; coverage = body fraction per pixel; image = what the network must predict")
"""),
    md("""
Area averaging keeps the edges honest: a pixel half covered by the arm is half arm, half background (so its value
depends on the background: the edges are where the body is least predictable — remember this in lesson 5).
The ground-truth mask is *coverage ≥ 0.5*.
"""),
    code("""
partial = ((s["coverage"] > 0) & (s["coverage"] < 1)).sum()
print(f"body pixels (coverage >= 0.5): {(s['coverage'] >= 0.5).sum()}, partly covered edge pixels: {partial}")
"""),
    md("## 5. The data set (like the paper's Fig. 3)\nThe arm on green, the background drawn for it, the composite, and the ground-truth mask."),
    code("fig = figures.dataset_figure(train_ds, n=6)"),
    code("""
visible = train_ds.body_mask().any((1, 2))
print(f"{len(train_ds)} samples; arm visible in {visible.mean():.0%}; "
      f"body covers {train_ds.body_mask()[visible].mean():.1%} of the image when visible")
"""),
    md("### Exercise 2\nWhich source is more variable per component: `photos` or `rooms`? Compare the median std of 100 backgrounds of each at 60×80."),
    solution("""
```python
for name in ("photos", "rooms"):
    src, r = backgrounds.make_backgrounds(name), np.random.default_rng(0)
    st = np.stack([dataset.area_downsample(src(r), (60, 80)) for _ in range(100)]) / 255.0
    print(name, "median std", np.median(st.std(0)).round(3), "min std", st.std(0).min().round(3))
```
Both vary a lot; rooms are more structured (a bright wall above a darker floor, like the paper's office images),
photos add texture and colour. Mixing them gives both the paper's statistics and high per-pixel variance.
"""),
    code("scene.close()"),
    md("""
## Summary
- Motor babbling: 4 joints, uniform, independent, in the paper's ranges.
- pybullet renders the view and gives the exact body mask; the green wall is then replaced by a background.
- Backgrounds must vary at every component, or parts of the world look like body.
- Compositing happens at 240×320; area averaging to 60×80 makes edge pixels mixtures; the ground truth is coverage ≥ 0.5.
- Make the full sets with `bodyimage generate --n 8000 --seed 0 --out data/pepper_train.npz` (and `--n 2000 --seed 1` for the test set).
"""),
]

# --------------------------------------------------------------------------------------------------
NB03 = [
    md("""
# Lesson 3 — The network: predicting the image and its own error

**Objectives.** After this lesson you can
1. trace a motor state through every layer of the two-branch network and account for its 162,918 parameters;
2. write the two losses and explain why the weight α starts at 0;
3. plot the learning-rate and α schedules;
4. run a short training yourself and load the lesson's trained model.

**Estimated time:** 30 minutes (the live training takes seconds in CI mode, under a minute otherwise).
"""),
    md("## 0. Setup"),
    code(SETUP_DATA + """import tempfile
from pathlib import Path
import torch
from bodyimage_lite import figures, inference, training
from bodyimage_lite.config import ModelConfig, profile
from bodyimage_lite.model import BodyImageNet, count_parameters
"""),
    md("""
## 1. The architecture
A dense trunk (4 → 192 → 576, SELU) reshaped to 3×12×16, then two branches with separate weights, one for the image ŝ and
one for the error ê. Each branch: three "deconvolutions" (nearest upsampling, then a 3×3 valid convolution) and three
convolutions; SELU everywhere except the last layer, a ReLU so that both outputs are ≥ 0. Shapes are (channels, height, width).
"""),
    code(f"""
{CHECK}
print(lessons.format_layer_table(lessons.layer_table()))
"""),
    code(f"""
{CHECK}
print("trainable parameters:", count_parameters(BodyImageNet(ModelConfig())))
"""),
    md("### Exercise 1\nWhy does the first upsampling go to 17×22 and not 15×20? And where do the 9,248 parameters of a 32→32 convolution come from?"),
    solution("""
A 3×3 convolution without padding ("valid") eats one pixel on each side: 17×22 becomes 15×20 (= 60/4 × 80/4).
The same for 32×42 → 30×40 and 68×88 → 66×86; the three final convolutions take 66×86 → 60×80.

A 3×3 convolution from 32 to 32 channels has 3·3·32·32 weights plus 32 biases:
```python
print(3 * 3 * 32 * 32 + 32)
```
"""),
    md(r"""
## 2. The two losses
$$L_{rec} = \mathrm{mean}\,|\hat s - s|, \qquad L_{err} = \mathrm{mean}\,\big|\hat e - |\hat s - s|\big|, \qquad L = L_{rec} + \alpha L_{err}.$$
The error branch learns to predict how wrong the image branch is. In the authors' code the target $|\hat s - s|$ is not
detached, so $L_{err}$'s gradient also reaches the image branch (`detach_error_target=False`, the kit's default).
"""),
    code("""
torch.manual_seed(0)
net0 = BodyImageNet(ModelConfig())
data = training.TrainingData(train_ds, torch.device("cpu"))
m, x = data.batch(torch.arange(8))
total, l_rec, l_err = training.losses(net0, m, x, alpha=0.5)
print(f"untrained network on 8 samples: L_rec {l_rec:.3f}, L_err {l_err:.3f}, L (alpha 0.5) {total:.3f}")
"""),
    md("## 3. Schedules\nAdam, the learning rate falling linearly from 1e-3 to 1e-5; α rising linearly from 0 to 1 over the first half. The paper's values:"),
    code(f"""
{CHECK}
cfg = profile("paper")
for it in (0, 12_500, 25_000, 49_999):
    print(f"iteration {{it:6d}}: lr {{training.lr_at(cfg, it):.2e}}, alpha {{training.alpha_at(cfg, it):.2f}}")
"""),
    code("""
fig, axes = plt.subplots(1, 2, figsize=(9, 2.6))
for name in ("paper", "quick"):
    c = lessons.schedule_curves(profile(name))
    axes[0].plot(c["iteration"], c["lr"], label=name)
    axes[1].plot(c["iteration"], c["alpha"], label=name)
axes[0].set(xlabel="iteration", ylabel="learning rate", yscale="log")
axes[1].set(xlabel="iteration", ylabel="alpha")
axes[1].legend()
fig.tight_layout()
"""),
    md("""
Why start α at 0? Early on ŝ is poor, so |ŝ − s| is a moving, meaningless target for the error branch.
First the image branch learns; then the error branch learns to predict the image branch's (now stable) errors.
"""),
    md("## 4. A short live training run\nThe `ci` profile under `BODYIMAGE_FAST=1` (30 iterations, 8 filters: seconds), else 200 iterations of 16 at the paper's size."),
    code("""
cfg_live = profile("ci") if lessons.is_fast() else profile("quick", iterations=200, batch_size=16, checkpoint_every=100)
run_dir = Path(tempfile.mkdtemp(prefix="lesson03_")) / "run"
model_file = training.train(train_ds, run_dir, cfg_live)
print("wrote", model_file.name, "in a temporary folder")
"""),
    code("""
history = np.loadtxt(run_dir / "losses.csv", delimiter=",", skiprows=1, ndmin=2)
fig = figures.loss_figure(history, cfg_live)
"""),
    md("A few dozen iterations do not make a body image: the prediction is a blur. The paper trained 50,000 iterations of 100 images (≈ 8 CPU hours)."),
    md("## 5. The lesson's trained model\nThe pretrained model when the kit ships one; otherwise a small model trained once for the lessons and cached."),
    code("net, T, source = lessons.lesson_model(train_ds)"),
    code("""
idx = np.flatnonzero(train_ds.body_mask().any((1, 2)))[:6]
s_hat, e_hat = inference.predict(net, train_ds.motor[idx])
fig = figures.results_figure(train_ds.images[idx], s_hat, e_hat, T)
"""),
    md("### Exercise 2\nTrain the live profile again with `detach_error_target=True`. Does L_rec change at the end? Why would it?"),
    solution("""
```python
cfg_d = profile("ci", detach_error_target=True) if lessons.is_fast() else \\
    profile("quick", iterations=200, batch_size=16, checkpoint_every=100, detach_error_target=True)
d_dir = Path(tempfile.mkdtemp(prefix="lesson03_detach_")) / "run"
training.train(train_ds, d_dir, cfg_d)
h_d = np.loadtxt(d_dir / "losses.csv", delimiter=",", skiprows=1, ndmin=2)
print("L_rec at the end: attached", history[-1, 2].round(4), "detached", h_d[-1, 2].round(4))
```
With the target attached, L_err also pushes ŝ so that |ŝ − s| becomes easier to predict; detached, only L_rec trains
the image branch. Early in training (α small) the two runs hardly differ; over a long run the authors' choice slightly
couples the branches.
"""),
    md("""
## Summary
- 4 → 192 → 576 → 3×12×16, then two branches of upsample+conv (×3) and conv (×3): 162,918 parameters at 60×80, 32 filters.
- L = L_rec + α L_err; α ramps from 0 so the error branch learns a stable target.
- LR falls linearly 1e-3 → 1e-5; the kit's `quick` profile compresses this into 6,000 iterations.
- `lessons.lesson_model()` gives you a trained model for lessons 4–6.
"""),
]

# --------------------------------------------------------------------------------------------------
NB04 = [
    md("""
# Lesson 4 — From predicted errors to a body mask: histogram, GMM, threshold

**Objectives.** After this lesson you can
1. compute the predicted errors of 100 training motor states and read their histogram (the paper's Fig. 5);
2. fit a 2-component Gaussian mixture and place T where the two posteriors are equal;
3. compare T with the paper's 0.056 and check that the low mode really is a body;
4. turn T into masks and masked predictions (the paper's Fig. 4).

**Estimated time:** 20 minutes.
"""),
    md("## 0. Setup"),
    code(SETUP_DATA + """from bodyimage_lite import figures, inference
from bodyimage_lite.config import PAPER_RESULTS
from bodyimage_lite.threshold import fit_threshold
net, T, source = lessons.lesson_model(train_ds)
"""),
    md("## 1. The predicted errors\nThe paper takes 100 random training motor states and looks at **every** component of ê: 100 × 60 × 80 × 3 values."),
    code("""
states = inference.threshold_states(train_ds.motor, n_states=100, seed=0)
_, errors = inference.predict(net, states)
print("errors:", errors.shape, f"= {errors.size:,} values; min {errors.min():.3f}, median {np.median(errors):.3f}")
"""),
    code("""
plt.figure(figsize=(6, 2.6))
plt.hist(errors.ravel(), bins=200, density=True, color="0.6")
plt.xlabel("predicted error ê"); plt.ylabel("density"); plt.yscale("log")
plt.show()
"""),
    md("""
A well-trained model gives two modes: a narrow one near 0 (the body, predictable) and a broad one (the world).
A model trained for seconds (CI mode) has no body mode yet: expect one lump.
"""),
    md(r"""
## 2. A mixture where we know the answer
Before trusting the GMM on the network, try it where the truth is known: 20 % "body" errors around 0.03, 80 % "world" around 0.2.
T is where $w_1\,\mathcal N(e; \mu_1, \sigma_1) = w_2\,\mathcal N(e; \mu_2, \sigma_2)$ between the two means.
"""),
    code(f"""
{CHECK}
rng = np.random.default_rng(0)
known = np.concatenate([rng.normal(0.03, 0.01, 20_000), rng.normal(0.20, 0.06, 80_000)]).clip(0)
r_known = fit_threshold(known, "gmm")
print(f"means {{np.round(r_known.means, 2)}}, weights {{np.round(r_known.weights, 2)}}, T = {{r_known.threshold:.2f}}")
print("body mode found:", r_known.body_mode_ok)
"""),
    md("## 3. The GMM on the network's errors"),
    code("""
result = lessons.fit_lesson_threshold(errors)
if result is None:
    print("no mixture has a crossing: the errors are not bimodal (a model that has not learnt yet)")
else:
    print(f"{result.method}: T = {result.threshold:.3f} (paper: {PAPER_RESULTS['threshold']}); {result.diagnosis}")
"""),
    code("""
if result is not None:
    fig = figures.histogram_figure(errors, result)
"""),
    md("""
**Is the low mode a body?** `body_mode_ok` checks, without any ground truth, that the low component is a minority,
with a mean far below the upper one and narrower. The kit's developers met a failure: with lumpy background errors the raw GMM
split the *background* in two and swallowed the body (T = 0.23). A GMM on log(ê) separated them. Both, side by side:
"""),
    code("""
for method in ("gmm", "gmm-log"):
    try:
        r = fit_threshold(errors, method)
        print(f"{method:8s} T = {r.threshold:.3f}  means {np.round(r.from_domain(r.means), 3)}  ok={r.body_mode_ok}")
    except Exception as e:
        print(f"{method:8s} failed: {e}")
"""),
    md("### Exercise 1\nRe-run the known mixture with a lumpy world: two world modes (0.16 and 0.29, 40 % each). What does the raw GMM do, and the log GMM?"),
    solution("""
```python
rng = np.random.default_rng(1)
lumpy = np.concatenate([rng.normal(0.03, 0.01, 20_000), rng.normal(0.16, 0.03, 40_000),
                        rng.normal(0.29, 0.04, 40_000)]).clip(0)
for method in ("gmm", "gmm-log"):
    r = fit_threshold(lumpy, method)
    print(method, round(r.threshold, 3), r.diagnosis)
```
With two components and three lumps, the raw mixture may spend both components on the two big world lumps and put T
between them (the failure above); `body_mode_ok` flags it. On the log scale the small body mode sits far from the rest and
gets its own component.
"""),
    md("## 4. Masks (the paper's Fig. 4)\nA component (pixel *and* channel) is body where ê ≤ T; R, G and B are decided separately."),
    code("""
T_use = result.threshold if result is not None else T
idx = np.random.default_rng(0).choice(len(train_ds), 8, replace=False)
s_hat, e_hat = inference.predict(net, train_ds.motor[idx])
fig = figures.results_figure(train_ds.images[idx], s_hat, e_hat, T_use)
"""),
    md("### Exercise 2\nHow much of the image does the mask keep at T/2, T and 2T? Which mistakes grow at 2T?"),
    solution("""
```python
for t in (T_use / 2, T_use, 2 * T_use):
    print(f"T = {t:.3f}: {inference.body_mask(e_hat, t).mean():.1%} of components called body")
```
A larger T lets in world components whose predicted error is lowish: calm regions of the background statistics
(the bright wall band, the dark floor band). A smaller T loses the arm's edges first, where ê is higher.
"""),
    md("""
## Summary
- The paper thresholds the network's **own predicted error**, with no ground truth: T at equal posteriors of a 2-component GMM.
- A bimodal histogram is the sign that the network found a predictable body.
- Check the low mode is a body (minority, low, narrow); fit on log(ê) when the world's errors are lumpy.
- The mask is per component: R, G, B may disagree at the edges.
"""),
]

# --------------------------------------------------------------------------------------------------
NB05 = [
    md("""
# Lesson 5 — How good is the body image? Mask match and appearance match

**Objectives.** After this lesson you can
1. compute the paper's two measures (IoU of masks; 1 − mean |ŝ − s| inside them) and their edge cases;
2. evaluate the lesson model on the test set and put the numbers beside the paper's;
3. draw the paper's Fig. 6;
4. say where the masks fail (the arm's edge, the hand, small or absent arms) and why.

**Estimated time:** 20 minutes.
"""),
    md("## 0. Setup"),
    code(SETUP_DATA + """from IPython.display import Markdown, display
from bodyimage_lite import figures, metrics
net, T, source = lessons.lesson_model(train_ds)
"""),
    md(r"""
## 1. The two measures, on a case you can check by hand
- *mask match* = #(predicted ∩ true) / #(predicted ∪ true), over components (R, G, B separately); 1 when both are empty.
- *appearance match* = 1 − mean |ŝ − s| over the intersection, s being the clean image (arm on green); 1 when the intersection is empty.
"""),
    code(f"""
{CHECK}
true = np.array([[[True, True], [False, False]]])          # 1 sample, 2x2 pixels: the top row is body
pred = np.zeros((1, 2, 2, 3), bool); pred[0, 0] = True; pred[0, 1, 0] = [True, False, False]  # + one extra R component
s_true = np.full((1, 2, 2, 3), 0.5); s_hat = s_true + 0.1
print("mask match:", metrics.mask_match(pred, true).round(3), "(6 / 7)")
print("appearance match:", metrics.appearance_match(s_hat, s_true, pred, true).round(3))
"""),
    md("## 2. The test set\nThe threshold comes from training motor states (lesson 4); the measures from test samples the network never saw."),
    code("""
ev = lessons.evaluate_lesson(net, T, test_ds)
print(f"{len(test_ds)} test samples, T = {T:.3f}: mask match {ev.mask_match.mean():.1%} ± {ev.mask_match.std():.1%}, "
      f"appearance match {ev.appearance_match.mean():.1%} ± {ev.appearance_match.std():.1%}")
"""),
    code("display(Markdown(lessons.comparison_table(ev)))"),
    md("""
The paper trained for 5 M images. The kit's pretrained model is much shorter; a CI-mode model (seconds) is near chance.
Read your numbers with the model's source (printed by the setup cell) in mind.
"""),
    md("## 3. The paper's Fig. 6\nRows: true mask, predicted mask, their agreement (white both, red extra, blue missed), the arm in the intersection, predicted, and the difference ×5."),
    code("""
rng = np.random.default_rng(0)
vis = np.flatnonzero(ev.arm_visible)
idx = rng.choice(vis, min(6, len(vis)), replace=False)
fig = figures.evaluation_figure(test_ds.clean[idx], ev.true_mask[idx], ev.s_hat[idx], ev.pred_mask[idx],
                                ev.mask_match[idx], ev.appearance_match[idx])
"""),
    md("## 4. Where it fails\nWhich wrong components lie on the arm's edge (within 1 pixel of the true boundary), inside the body, or out in the world?"),
    code("""
fails = lessons.where_masks_fail(ev, width=1)
print(f"wrong components: {fails['edge']:.0%} on the edge band (which is only {fails['edge_area']:.0%} of the image), "
      f"{fails['body_interior']:.0%} missed inside the body, {fails['world']:.0%} extra in the world")
"""),
    code("""
fig, axes = plt.subplots(1, 2, figsize=(9, 2.8))
im = axes[0].imshow(lessons.error_rate_map(ev), cmap="magma", vmin=0, vmax=1)
axes[0].set_title("how often each pixel's mask is wrong"); fig.colorbar(im, ax=axes[0], fraction=0.04)
axes[1].imshow(ev.true_mask.mean(0), cmap="gray"); axes[1].set_title("how often each pixel is body")
for row in lessons.mask_match_by_arm_size(ev):
    print(f"arm covers {row['from']:.0%}-{row['to']:.0%}: n = {row['n']:4d}, mask match {row['mask_match']:.1%}")
"""),
    md("""
Why there?
- **Edges.** A pixel on the arm's outline is part arm, part background after area averaging (lesson 2), so its value
  depends on the unpredictable world; and a small change of posture moves the outline across it. Its predicted error is
  in between the two modes.
- **The hand.** It is farthest from the shoulder: a small change of any joint moves it the most, so its appearance is the
  hardest to predict as a function of m (the paper makes the same observation). The upper arm, near the camera, is the most stable.
- **Small or absent arms.** IoU of a tiny mask is fragile (a few wrong components are a large share), and with no arm in
  view, any predicted body component makes the IoU 0.
"""),
    md("### Exercise 1\nShow Fig. 6 for the four worst test samples in which the arm is visible. What do they have in common?"),
    solution("""
```python
worst = vis[np.argsort(ev.mask_match[vis])[:4]]
fig = figures.evaluation_figure(test_ds.clean[worst], ev.true_mask[worst], ev.s_hat[worst], ev.pred_mask[worst],
                                ev.mask_match[worst], ev.appearance_match[worst])
print("arm area:", ev.true_mask[worst].mean((1, 2)).round(3))
```
Usually small arms (a hand or forearm entering at the image border) or postures where the prediction is blurred.
"""),
    md("### Exercise 2\nIs the GMM's T the best threshold for mask match on the test set? Try 0.6 T to 1.6 T. (Careful: choosing T on the test set is cheating for a reported number.)"),
    solution("""
```python
from bodyimage_lite.inference import body_mask
for f in (0.6, 0.8, 1.0, 1.2, 1.6):
    pm = body_mask(ev.e_hat, f * T)
    print(f"{f:.1f} T = {f * T:.3f}: mask match {metrics.mask_match(pm, ev.true_mask).mean():.1%}")
```
The GMM's T is chosen without labels; the best fixed T (with labels) is often a little different. The developers measured
a 9-point gap on an early model (60 % vs 69 %). The paper's T needs no ground truth at all — that is the point.
"""),
    md("""
## Summary
- Mask match is an IoU over components; appearance match is 1 − mean |ŝ − s| inside the matched mask.
- The paper reached 88.8 ± 13.3 % and 98.3 ± 0.7 % after 5 M training images; compare your model knowing how long it trained.
- Errors concentrate on the edges and the hand, where the image changes fastest with the posture, and on small arms.
"""),
]

# --------------------------------------------------------------------------------------------------
NB06 = [
    md("""
# Lesson 6 — Exploring the motor space: the network as a generative model

**Objectives.** After this lesson you can
1. drive the network with four joint sliders and read its four outputs (image, error, mask, masked image);
2. explain what the sliders refuse, and why the network should not be asked outside its ranges;
3. reproduce the paper's Fig. 7: each joint swept from one end of its range to the other.

**Estimated time:** 15 minutes.
"""),
    md("## 0. Setup"),
    code(SETUP_DATA + """from bodyimage_lite import widgets
from bodyimage_lite.config import ARM
net, T, source = lessons.lesson_model(train_ds)
"""),
    md("""
## 1. The explorer
Move the sliders (radians, each joint within its babbling range). Panels: the predicted image ŝ, the predicted error ê,
the mask ê ≤ T and the masked prediction. The last slider moves T itself.
"""),
    code(f"""
{IGNORE}
explorer = widgets.MotorExplorer(net, T)
explorer.widget()
"""),
    md("The same explorer without sliders, from code:"),
    code("""
explorer.set_joint("RShoulderPitch", 0.5)
views = explorer.views()
print({name: a.shape for name, a in views.items()})
print(explorer.caption())
"""),
    md("The network only saw postures inside the babbling ranges; the explorer refuses others, and says which joint and range:"),
    code(f"""
{CHECK}
try:
    explorer.set_joint("RElbowRoll", 1.5)
except ValueError as err:
    print("refused:", err)
"""),
    md("## 2. The paper's Fig. 7\nFrom the reference posture (the middle of every range), each joint in turn swept over its range; two rows per joint: ŝ and the masked ŝ."),
    code("fig = widgets.sweep(net, T, n_steps=9)"),
    code("""
for joint in ARM.joint_names:
    motor, s_hat, e_hat = widgets.sweep_views(net, joint, n_steps=9)
    print(f"{joint:15s} body fraction along the sweep:", np.round((e_hat <= T).mean((1, 2, 3)), 2))
"""),
    md("""
With a well-trained model the arm moves smoothly and the mask follows it: the network generalises over the whole motor
space, including postures it never saw exactly. A barely-trained model shows nearly the same blur everywhere.
"""),
    md("### Exercise 1\nFind, among 500 random postures, the one whose predicted body covers the most of the image. Set the explorer to it."),
    solution("""
```python
from bodyimage_lite.inference import predict
cand = ARM.sample(np.random.default_rng(0), 500)
_, e = predict(net, cand)
best = cand[np.argmax((e <= T).mean((1, 2, 3)))]
explorer.set_motor(best)
print(explorer.caption())
```
Usually the shoulder pitched down and the elbow bent, bringing the upper arm close to the camera.
"""),
    md("### Exercise 2\nWhat does the network predict *outside* its ranges? Bypass the checks with the raw network (normalised input 1.5 on one joint)."),
    solution("""
```python
import torch
with torch.no_grad():
    s, e = net(torch.tensor([[1.5, 0.0, 0.0, 0.0]]))
e = e[0].permute(1, 2, 0).numpy()
print(f"body fraction at T: {(e <= T).mean():.1%}")
plt.imshow(s[0].permute(1, 2, 0).clamp(0, 1).numpy()); plt.show()
```
Extrapolation is not controlled by any training data: the image may still look like an arm, or not, and the predicted
error has no reason to be right there. That is why `predict` and the explorer refuse such postures.
"""),
    md("""
## Summary
- The network is a deterministic conditional generative model: any posture in range gives an image, an error and a mask.
- The explorer refuses postures outside the babbling ranges, naming the joint and the range.
- Fig. 7: sweeping each joint shows whether the body image stays consistent across the motor space.
"""),
]

NOTEBOOKS = {
    "01_variance_reasoning": NB01,
    "02_data_synthesis": NB02,
    "03_network_training": NB03,
    "04_histogram_gmm_threshold": NB04,
    "05_quantitative_evaluation": NB05,
    "06_motor_space_explorer": NB06,
}


def build(name: str, cells) -> nbformat.NotebookNode:
    nb = new_notebook(cells=[nbformat.from_dict(c) for c in cells])
    nb.metadata = {
        "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
        "language_info": {"name": "python", "pygments_lexer": "ipython3"},
    }
    return nb


def strip(nb) -> None:
    """Keep outputs only for the checked cells; no execution counts, no widget state."""
    nb.metadata.pop("widgets", None)
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        checked = cell.source.lstrip().startswith(CHECK)
        cell.metadata = {}
        if not checked:
            cell.outputs = []
            cell.execution_count = None
        elif cell.execution_count is None:
            # nbval compares only cells whose reference was run (execution_count set).
            raise RuntimeError(f"checked cell was not executed (run without --no-execute):\n{cell.source}")


def with_solutions(nb) -> nbformat.NotebookNode:
    """A copy where each solution's ```python blocks follow it as code cells (to check that they run)."""
    import copy
    import re

    out = copy.deepcopy(nb)
    cells = []
    for cell in out.cells:
        cells.append(cell)
        if cell.cell_type == "markdown" and cell.source.startswith("<details>"):
            for block in re.findall(r"```python\n(.*?)```", cell.source, flags=re.S):
                cells.append(new_code_cell(block))
    out.cells = cells
    return out


def execute(nb, timeout: int = 900) -> None:
    from nbclient import NotebookClient

    os.environ["BODYIMAGE_FAST"] = "1"
    NotebookClient(nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("only", nargs="*", help="notebook name prefixes, e.g. 01 05 (default: all)")
    ap.add_argument("--no-execute", action="store_true", help="build and validate only, write nothing")
    ap.add_argument("--check-solutions", action="store_true",
                    help="run each notebook with its solutions as code cells; write nothing")
    ap.add_argument("--full-copy", metavar="DIR", help="also write the executed notebooks, all outputs kept, to DIR")
    args = ap.parse_args(argv)
    for name, cells in NOTEBOOKS.items():
        if args.only and not any(name.startswith(p) for p in args.only):
            continue
        nb = build(name, cells)
        for i, cell in enumerate(nb.cells):  # stable ids: diffs stay small
            cell["id"] = f"{name[:2]}-{i:02d}"
        if args.check_solutions:
            t0 = time.perf_counter()
            execute(with_solutions(nb))
            print(f"{name}: ran with its solutions in {time.perf_counter() - t0:.0f} s")
            continue
        if not args.no_execute:
            t0 = time.perf_counter()
            execute(nb)
            print(f"{name}: executed in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
            if args.full_copy:
                Path(args.full_copy).mkdir(parents=True, exist_ok=True)
                nbformat.write(nb, Path(args.full_copy) / f"{name}.ipynb")
        if args.no_execute:
            nbformat.validate(nb)
            print(f"built {name} ({len(nb.cells)} cells); not written (it would lack the checked outputs)")
            continue
        strip(nb)
        nbformat.validate(nb)
        nbformat.write(nb, HERE / f"{name}.ipynb")
        print(f"wrote notebooks/{name}.ipynb")
    return 0


if __name__ == "__main__":
    sys.exit(main())
