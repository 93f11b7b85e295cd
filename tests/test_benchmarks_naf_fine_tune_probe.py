"""benchmarks/naf_fine_tune_probe.py: frozen batch norm keeps its statistics while the weights train; updating moves them."""

import sys
from pathlib import Path

import gymnasium as gym
import pytest
import torch as th

from sb3_skilltree.naf import NAF
from tests.benchmark_helpers import load_benchmark

WALK = "SkillTree/CheetahWalk-v0"


@pytest.fixture
def walker(tmp_path) -> Path:
    model = NAF("MlpPolicy", gym.make(WALK), batch_size=16, policy_kwargs={"net_arch": [8], "batch_norm": True}, seed=0)
    model.save(tmp_path / "walker")
    return tmp_path / "walker.zip"


@pytest.mark.parametrize("frozen", [True, False])
def test_fine_tune_freezes_or_updates_the_statistics(walker: Path, frozen: bool) -> None:
    benchmark = load_benchmark("naf_fine_tune_probe")
    before = NAF.load(walker, device="cpu").policy.state_dict()
    after = benchmark.fine_tune(str(walker), WALK, steps=40, learning_starts=20, frozen=frozen, seed=0).policy.state_dict()
    stats = [key for key in before if key.startswith("naf_net.") and "running_" in key]
    weights = [key for key in before if key.startswith("naf_net.") and key.endswith("weight")]
    assert stats and weights
    assert all(th.equal(before[key], after[key]) for key in stats) is frozen
    assert not all(th.equal(before[key], after[key]) for key in weights)


def test_main_refuses_a_model_without_batch_norm(tmp_path, monkeypatch) -> None:
    benchmark = load_benchmark("naf_fine_tune_probe")
    NAF("MlpPolicy", gym.make(WALK), policy_kwargs={"net_arch": [8]}, seed=0).save(tmp_path / "plain")
    monkeypatch.setattr(sys, "argv", ["naf_fine_tune_probe.py", str(tmp_path / "plain.zip")])
    with pytest.raises(SystemExit):
        benchmark.main()
