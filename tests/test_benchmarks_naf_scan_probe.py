"""benchmarks/naf_scan_probe.py: it finds the input batch norm, blinds the scan and prints every condition."""

import sys

import gymnasium as gym
import numpy as np
import torch as th

from sb3_skilltree.naf import NAF
from tests.benchmark_helpers import load_benchmark


def make_naf(**policy_kwargs) -> NAF:
    env = gym.make("SkillTree/CheetahBox-v0", box_height=None)
    return NAF("MlpPolicy", env, policy_kwargs={"net_arch": [8], **policy_kwargs}, seed=0)


def test_input_batch_norm_and_scan_zeroed() -> None:
    benchmark = load_benchmark("naf_scan_probe")
    assert isinstance(benchmark.input_batch_norm(make_naf(batch_norm=True)), th.nn.BatchNorm1d)
    assert benchmark.input_batch_norm(make_naf(batch_norm=True, batch_norm_input=False)) is None
    assert benchmark.input_batch_norm(make_naf()) is None
    obs = np.arange(27, dtype=float)
    blind = benchmark.scan_zeroed(obs)
    assert np.all(blind[17:] == 0) and np.array_equal(blind[:17], obs[:17]) and obs[20] == 20  # a copy


def test_main_prints_each_condition(tmp_path, monkeypatch, capsys) -> None:
    benchmark = load_benchmark("naf_scan_probe")
    model = make_naf(batch_norm=True)
    model.save(tmp_path / "walker")
    monkeypatch.setattr(sys, "argv", ["naf_scan_probe.py", str(tmp_path / "walker.zip"), "--episodes", "1"])
    benchmark.main()
    out = capsys.readouterr().out
    assert "input batch norm running variance on the scan: [1.0, 1.0" in out  # a fresh layer's
    for condition in ("as trained", "scan zeroed", "scan variance 1"):
        line = next(line for line in out.splitlines() if line.startswith(condition))
        cleared, flipped = (float(v) for v in line[len(condition) :].split()[:2])
        assert 0 <= cleared <= 1 and 0 <= flipped <= 1
