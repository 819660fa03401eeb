"""Where a run trains (bodyimage_lite.devices): ``device="auto"`` takes a CUDA GPU when torch sees one,
with the precision and the batch layout that suit it; tested on the CPU by making torch report a GPU
(CI has none)."""

import pytest
import torch

from bodyimage_lite import devices
from bodyimage_lite.config import SettingError, profile

CUDA = torch.device("cuda")


@pytest.fixture
def a_gpu(monkeypatch):
    """torch reports one CUDA GPU (with bf16 units unless a test says otherwise)."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "is_bf16_supported", lambda *a, **k: True)
    return monkeypatch


def test_auto_takes_the_gpu_where_torch_sees_one(a_gpu):
    assert devices.resolve_device("auto") == CUDA
    assert devices.resolve_device("cuda") == CUDA
    assert devices.resolve_device("cpu") == torch.device("cpu")


def test_auto_stays_on_the_cpu_without_a_gpu(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert devices.resolve_device("auto") == torch.device("cpu")
    with pytest.raises(SettingError, match="sees no CUDA GPU"):
        devices.resolve_device("cuda")


def test_a_gpu_trains_in_bf16_where_it_has_the_units_else_fp32(a_gpu):
    assert devices.resolve_precision("auto", CUDA) == "bf16"  # A100, L4, H100
    a_gpu.setattr(torch.cuda, "is_bf16_supported", lambda *a, **k: False)
    assert devices.resolve_precision("auto", CUDA) == "fp32"  # a T4, Colab's free GPU
    assert devices.resolve_precision("fp32", CUDA) == "fp32"


def test_a_gpu_takes_the_whole_batch_at_once(a_gpu):
    for precision in ("bf16", "fp32"):
        assert devices.resolve_micro_batch(0, 100, CUDA, precision) == 100
        assert devices.resolve_micro_batch(0, 32, CUDA, precision) == 32
    # the CPU's cache-sized chunks are for the CPU in fp32 only
    assert devices.resolve_micro_batch(0, 32, torch.device("cpu"), "fp32") == 16


def test_the_papers_schedule_and_the_lessons_run_choose_their_device():
    for name in ("paper", "quick", "lesson"):
        assert profile(name).device == "auto", name
