"""Where and how a run computes: the device (a CUDA GPU when torch sees one, else the CPU), the
precision (bf16 where the CPU's AVX512-BF16/AMX or the GPU has the units, else fp32), the batch's
layout (micro-batches on a CPU in fp32), and the model's memory layout and backend flags for that
device (channels_last on a CPU; cuDNN's autotuner and TF32 on a GPU). The training loop
(:mod:`bodyimage_lite.training`) and the training benchmark use these; ``tests/test_devices.py``.
"""

from __future__ import annotations

import contextlib
import math

import torch

from bodyimage_lite import hardware
from bodyimage_lite.config import SettingError

# On a CPU in fp32 (no bf16 units), a batch is run forward and backward in chunks of at most this
# many images, their gradients summed before the one Adam step: the activations of 16 images (about
# 12 MB a layer) stay in the caches, those of 100 do not: against whole batches the step per image ran
# 1.1-1.4x faster at batch 100 and 1.3x at batch 32 on a 2-core AVX2 EPYC (benchmarks/bench_training.py,
# docs/speed.md). The same step up to float rounding.
CPU_FP32_CHUNK = 16
# Which chunking is fastest at a batch differs between CPUs and, on a shared VM, between runs by more
# than the chunkings differ (docs/speed.md): a long run on a CPU in fp32 times these (and the whole
# batch) at its start and keeps the fastest.
MICRO_BATCH_LIMITS = (8, 16, 32, 64)


def _cpu_has_bf16() -> bool:
    return hardware.cpu().has_bf16


def resolve_device(device: str = "auto") -> torch.device:
    """``auto`` takes CUDA when present; ``cuda`` without a GPU is a clear error."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise SettingError(
            "device 'cuda' was asked for but torch sees no CUDA GPU; use 'cpu' or 'auto'", "device"
        )
    if device not in ("cpu", "cuda"):
        raise SettingError(f"device must be 'auto', 'cpu' or 'cuda'; got {device!r}", "device")
    return torch.device(device)


def resolve_precision(precision: str, device: torch.device) -> str:
    """``auto`` -> bf16 where the CPU (AVX512-BF16/AMX) or GPU supports it, else fp32."""
    if precision not in ("auto", "fp32", "bf16"):
        raise SettingError(f"precision must be 'auto', 'fp32' or 'bf16'; got {precision!r}", "precision")
    if precision != "auto":
        return precision
    if device.type == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp32"
    return "bf16" if _cpu_has_bf16() else "fp32"


def autocast(device: torch.device, precision: str):
    if precision == "bf16":
        return torch.autocast(device.type, dtype=torch.bfloat16)
    return contextlib.nullcontext()


def near_equal_chunk(batch_size: int, limit: int) -> int:
    """The size of near-equal chunks of at most ``limit`` images that cut a batch (32, 16 -> 16;
    100, 16 -> 15: 6 x 15 + 10)."""
    return math.ceil(batch_size / math.ceil(batch_size / limit))


def micro_batch_candidates(batch_size: int, device: torch.device, precision: str) -> list[int]:
    """The micro-batch sizes a run may choose between on this device, smallest first: on a CPU in fp32,
    near-equal chunks of at most each of :data:`MICRO_BATCH_LIMITS` images and the whole batch (32 ->
    8, 16, 32; 100 -> 8, 15, 25, 50, 100); with bf16 or on a GPU, the whole batch alone."""
    if device.type == "cpu" and precision == "fp32":
        return sorted({near_equal_chunk(batch_size, limit) for limit in MICRO_BATCH_LIMITS} | {batch_size})
    return [batch_size]


def resolve_micro_batch(micro_batch: int, batch_size: int, device: torch.device, precision: str) -> int:
    """Images a forward and backward pass takes at a time (the batch's gradient is their sum), by rule.

    ``micro_batch`` > 0: that many (at most the batch). 0 (``auto``): on a CPU in fp32, near-equal
    chunks of at most :data:`CPU_FP32_CHUNK` (32 -> 2 x 16, 100 -> 6 x 15 + 10); with bf16 (AMX, where
    the whole batch measured fastest) and on a GPU, the whole batch. A long run on a CPU in fp32
    measures its choice instead (``training.choose_micro_batch``); this rule is the short runs' choice.
    """
    if micro_batch < 0:
        raise SettingError(
            f"micro_batch must be 0 (chosen for this machine) or a number of images; got {micro_batch}",
            "micro_batch",
        )
    if micro_batch:
        return min(micro_batch, batch_size)
    if device.type == "cpu" and precision == "fp32":
        return near_equal_chunk(batch_size, CPU_FP32_CHUNK)
    return batch_size


def prepare_model(model: torch.nn.Module, device: torch.device) -> torch.nn.Module:
    """Move to ``device``; channels_last on CPU, where it speeds the convolutions up ~1.6x. On a GPU,
    cuDNN picks its fastest convolution for the run's fixed shapes (``cudnn.benchmark``), and float32
    matrix products may use TF32 where the GPU has it (Ampere and later; bf16 autocast covers the rest)."""
    model = model.to(device)
    if device.type == "cpu":
        model = model.to(memory_format=torch.channels_last)
    else:
        torch.backends.cudnn.benchmark = True
        torch.backends.cuda.matmul.allow_tf32 = True
    return model
