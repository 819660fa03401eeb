"""The error branch watched along a run (experiments.error_branch): what the probe reads, and a dead branch
seen as dead."""

import torch

from bodyimage_lite.config import ModelConfig, profile
from bodyimage_lite.experiments.error_branch import dead_from, error_branch_layers, probe, watch_error_branch
from bodyimage_lite.model import BodyImageNet


def test_the_probe_reads_the_final_relus_input_and_sees_a_dead_branch():
    torch.manual_seed(0)
    model = BodyImageNet(ModelConfig(filters=8))
    motor = torch.rand(16, 4) * 2 - 1
    alive = probe(model, motor)
    assert 0 < alive["positive"] < 1 and len(alive["bias"]) == 3
    assert list(alive["layers"]) == [n for n, _ in error_branch_layers(model)]
    _, e_hat = model(motor)
    assert abs(alive["positive"] - float((e_hat > 0).float().mean())) < 1e-6  # what the ReLU lets through
    with torch.no_grad():
        error_branch_layers(model)[-1][1].bias.fill_(-1e3)  # every output below 0: the ReLU passes nothing
    assert probe(model, motor)["positive"] == 0.0


def test_the_probe_sees_a_branch_frozen_to_one_picture_for_every_posture():
    torch.manual_seed(0)
    model = BodyImageNet(ModelConfig(filters=8))
    motor = torch.rand(16, 4) * 2 - 1
    alive = probe(model, motor)
    _, e_hat = model(motor)
    assert alive["spread"] > 0 and abs(alive["spread"] - float(e_hat.std(0).mean())) < 1e-6
    with torch.no_grad():  # convs.1 outputs 0 for every input: the last layer sees the same picture
        model.error_branch.convs[1].weight.zero_()
        model.error_branch.convs[1].bias.zero_()
        model.error_branch.convs[2].bias.fill_(0.1)
    frozen = probe(model, motor)
    assert frozen["positive"] == 1.0 and frozen["spread"] == 0.0  # outputs above 0, yet dead


def test_a_watched_run_is_probed_every_few_iterations_and_continues(small_dataset, tmp_path):
    cfg = profile("ci")
    record = watch_error_branch(small_dataset, tmp_path / "w", cfg, until=20, every=10, n_probe=8)
    assert (
        record["iteration"] == [10, 20]
        and len(record["spread"]) == 2
        and record["died"] is None
        and record["dead_from"] is None
    )
    assert len(record["updates"]) == 2 and all(v > 0 for v in record["updates"][-1].values())
    again = watch_error_branch(small_dataset, tmp_path / "w", cfg, until=30, every=10, n_probe=8)
    assert again["iteration"] == [10, 20, 30]  # continued, the first two kept
    assert (tmp_path / "w" / "error_branch.png").stat().st_size > 10_000


def test_dead_from_is_the_first_probe_with_almost_no_output_above_zero():
    record = {"iteration": [10, 20, 30, 40], "positive": [1.0, 0.4, 3e-4, 0.0]}
    assert dead_from(record) == 30
    assert dead_from({"iteration": [10], "positive": [0.002]}) is None


def test_dead_from_also_counts_an_error_that_no_longer_changes_with_the_posture():
    record = {"iteration": [10, 20, 30], "positive": [1.0, 1.0, 1.0], "spread": [0.03, 2e-4, 5e-5]}
    assert dead_from(record) == 30
    assert dead_from({**record, "spread": [0.03, 2e-4, 1e-3]}) is None
