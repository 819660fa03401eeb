"""Training the forward model and its error predictor: L = L_rec + alpha * L_err (paper, Sec. III).

Adam; the LR falls linearly from ``lr_start`` to ``lr_end`` over the run; alpha rises linearly
from 0 to 1 over the first ``alpha_fraction`` of it; mini-batches are drawn with replacement.
A run folder holds config.json, environment.json, losses.csv, checkpoint.pt, model.pt and
figures (``bodyimage_lite.runs``). ``resume=True`` continues a stopped run exactly.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import importlib.metadata as md
import io
import platform
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from bodyimage_lite import hardware
from bodyimage_lite.config import ModelConfig, SettingError, ThresholdConfig, TrainConfig
from bodyimage_lite.devices import (
    autocast,
    micro_batch_candidates,
    prepare_model,
    resolve_device,
    resolve_micro_batch,
    resolve_precision,
)
from bodyimage_lite.figures import loss_figure, progress_figure, save_figure
from bodyimage_lite.inference import predict
from bodyimage_lite.losses import paper_losses
from bodyimage_lite.model import BodyImageNet
from bodyimage_lite.runs import (
    CHECKPOINT,
    CHECKPOINT_FORMAT,
    MODEL_FILE,
    ModelFileError,
    check_unlocked,
    has_checkpoint,
    is_finished,
    load_checkpoint,
    load_model,
    model_path,
    read_json,
    run_lock,
    run_settings_changed,
    save_checkpoint,
    save_model,
    save_threshold,
    write_json,
    write_losses,
)
from bodyimage_lite.schedules import alpha_at, lr_at
from bodyimage_lite.threshold import ThresholdError, threshold_for_model

# A run of this many iterations or more on a CPU in fp32 times its micro-batch choices at its start
# (choose_micro_batch: seconds, against the minutes such a run trains); a shorter one takes the rule.
MEASURE_MICRO_BATCH_FROM = 1000
DEAD_ROWS = 30  # logged rows (10 iterations each) of e_hat == 0 everywhere before we call it dead
# A branch whose ê no longer changes with the posture is dead too (it cannot tell the body from the world)
# though L_err does not show it: ê's spread across postures (:func:`error_spread`) below DEAD_SPREAD (a
# trained network's is 0.04, living runs' >= 0.005 from iteration 30, a frozen one's 2e-6;
# docs/experiments.md, "Why the error branch dies") at FROZEN_CHECKS checks FROZEN_EVERY iterations apart.
DEAD_SPREAD = 1e-4
FROZEN_EVERY, FROZEN_CHECKS = 100, 3
FROZEN_POSTURES = 32  # the first training samples' motor states, the same at every check


class DeadErrorBranchError(SettingError):
    """The error branch's final ReLU died: it predicts zero error everywhere and gets no gradient."""


def training_step(
    model, opt, m, x, alpha: float, loss_fn, device, precision: str, micro_batch: int, grad_clip: float = 0.0
):
    """One Adam step on the batch (motor ``m`` (B, n_joints), images ``x`` (B, 3, h, w) in [0, 1]).

    L = L_rec + alpha * L_err, with ``loss_fn(s_hat, e_hat, x) -> (L_rec, L_err)`` batch means;
    the batch goes forward and backward ``micro_batch`` images at a time, each chunk's loss
    weighted by its share of the batch, so the summed gradient is the whole batch's (exactly so
    in real arithmetic; one chunk is bit for bit the plain step); ``grad_clip`` > 0 clips the summed
    gradient's global norm to it before the step. Returns (L, L_rec, L_err), scalar
    tensors (read with ``.item()``, which waits for a GPU, only when they are logged).
    """
    opt.zero_grad(set_to_none=True)
    n, l_rec_sum, l_err_sum = len(m), 0.0, 0.0
    for mc, xc in zip(m.split(micro_batch), x.split(micro_batch)):
        share = len(mc) / n
        with autocast(device, precision):
            s_hat, e_hat = model(mc)
            l_rec, l_err = loss_fn(s_hat, e_hat, xc)
            loss = (l_rec + alpha * l_err) * share
        loss.backward()
        l_rec_sum = l_rec_sum + share * l_rec.detach()
        l_err_sum = l_err_sum + share * l_err.detach()
    if grad_clip > 0:
        torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
    opt.step()
    return l_rec_sum + alpha * l_err_sum, l_rec_sum, l_err_sum


def error_spread(e_hat: torch.Tensor) -> float:
    """How much the predicted error ê ((N, 3, h, w), N >= 2 postures, >= 0) changes with the posture: its
    standard deviation across the N postures, averaged over the (3, h, w) components."""
    return float(e_hat.float().std(0).mean())


def make_optimizer(model: BodyImageNet, cfg: TrainConfig) -> torch.optim.Optimizer:
    """Adam (the paper's) or AdamW (``cfg.optimizer``, decoupled ``weight_decay``). With ``error_lr_scale``
    != 1 the error branch is a parameter group of its own, whose ``lr_scale`` the loop multiplies the
    schedule's LR by."""
    error = list(model.error_branch.parameters())
    if cfg.error_lr_scale != 1.0:
        mine = {id(p) for p in error}
        rest = [p for p in model.parameters() if id(p) not in mine]
        groups = [{"params": rest, "lr_scale": 1.0}, {"params": error, "lr_scale": cfg.error_lr_scale}]
    else:
        groups = [{"params": list(model.parameters())}]
    if cfg.optimizer == "adamw":
        return torch.optim.AdamW(groups, lr=cfg.lr_start, weight_decay=cfg.weight_decay)
    return torch.optim.Adam(groups, lr=cfg.lr_start)


class WeightAverage:
    """An exponential moving average of a network's weights (``ema_decay``, the kit's lever): after each
    step, avg <- avg + (1 - d) (w - avg) with d = min(decay, (1 + t) / (10 + t)) at step t, so that the
    first steps do not keep the initial weights for long. Kept in float32 on the model's device."""

    def __init__(self, model: BodyImageNet, decay: float):
        self.decay, self.steps = decay, 0
        self.average = {k: v.detach().float().clone() for k, v in model.state_dict().items()}

    @torch.no_grad()
    def update(self, model: BodyImageNet) -> None:
        d = min(self.decay, (1 + self.steps) / (10 + self.steps))
        for k, v in model.state_dict().items():
            self.average[k].lerp_(v.detach().float(), 1.0 - d)
        self.steps += 1

    def state_dict(self) -> dict:
        """The averaged weights, on the CPU (a model's state dict)."""
        return {k: v.cpu().contiguous() for k, v in self.average.items()}

    def load_state_dict(self, state: dict, steps: int) -> None:
        for k, v in state.items():
            self.average[k].copy_(v)
        self.steps = int(steps)


def _model_config(data, cfg: TrainConfig) -> ModelConfig:
    """The network a run of ``cfg`` on ``data`` trains: the data's image size and joints, the run's filters."""
    h, w = data.size
    arm = data.arm
    return ModelConfig(
        height=h, width=w, filters=cfg.filters, init=cfg.init, n_motor=arm.n_joints, joints=arm.joint_names
    )


@contextlib.contextmanager
def _throwaway_network(data, cfg: TrainConfig, device):
    """A fresh network of ``cfg``'s size for ``data`` and its optimiser, to time steps on; torch's random
    state is as it was afterwards."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)
        model = prepare_model(BodyImageNet(_model_config(data, cfg)), device)
        yield model, make_optimizer(model, cfg), TrainingData(data, device)


def measure_speed(data, cfg: TrainConfig, seconds: float = 10.0) -> float:
    """This machine's training speed for ``cfg`` on ``data``, in images/s: a throwaway network of the
    run's size trained for about ``seconds`` (after two untimed steps, which set the kernels up) on
    the path :func:`train` takes (micro-batches by ``devices.resolve_micro_batch``'s rule, within a
    few per cent of what a long run measures for itself). Leaves torch's random state as it was."""
    device = resolve_device(cfg.device)
    precision = resolve_precision(cfg.precision, device)
    micro_batch = resolve_micro_batch(cfg.micro_batch, cfg.batch_size, device, precision)
    with _throwaway_network(data, cfg, device) as (model, opt, tensors):
        steps, t0 = 0, None
        while t0 is None or time.perf_counter() - t0 < seconds or steps < 3:
            m, x = tensors.batch(torch.randint(tensors.n, (cfg.batch_size,)).to(device))
            loss, _, _ = training_step(
                model, opt, m, x, 0.5, paper_losses, device, precision, micro_batch, cfg.grad_clip
            )
            loss.item()  # waits for a GPU
            steps += 1
            if steps == 2 and t0 is None:
                t0, steps = time.perf_counter(), 0
    return steps * cfg.batch_size / (time.perf_counter() - t0)


def time_micro_batches(
    model, opt, m, x, device, precision: str, candidates: list[int], rounds: int = 3, grad_clip: float = 0.0
) -> dict[int, float]:
    """Images/s of the training step on the batch (``m``, ``x``) in each micro-batch size of
    ``candidates``: one untimed step each (kernels set up), then ``rounds`` rounds that time each in
    turn (at least 64 images a time), interleaved because a shared machine drifts; the median of each.
    The model's weights take these steps: give it a throwaway network."""

    def step(micro_batch):
        loss, _, _ = training_step(
            model, opt, m, x, 0.5, paper_losses, device, precision, micro_batch, grad_clip
        )
        loss.item()  # waits for a GPU

    batch = len(m)
    steps = max(1, round(64 / batch))
    rates: dict[int, list[float]] = {c: [] for c in candidates}
    for c in candidates:
        step(c)
    for _ in range(rounds):
        for c in candidates:
            t = time.perf_counter()
            for _ in range(steps):
                step(c)
            rates[c].append(steps * batch / (time.perf_counter() - t))
    return {c: statistics.median(r) for c, r in rates.items()}


def choose_micro_batch(data, cfg: TrainConfig, device, precision: str) -> tuple[int, dict[int, float]]:
    """The fastest micro-batch for ``cfg`` on this machine, measured: each of
    ``devices.micro_batch_candidates`` timed on a throwaway network (:func:`time_micro_batches`; 11-13 s
    at batch 32 and 29-35 s at batch 100 on a 2-core AVX2 EPYC, docs/speed.md). Returns (the fastest, images/s of
    each); with one candidate (bf16, a GPU) it, untimed, and ``{}``. Leaves torch's random state as it was."""
    candidates = micro_batch_candidates(cfg.batch_size, device, precision)
    if len(candidates) == 1:
        return candidates[0], {}
    with _throwaway_network(data, cfg, device) as (model, opt, tensors):
        m, x = tensors.batch(torch.randint(tensors.n, (cfg.batch_size,)).to(device))
        rates = time_micro_batches(model, opt, m, x, device, precision, candidates, grad_clip=cfg.grad_clip)
    return max(candidates, key=rates.__getitem__), rates


def _run_micro_batch(data, out: Path, cfg: TrainConfig, resume: bool, device, precision: str):
    """The micro-batch this run trains with, and the rates it was chosen by (or None): ``--micro-batch``
    when set; on resume, the one the run's last sitting on this kind of device and precision used
    (``environment.json``), so a continued run takes the same arithmetic; a run of at least
    :data:`MEASURE_MICRO_BATCH_FROM` iterations measures it (:func:`choose_micro_batch`); a shorter one
    takes ``devices.resolve_micro_batch``'s rule."""
    rule = resolve_micro_batch(cfg.micro_batch, cfg.batch_size, device, precision)
    if cfg.micro_batch or len(micro_batch_candidates(cfg.batch_size, device, precision)) == 1:
        return rule, None
    if resume:
        env = read_json(out / "environment.json") or {}
        sittings = [env, *env.get("resumed", [])]
        same = [
            s["micro_batch"]
            for s in sittings
            if s.get("device") == str(device) and s.get("precision") == precision and s.get("micro_batch")
        ]
        if same:
            return same[-1], None
    if cfg.iterations < MEASURE_MICRO_BATCH_FROM:
        return rule, None
    return choose_micro_batch(data, cfg, device, precision)


class TrainingData:
    """Training tensors kept as uint8 (NHWC) on the device; batches become float [0, 1] NCHW."""

    def __init__(self, ds, device: torch.device):
        self.motor = torch.from_numpy(ds.arm.normalise(ds.motor)).to(device)
        self.images = torch.from_numpy(np.ascontiguousarray(ds.images)).to(device)  # (N, h, w, 3) uint8
        self.n = len(ds)

    def batch(self, index: torch.Tensor):
        m = self.motor[index]
        # NHWC uint8 permuted to NCHW is channels_last in memory: no copy needed on CPU.
        x = self.images[index].permute(0, 3, 1, 2).float().div_(255.0)
        return m, x


def _environment(device, precision, micro_batch: int, rates: dict[int, float] | None = None) -> dict:
    env = {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "device": str(device),
        "precision": precision,
        # the fast path chosen for this machine (resolve_micro_batch, prepare_model)
        "micro_batch": micro_batch,
        # images/s of each micro-batch size, timed at this sitting's start (choose_micro_batch), if it was
        **({"micro_batch_rates": {str(c): round(r, 1) for c, r in rates.items()}} if rates else {}),
        "memory_format": "channels_last" if device.type == "cpu" else "contiguous",
        "threads": torch.get_num_threads(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        # speed and bf16 rounding depend on it (docs/speed.md): the model name and the instruction sets
        "cpu": dataclasses.asdict(hardware.cpu()),
    }
    if device.type == "cuda":
        env["gpu"] = torch.cuda.get_device_name(device)
    with contextlib.suppress(md.PackageNotFoundError):
        env["numpy"] = md.version("numpy")
    return env


def _save_checkpoint(
    path: Path, model, opt, gen: torch.Generator, it: int, history: list, cfg, average=None
) -> None:
    payload = {
        "format": CHECKPOINT_FORMAT,
        "iteration": it,
        "train_config": dataclasses.asdict(cfg),
        "model": {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()},
        "optimizer": opt.state_dict(),
        "generator": gen.get_state(),
        "torch_rng": torch.get_rng_state(),
        "history": history,
    }
    if average is not None:  # the weight average: what the run's model is (runs.Checkpoint.model)
        payload["ema"], payload["ema_steps"] = average.state_dict(), average.steps
    save_checkpoint(path.parent, payload)  # the one it replaces kept beside it (runs.load_checkpoint)


@dataclass
class TrainingResult:
    """Where a training call left its run: the folder, the iteration reached, finished or not."""

    folder: Path
    iteration: int
    finished: bool

    @property
    def model_file(self) -> Path:
        """``model.pt`` (exists once the run is finished)."""
        return self.folder / MODEL_FILE


def _check_settings(cfg: TrainConfig, out: Path, resume: bool) -> None:
    if cfg.iterations < 1:
        raise SettingError(f"iterations must be at least 1; got {cfg.iterations}", "iterations")
    if cfg.batch_size < 1:
        raise SettingError(f"batch_size must be at least 1; got {cfg.batch_size}", "batch_size")
    if not 0.0 <= cfg.warmup_fraction < 1.0:
        raise SettingError(
            f"warmup_fraction must be in [0, 1), a fraction of the run; got {cfg.warmup_fraction}",
            "warmup_fraction",
        )
    _check_levers(cfg)
    if cfg.filters < 4 or cfg.filters % 4:
        raise SettingError(
            f"filters must be a multiple of 4 (the branches use f, f/2, f/4); got {cfg.filters}", "filters"
        )
    ckpt = out / CHECKPOINT
    finished = is_finished(out)
    if resume:
        if not has_checkpoint(out):
            raise SettingError(f"resuming needs {ckpt}, which does not exist; start the run afresh", "resume")
        changed = run_settings_changed(out, cfg)  # settings added since the run started: their defaults
        if changed != []:
            which = "its config.json is missing" if changed is None else f"in {', '.join(changed)}"
            raise SettingError(
                f"the settings differ from the run's config.json in {out} ({which}); resume with the same "
                "settings",
                "resume",
            )
        if finished:  # resuming would rewrite its records
            raise SettingError(
                f"{out} holds a finished run (its model.pt is there): there is nothing to resume. Evaluate "
                "it, or train a longer run into another folder",
                "resume",
            )
    elif finished or has_checkpoint(out):
        state = "finished (its model.pt is there); evaluate it" if finished else "stopped half-way; resume it"
        raise SettingError(f"{out} already holds a run, {state}, or choose another output folder", "resume")


def _check_levers(cfg: TrainConfig) -> None:
    """The levers beyond the paper (config.TrainConfig): each value in words when it cannot be used."""
    if cfg.lr_shape not in ("linear", "cosine"):
        raise SettingError(
            f"lr_shape must be 'linear' (the paper's) or 'cosine'; got {cfg.lr_shape!r}", "lr_shape"
        )
    if cfg.optimizer not in ("adam", "adamw"):
        raise SettingError(
            f"optimizer must be 'adam' (the paper's) or 'adamw'; got {cfg.optimizer!r}", "optimizer"
        )
    if cfg.weight_decay < 0 or (cfg.weight_decay > 0 and cfg.optimizer != "adamw"):
        raise SettingError(
            f"weight_decay must be >= 0, and needs optimizer 'adamw'; got {cfg.weight_decay:g} with "
            f"{cfg.optimizer!r}",
            "weight_decay",
        )
    if not 0.0 <= cfg.ema_decay < 1.0:
        raise SettingError(f"ema_decay must be in [0, 1) (0: no average); got {cfg.ema_decay:g}", "ema_decay")
    if cfg.grad_clip < 0:
        raise SettingError(f"grad_clip must be >= 0 (0: no clipping); got {cfg.grad_clip:g}", "grad_clip")
    if cfg.error_lr_scale <= 0:
        raise SettingError(f"error_lr_scale must be > 0; got {cfg.error_lr_scale:g}", "error_lr_scale")


def _load_start_weights(model: BodyImageNet, start_from) -> None:
    """Copy a trained model's weights (``start_from``: run folder or model.pt) into ``model``."""
    try:
        source, _ = load_model(model_path(start_from))
    except ModelFileError as e:
        raise SettingError(f"cannot start from {start_from}: {e}", "start_from") from None
    if dataclasses.replace(source.config, init=model.config.init) != model.config:  # init no longer matters
        raise SettingError(
            f"cannot start from {start_from}: its network ({source.config}) differs from this run's "
            f"({model.config}); start from a model of the same joints, image size and filters",
            "start_from",
        )
    model.load_state_dict(source.state_dict())


def train(
    data,
    out,
    cfg: TrainConfig,
    resume: bool = False,
    progress: bool = True,
    progress_sample: int | None = None,
    until: int | None = None,
    loss_fn=None,
) -> TrainingResult:
    """Train on a loaded data set ``data`` into run folder ``out`` (see ``bodyimage_lite.runs``).

    ``resume``: continue from ``checkpoint.pt`` exactly (same RNG streams, same final weights).
    ``until``: stop after that iteration with a checkpoint written (``resume`` continues later).
    ``loss_fn(s_hat, e_hat, s) -> (L_rec, L_err)``: replaces :func:`paper_losses` (lesson 03).
    Ctrl-C writes a checkpoint, then raises KeyboardInterrupt. The run folder is locked while it
    trains (:func:`bodyimage_lite.runs.run_lock`): a second process is refused, naming this one.
    """
    out = Path(out)
    device = resolve_device(cfg.device)
    precision = resolve_precision(cfg.precision, device)
    _check_settings(cfg, out, resume)
    with run_lock(out):  # one process a run folder
        return _train(data, out, cfg, resume, progress, progress_sample, until, loss_fn, device, precision)


def _begin(
    data, out: Path, cfg: TrainConfig, resume: bool, mcfg: ModelConfig, device, precision, micro_batch, rates
):
    """A run's starting state: (model, optimiser, batch sampler, weight average or None, iteration,
    loss history), fresh (its config.json and environment.json written) or from its checkpoint."""
    torch.manual_seed(cfg.seed)
    model = prepare_model(BodyImageNet(mcfg), device)
    opt = make_optimizer(model, cfg)
    gen = torch.Generator(device="cpu").manual_seed(cfg.seed + 1)
    start, history = 0, []
    if resume:
        # the newest checkpoint, or the one before it when the newest is damaged (with a note)
        ck = load_checkpoint(out, "resume", set_aside=True).state
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        gen.set_state(ck["generator"])
        torch.set_rng_state(ck["torch_rng"])
        start, history = ck["iteration"], ck["history"]
        # a run continued on another machine says so: each sitting's machine, from the iteration it began at
        env = read_json(out / "environment.json") or {}
        env.setdefault("resumed", []).append(
            {"at_iteration": start, **_environment(device, precision, micro_batch, rates)}
        )
        write_json(out / "environment.json", env)
    else:
        if cfg.start_from:
            _load_start_weights(model, cfg.start_from)
        data_record = {"path": str(data.path) if data.path else None, "n": len(data)}
        data_record.update({k: data.meta.get(k) for k in ("seed", "backgrounds", "scenario")})
        data_record["size"] = list(data.size)
        for derived in ("subset_of", "halved_from"):  # ``Dataset.subset``, ``Dataset.halved``
            if derived in data.meta:
                data_record[derived] = data.meta[derived]
        record = {"train": dataclasses.asdict(cfg), "model": dataclasses.asdict(mcfg), "data": data_record}
        write_json(out / "config.json", record)
        write_json(out / "environment.json", _environment(device, precision, micro_batch, rates))
    average = WeightAverage(model, cfg.ema_decay) if cfg.ema_decay > 0 else None  # from the start weights
    if average is not None and resume:
        average.load_state_dict(ck["ema"], ck["ema_steps"])
    return model, opt, gen, average, start, history


@torch.no_grad()
def _frozen_check(model, motor, checks: int, device, precision) -> tuple[int, float]:
    """One check of the error branch on the fixed postures ``motor``: (consecutive checks with a frozen ê,
    counting this one, and ê's spread). An ê of 0 everywhere is left to the dead-ReLU rule (DEAD_ROWS)."""
    with autocast(device, precision):
        e_hat = model(motor)[1]
    spread = error_spread(e_hat)
    frozen = spread < DEAD_SPREAD and bool((e_hat > 0).any())
    return (checks + 1 if frozen else 0), spread


def _train(
    data, out, cfg, resume, progress, progress_sample, until, loss_fn, device, precision
) -> TrainingResult:
    """:func:`train`'s work, done while the run folder is locked."""
    micro_batch, rates = _run_micro_batch(data, out, cfg, resume, device, precision)
    mcfg = _model_config(data, cfg)
    ckpt_path = out / CHECKPOINT
    loss_fn = loss_fn or functools.partial(paper_losses, detach_error_target=cfg.detach_error_target)

    # 1. the model, the optimiser, the batch sampler and the weight average, fresh or from the checkpoint
    model, opt, gen, average, start, history = _begin(
        data, out, cfg, resume, mcfg, device, precision, micro_batch, rates
    )

    tensors = TrainingData(data, device)
    fixed = (
        progress_sample if progress_sample is not None else int(np.argmax(data.coverage.sum((1, 2)) > 100))
    )
    stop = cfg.iterations if until is None else min(int(until), cfg.iterations)
    model.train()
    bar = tqdm(
        total=cfg.iterations,
        initial=start,
        desc=f"training ({device.type}, {precision})",
        unit="it",
        disable=not progress,
        smoothing=0.05,
    )
    it, dead_rows, frozen_checks, t0 = start, 0, 0, time.perf_counter()
    probe_motor = tensors.motor[: min(FROZEN_POSTURES, tensors.n)]

    def save_state():
        _save_checkpoint(ckpt_path, model, opt, gen, it, history, cfg, average)
        write_losses(out, history)

    try:
        while it < stop:
            # 2. this iteration's LR and alpha (paper: both linear), a batch drawn with replacement
            lr, alpha = lr_at(cfg, it), alpha_at(cfg, it)
            for group in opt.param_groups:
                group["lr"] = lr * group.get("lr_scale", 1.0)  # error_lr_scale: the error branch's group
            index = torch.randint(tensors.n, (cfg.batch_size,), generator=gen).to(device)
            m, x = tensors.batch(index)
            # 3. L = L_rec + alpha L_err, one Adam step (in micro-batches on a CPU in fp32)
            loss, l_rec, l_err = training_step(
                model, opt, m, x, alpha, loss_fn, device, precision, micro_batch, cfg.grad_clip
            )
            if average is not None:
                average.update(model)
            it += 1
            # 4. log every 10 iterations; L_err == L_rec exactly means e_hat == 0 everywhere
            if it % 10 == 0 or it == cfg.iterations:
                row = [it, loss.item(), l_rec.item(), l_err.item(), lr, alpha]
                history.append(row)
                dead_rows = dead_rows + 1 if row[2] == row[3] else 0
                if dead_rows >= DEAD_ROWS:
                    save_state()
                    raise DeadErrorBranchError(
                        f"the error branch died near iteration {it - 10 * DEAD_ROWS}: it predicts zero error "
                        "everywhere, so its final ReLU gets no gradient and the run cannot recover. Train "
                        f"again with a lower lr_start (this run: {cfg.lr_start:g}) or another seed.",
                        "lr_start",
                    )
                if it % FROZEN_EVERY == 0 and len(probe_motor) >= 2:
                    frozen_checks, spread = _frozen_check(
                        model, probe_motor, frozen_checks, device, precision
                    )
                    if frozen_checks >= FROZEN_CHECKS:
                        save_state()
                        raise DeadErrorBranchError(
                            f"the error branch froze near iteration {it - FROZEN_EVERY * (FROZEN_CHECKS - 1)}: "
                            f"it predicts the same error for every posture (its spread across postures "
                            f"{spread:.1e}, below {DEAD_SPREAD:g}; a trained network's is about 0.04), so it "
                            "cannot tell the body from the world. Train again with a lower lr_start (this run: "
                            f"{cfg.lr_start:g}), a lower error_lr_scale (--error-lr-scale 0.5) or another seed.",
                            "lr_start",
                        )
                rate = bar.format_dict.get("rate")  # iterations/s, smoothed; None before the first
                bar.set_postfix(
                    images_s=f"{rate * cfg.batch_size:.0f}" if rate else "?",
                    L_rec=f"{row[2]:.4f}",
                    L_err=f"{row[3]:.4f}",
                    lr=f"{lr:.1e}",
                    alpha=f"{alpha:.2f}",
                    refresh=False,
                )
            bar.update(1)
            # 5. checkpoints and progress figures
            if it % cfg.checkpoint_every == 0 or it == stop:
                save_state()
            if cfg.figure_every and it % cfg.figure_every == 0:
                _progress_figure(model, data, fixed, out / "figures" / f"progress_{it:06d}.png", it, device)
    except KeyboardInterrupt:
        save_state()
        print(f"\nstopped at iteration {it}; checkpoint saved. Resume with the same settings to continue.")
        raise
    finally:
        bar.close()
    if it < cfg.iterations:
        return TrainingResult(out, it, finished=False)

    # 6. the finished run: timing, loss curves, the final progress figure, the model
    seconds = time.perf_counter() - t0

    save_figure(loss_figure(np.array(history), cfg), out / "figures" / "loss_curves.png")
    _progress_figure(model, data, fixed, out / "figures" / f"progress_{it:06d}.png", it, device)
    record = read_json(out / "config.json")
    record["timing"] = {
        "seconds_this_session": seconds,
        "iterations_this_session": it - start,
        "images_per_second": (it - start) * cfg.batch_size / max(seconds, 1e-9),
    }
    write_json(out / "config.json", record)
    extra = {"train_config": dataclasses.asdict(cfg), "iterations": it}
    if average is not None:  # the run's model is its weight average
        model.load_state_dict(average.state_dict())
    save_model(model.cpu().to(memory_format=torch.contiguous_format), out / MODEL_FILE, extra=extra)
    return TrainingResult(out, it, finished=True)


def run_training(
    ds, out, cfg: TrainConfig, resume: bool = False, progress: bool = True, threshold=None, **train_kw
) -> TrainingResult:
    """:func:`train`, then, once finished, T from the training motor states into ``threshold.json``.

    ``threshold``: a ThresholdConfig (default the paper's procedure with the ``auto`` rule).
    When no threshold can be found the record says why and a warning is printed.
    """
    result = train(ds, out, cfg, resume=resume, progress=progress, **train_kw)
    if not result.finished:
        return result
    model, _ = load_model(result.model_file)
    tcfg = threshold or ThresholdConfig()
    try:
        choice, _ = threshold_for_model(model, ds.motor, tcfg)
        record = choice.as_dict()
        print(f"threshold T = {choice.threshold:.4f} ({choice.method}; {choice.reason})")
    except ThresholdError as e:
        record = {"threshold": None, "method": tcfg.method, "error": str(e)}
        print(f"warning: no threshold for this model yet: {e}")
    save_threshold(result.model_file, record)
    return result


def train_or_resume(ds, out, cfg: TrainConfig, fit_threshold: bool = True, **kw) -> Path:
    """The run folder ``out`` trained with ``cfg``: left as it is when its ``model.pt`` is there,
    continued from its ``checkpoint.pt`` when one is (a run stopped half-way), else trained from the
    start (:func:`run_training`; ``kw`` as there, ``until=`` included). ``fit_threshold=False``:
    :func:`train` alone, no ``threshold.json`` (a sweep's curve, which times training only and fits T
    at each stop itself). Returns ``out`` as a Path."""
    out = Path(out)
    if not is_finished(out):
        (run_training if fit_threshold else train)(ds, out, cfg, resume=has_checkpoint(out), **kw)
    return out


def check_run(out, cfg: TrainConfig) -> None:
    """Refuse now what :func:`train_or_resume` into ``out`` with ``cfg`` would refuse (the settings, a
    half-way run of other settings, a process training there), before anything is spent on it."""
    out = Path(out)
    if not is_finished(out):
        _check_settings(cfg, out, resume=has_checkpoint(out))
    check_unlocked(out)


def _progress_figure(model, data, index: int, path: Path, it: int, device) -> None:
    was_training = model.training
    s_hat, e_hat = (a[0] for a in predict(model, data.motor[index : index + 1], device=device, clip=False))
    model.train(was_training)  # predict leaves the model in eval mode
    with contextlib.redirect_stdout(io.StringIO()):
        save_figure(progress_figure(data.images[index] / 255.0, s_hat, e_hat, it), path)
