"""The machine the kit trains on: the CPU's model and instruction sets, its peak arithmetic rate from
the clock, and a measured one (a matrix product). What one training step costs, in FLOPs, is
:mod:`bodyimage_lite.flops`.

Training speed differs about fivefold between CPUs with AMX-BF16 and CPUs with AVX2 only; a speed
measured on one says little about another unless it is given as a fraction of that machine's peak.
"""

from __future__ import annotations

import contextlib
import os
import platform
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import torch

# The instruction sets that decide the training path, as /proc/cpuinfo names them.
FEATURES = {"avx2": "AVX2", "avx512f": "AVX-512", "avx512_bf16": "AVX512_BF16", "amx_bf16": "AMX-BF16"}


@dataclass(frozen=True)
class CPU:
    """What the kit knows of the CPU: its model name, the :data:`FEATURES` it has, cores and clock."""

    model: str
    features: tuple[str, ...]  # :data:`FEATURES` values present, in that order
    cores: int
    mhz: float | None  # the clock /proc/cpuinfo reports (a VM may show the nominal one)

    @property
    def has_bf16(self) -> bool:
        return "AVX512_BF16" in self.features or "AMX-BF16" in self.features


def cpu() -> CPU:
    """The CPU this process runs on (Linux: /proc/cpuinfo; macOS: sysctl; else what ``platform`` says)."""
    text = ""
    with contextlib.suppress(OSError):
        text = Path("/proc/cpuinfo").read_text()
    fields: dict[str, str] = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    model = (
        fields.get("model name") or _sysctl("machdep.cpu.brand_string") or platform.processor() or "unknown"
    )
    flags = set(fields.get("flags", "").split())
    mhz = float(fields["cpu MHz"]) if "cpu MHz" in fields else None
    present = tuple(name for flag, name in FEATURES.items() if flag in flags)
    return CPU(model, present, os.cpu_count() or 1, mhz)


def _sysctl(key: str) -> str:
    try:
        out = subprocess.run(["sysctl", "-n", key], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def peak_flops(info: CPU, threads: int, precision: str) -> tuple[float | None, str]:
    """The machine's peak arithmetic rate for ``threads`` cores (FLOP/s) and how it was computed.

    Per core and cycle, assuming two FMA units (an FMA counts as 2 FLOPs): fp32 with AVX2 8 lanes x 2 x
    2 = 32, with AVX-512 16 x 2 x 2 = 64; bf16 with AMX 1024 (one 16x32 by 32x16 tile product, 16,384
    multiply-adds, every 16 cycles), with AVX512_BF16 128. Times the reported clock and the threads
    (at most the cores). None when the clock or the vector unit is unknown.
    """
    if info.mhz is None:
        return None, "clock unknown"
    if precision == "bf16" and "AMX-BF16" in info.features:
        per_cycle, unit = 1024, "AMX-BF16 1024 bf16 FLOP/cycle"
    elif precision == "bf16" and "AVX512_BF16" in info.features:
        per_cycle, unit = 128, "AVX512_BF16 128 bf16 FLOP/cycle"
    elif "AVX-512" in info.features:
        per_cycle, unit = 64, "AVX-512 2 FMA x 16 fp32 = 64 FLOP/cycle"
    elif "AVX2" in info.features:
        per_cycle, unit = 32, "AVX2 2 FMA x 8 fp32 = 32 FLOP/cycle"
    else:
        return None, "no AVX2: vector unit unknown"
    n = min(threads, info.cores)
    return per_cycle * info.mhz * 1e6 * n, f"{n} cores x {info.mhz / 1000:.2f} GHz x {unit}"


def matmul_flops(threads: int, n: int = 1536, repeats: int = 5) -> float:
    """The machine's practical fp32 peak: FLOP/s of an n x n by n x n matrix product (torch's BLAS)
    on ``threads`` threads, the best of ``repeats`` after one untimed product. A clock-based peak
    (:func:`peak_flops`) can be off where a VM reports a nominal clock or the CPU boosts."""
    a, b = torch.rand(n, n), torch.rand(n, n)
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        torch.mm(a, b)
        best = float("inf")
        for _ in range(repeats):
            t = time.perf_counter()
            torch.mm(a, b)
            best = min(best, time.perf_counter() - t)
    finally:
        torch.set_num_threads(before)
    return 2 * n**3 / best
