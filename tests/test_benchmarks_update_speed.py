"""benchmarks/update_speed.py runs end to end and its breakdown leaves NAF as it found it."""

import sys

import pytest
import torch as th

from tests.benchmark_helpers import load_benchmark


def test_breakdown_prints_the_parts_and_restores_what_it_wrapped(monkeypatch, capsys) -> None:
    benchmark = load_benchmark("update_speed")
    backward = th.Tensor.backward
    argv = ["update_speed.py", "--rounds", "1", "--block", "3", "--net-arch", "8", "--batch", "8", "--buffer", "64"]
    monkeypatch.setattr(sys, "argv", [*argv, "--breakdown"])
    benchmark.main()
    out = capsys.readouterr().out
    assert "ratio NAF / DDPG:" in out
    for part in (*benchmark.SegmentTimer.PARTS, "rest", "total"):
        assert f"{part:>15}:" in out
    assert th.Tensor.backward is backward


def test_segment_timer_parts_add_up_to_the_total() -> None:
    benchmark = load_benchmark("update_speed")
    args = type("Args", (), {"net_arch": [8], "ddpg_fused": False, "ddpg_gather": False, "buffer": 64, "batch": 8})()
    model = benchmark.make_models(args)["NAF"]
    parts = benchmark.SegmentTimer(model).run(gradient_steps=4, batch_size=8)
    assert set(parts) == {*benchmark.SegmentTimer.PARTS, "rest", "total"}
    assert all(parts[part] > 0 for part in benchmark.SegmentTimer.PARTS)
    assert abs(sum(value for part, value in parts.items() if part != "total") - parts["total"]) < 1e-6
    # the wrappers are gone: the instance attributes were removed again
    assert "sample" not in vars(model.replay_buffer) and "evaluate" not in vars(model.policy.naf_net)


@pytest.mark.parametrize("ddpg_gather", [False, True])
def test_ddpg_gets_nafs_buffer_only_when_asked(ddpg_gather: bool) -> None:
    benchmark = load_benchmark("update_speed")
    args = type("Args", (), {"net_arch": [8], "ddpg_fused": False, "ddpg_gather": ddpg_gather, "buffer": 64, "batch": 8})()
    models = benchmark.make_models(args)
    assert type(models["NAF"].replay_buffer) is benchmark.GatherReplayBuffer
    assert (type(models["DDPG"].replay_buffer) is benchmark.GatherReplayBuffer) is ddpg_gather
