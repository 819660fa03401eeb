"""Training the forward model and its error predictor: L = L_rec + alpha * L_err (paper, Sec. III).

Adam; the LR falls linearly from ``lr_start`` to ``lr_end`` over the run; alpha rises linearly
from 0 to 1 over the first ``alpha_fraction`` of it; mini-batches are drawn with replacement.
A run folder holds config.json, environment.json, losses.csv, checkpoint.pt, model.pt and
figures. ``resume=True`` continues a killed run exactly (same RNG streams, same final weights).
"""
from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch

from .config import ARM, ModelConfig, TrainConfig
from .model import BodyImageNet, save_model

CHECKPOINT_FORMAT = "bodyimage_lite.checkpoint/1"
DEAD_ROWS = 30  # logged rows (10 iterations each) of e_hat == 0 everywhere before we call it dead


class DeadErrorBranchError(ValueError):
    """The error branch's final ReLU died: it predicts zero error everywhere and gets no gradient."""


def lr_at(cfg: TrainConfig, it: int) -> float:
    """Learning rate at iteration ``it`` (0-based): linear from lr_start to lr_end."""
    frac = it / max(cfg.iterations - 1, 1)
    return cfg.lr_start + (cfg.lr_end - cfg.lr_start) * frac


def alpha_at(cfg: TrainConfig, it: int) -> float:
    """Weight of L_err at iteration ``it``: linear 0 -> 1 over the first alpha_fraction of the run."""
    ramp = max(cfg.alpha_fraction * cfg.iterations, 1.0)
    return float(min(1.0, it / ramp))


def losses(model, motor_unit, images, alpha: float, detach_error_target: bool = False):
    """(total, L_rec, L_err) for a batch: motor (B, 4) in [-1, 1], images (B, 3, h, w) in [0, 1]."""
    s_hat, e_hat = model(motor_unit)
    err = (s_hat.float() - images).abs()
    l_rec = err.mean()
    target = err.detach() if detach_error_target else err
    l_err = (e_hat.float() - target).abs().mean()
    return l_rec + alpha * l_err, l_rec, l_err


def _cpu_has_bf16() -> bool:
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return "avx512_bf16" in flags or "amx_bf16" in flags


def resolve_device(device: str = "auto") -> torch.device:
    """``auto`` takes CUDA when present; ``cuda`` without a GPU is a clear error."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda was asked for but torch sees no CUDA GPU; use --device cpu or auto")
    if device not in ("cpu", "cuda"):
        raise ValueError(f"--device must be auto, cpu or cuda; got {device!r}")
    return torch.device(device)


def resolve_precision(precision: str, device: torch.device) -> str:
    """``auto`` -> bf16 where the CPU (AVX512-BF16/AMX) or GPU supports it, else fp32."""
    if precision not in ("auto", "fp32", "bf16"):
        raise ValueError(f"--precision must be auto, fp32 or bf16; got {precision!r}")
    if precision != "auto":
        return precision
    if device.type == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp32"
    return "bf16" if _cpu_has_bf16() else "fp32"


def autocast(device: torch.device, precision: str):
    if precision == "bf16":
        return torch.autocast(device.type, dtype=torch.bfloat16)
    return contextlib.nullcontext()


def prepare_model(model: BodyImageNet, device: torch.device) -> BodyImageNet:
    """Move to ``device``; channels_last on CPU, where it speeds the convolutions up ~1.6x."""
    model = model.to(device)
    if device.type == "cpu":
        model = model.to(memory_format=torch.channels_last)
    return model


class TrainingData:
    """Training tensors kept as uint8 (NHWC) on the device; batches become float [0, 1] NCHW."""

    def __init__(self, ds, device: torch.device):
        self.motor = torch.from_numpy(ARM.normalise(ds.motor)).to(device)
        self.images = torch.from_numpy(np.ascontiguousarray(ds.images)).to(device)  # (N, h, w, 3) uint8
        self.n = len(ds)

    def batch(self, index: torch.Tensor):
        m = self.motor[index]
        # NHWC uint8 permuted to NCHW is channels_last in memory: no copy needed on CPU.
        x = self.images[index].permute(0, 3, 1, 2).float().div_(255.0)
        return m, x


def _environment(device, precision) -> dict:
    import importlib.metadata as md

    env = {"python": platform.python_version(), "torch": torch.__version__, "device": str(device),
           "precision": precision, "threads": torch.get_num_threads(), "platform": platform.platform(),
           "processor": platform.processor() or platform.machine()}
    if device.type == "cuda":
        env["gpu"] = torch.cuda.get_device_name(device)
    with contextlib.suppress(md.PackageNotFoundError):
        env["numpy"] = md.version("numpy")
    return env


def _write_json(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True))
    os.replace(tmp, path)


def _save_checkpoint(path: Path, model, opt, gen: torch.Generator, it: int, history: list, cfg) -> None:
    payload = {
        "format": CHECKPOINT_FORMAT, "iteration": it, "train_config": dataclasses.asdict(cfg),
        "model": {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()},
        "optimizer": opt.state_dict(), "generator": gen.get_state(),
        "torch_rng": torch.get_rng_state(), "history": history,
    }
    tmp = path.with_name(path.name + ".partial")
    torch.save(payload, tmp)
    os.replace(tmp, path)


LOSS_FIELDS = ("iteration", "loss", "l_rec", "l_err", "lr", "alpha")


def train(data, out, cfg: TrainConfig, resume: bool = False, progress: bool = True,
          progress_sample: int | None = None, stop_after: int | None = None) -> Path:
    """Train on a loaded data set ``data`` into run folder ``out``; returns the path of model.pt.

    ``stop_after`` (tests) stops after that many iterations as if interrupted, checkpoint written.
    Ctrl-C writes a checkpoint and returns cleanly; ``resume=True`` continues from it.
    """
    from tqdm.auto import tqdm

    out = Path(out)
    device = resolve_device(cfg.device)
    precision = resolve_precision(cfg.precision, device)
    if cfg.iterations < 1 or cfg.batch_size < 1:
        raise ValueError("iterations and batch size must be at least 1")
    if cfg.filters < 4 or cfg.filters % 4:
        raise ValueError(f"filters must be a multiple of 4 (the branches use f, f/2, f/4); got {cfg.filters}")
    h, w = data.size
    mcfg = ModelConfig(height=h, width=w, filters=cfg.filters)
    ckpt_path = out / "checkpoint.pt"
    config_record = {"train": dataclasses.asdict(cfg), "model": dataclasses.asdict(mcfg),
                     "data": {"path": str(data.path) if data.path else None, "n": len(data),
                              "seed": data.meta.get("seed"), "backgrounds": data.meta.get("backgrounds")}}
    if resume:
        if not ckpt_path.exists():
            raise ValueError(f"--resume: {ckpt_path} does not exist; start the run without --resume")
        saved = json.loads((out / "config.json").read_text())
        if saved["train"] != json.loads(json.dumps(dataclasses.asdict(cfg))):
            raise ValueError(f"--resume: the settings differ from the run's config.json in {out}; "
                             "resume with the same profile and flags")
    elif ckpt_path.exists() or (out / "model.pt").exists():
        raise ValueError(f"{out} already holds a run; use --resume to continue it, or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    (out / "figures").mkdir(exist_ok=True)

    torch.manual_seed(cfg.seed)
    model = prepare_model(BodyImageNet(mcfg), device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr_start)
    gen = torch.Generator(device="cpu").manual_seed(cfg.seed + 1)
    start, history = 0, []
    if resume:
        ck = torch.load(ckpt_path, map_location="cpu", weights_only=True)
        if ck.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"{ckpt_path} is not a bodyimage_lite checkpoint")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        gen.set_state(ck["generator"])
        torch.set_rng_state(ck["torch_rng"])
        start, history = ck["iteration"], ck["history"]
    else:
        _write_json(out / "config.json", config_record)
        _write_json(out / "environment.json", _environment(device, precision))

    tensors = TrainingData(data, device)
    fixed = progress_sample if progress_sample is not None else int(np.argmax(data.coverage.sum((1, 2)) > 100))
    model.train()
    bar = tqdm(total=cfg.iterations, initial=start, desc=f"training ({device.type}, {precision})",
               unit="it", disable=not progress, smoothing=0.05)
    it = start
    dead_rows = 0  # L_err == L_rec exactly means e_hat == 0 for every component of the batch
    t0 = time.perf_counter()
    try:
        while it < cfg.iterations:
            lr, alpha = lr_at(cfg, it), alpha_at(cfg, it)
            for group in opt.param_groups:
                group["lr"] = lr
            index = torch.randint(tensors.n, (cfg.batch_size,), generator=gen).to(device)
            m, x = tensors.batch(index)
            with autocast(device, precision):
                loss, l_rec, l_err = losses(model, m, x, alpha, cfg.detach_error_target)
            l_rec, l_err = l_rec.detach(), l_err.detach()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            it += 1
            if it % 10 == 0 or it == cfg.iterations:
                row = [it, loss.item(), l_rec.item(), l_err.item(), lr, alpha]
                history.append(row)
                dead_rows = dead_rows + 1 if row[2] == row[3] else 0
                if dead_rows >= DEAD_ROWS:
                    _save_checkpoint(ckpt_path, model, opt, gen, it, history, cfg)
                    _write_losses(out, history)
                    bar.close()
                    raise DeadErrorBranchError(
                        f"the error branch died near iteration {it - 10 * DEAD_ROWS}: it predicts zero error "
                        "everywhere, so its final ReLU gets no gradient and the run cannot recover. Train again "
                        f"with a lower --lr-start (this run: {cfg.lr_start:g}) or another --seed.")
                bar.set_postfix(L_rec=f"{row[2]:.4f}", L_err=f"{row[3]:.4f}", lr=f"{lr:.1e}", alpha=f"{alpha:.2f}",
                                refresh=False)
            bar.update(1)
            if it % cfg.checkpoint_every == 0 or it == cfg.iterations:
                _save_checkpoint(ckpt_path, model, opt, gen, it, history, cfg)
                _write_losses(out, history)
            if cfg.figure_every and it % cfg.figure_every == 0:
                _progress_figure(model, data, fixed, out / "figures" / f"progress_{it:06d}.png", it, device)
            if stop_after is not None and it >= stop_after and it < cfg.iterations:
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        _save_checkpoint(ckpt_path, model, opt, gen, it, history, cfg)
        _write_losses(out, history)
        bar.close()
        print(f"\nstopped at iteration {it}; checkpoint saved. Continue with --resume (same flags).")
        return out / "checkpoint.pt"
    bar.close()
    seconds = time.perf_counter() - t0
    _write_losses(out, history)
    from .figures import loss_figure, save_figure

    save_figure(loss_figure(np.array(history), cfg), out / "figures" / "loss_curves.png")
    _progress_figure(model, data, fixed, out / "figures" / f"progress_{it:06d}.png", it, device)
    record = json.loads((out / "config.json").read_text())
    record["timing"] = {"seconds_this_session": seconds, "iterations_this_session": it - start,
                        "images_per_second": (it - start) * cfg.batch_size / max(seconds, 1e-9)}
    _write_json(out / "config.json", record)
    return save_model(model.cpu().to(memory_format=torch.contiguous_format), out / "model.pt",
                      extra={"train_config": dataclasses.asdict(cfg), "iterations": it})


def _write_losses(out: Path, history: list) -> None:
    tmp = out / "losses.csv.partial"
    with open(tmp, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(LOSS_FIELDS)
        wr.writerows(history)
    os.replace(tmp, out / "losses.csv")


def _progress_figure(model, data, index: int, path: Path, it: int, device) -> None:
    from .figures import progress_figure, save_figure

    was_training = model.training
    model.eval()
    with torch.no_grad():
        m = torch.from_numpy(ARM.normalise(data.motor[index:index + 1])).to(device)
        s_hat, e_hat = (t.float().cpu().numpy()[0].transpose(1, 2, 0) for t in model(m))
    model.train(was_training)
    with contextlib.redirect_stdout(io.StringIO()):
        save_figure(progress_figure(data.images[index] / 255.0, s_hat, e_hat, it), path)
