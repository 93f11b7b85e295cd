import signal
import sys

import pytest

from sb3_skilltree import zoo
from sb3_skilltree.common.paths import hyperparams_file


def test_defaults_added_only_when_missing():
    args = zoo.zoo_argv("train", ["--algo", "naf", "--env", "SkillTree/CheetahBox-v0"])
    assert args[-4:] == ["--gym-packages", "sb3_skilltree", "--conf-file", str(hyperparams_file("naf"))]
    mine = zoo.zoo_argv("train", ["--algo=ddpg", "-conf", "mine.yml", "--gym-packages", "other"])
    assert mine == ["--algo=ddpg", "-conf", "mine.yml", "--gym-packages", "other"]
    assert zoo.zoo_argv("enjoy", ["--algo", "naf"]) == ["--algo", "naf", "--gym-packages", "sb3_skilltree"]


def test_unknown_command_and_missing_extra(monkeypatch, capsys):
    assert zoo.main(["fly"]) == 2
    assert "usage" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "rl_zoo3", None)
    monkeypatch.setitem(sys.modules, "rl_zoo3.utils", None)
    assert zoo.main(["train", "--algo", "naf"]) == 2
    assert "pip install 'sb3-skilltree[zoo]'" in capsys.readouterr().err


def test_zoo_trains_naf_on_a_course(tmp_path, monkeypatch):
    pytest.importorskip("rl_zoo3")
    pytest.importorskip("requests")
    monkeypatch.setattr(sys, "argv", sys.argv[:1])
    sigterm_handler = signal.getsignal(signal.SIGTERM)
    code = zoo.main(
        ["train", "--algo", "naf", "--env", "SkillTree/CheetahBox-v0", "-n", "200", "-f", str(tmp_path), "--seed", "3",
         "--eval-freq", "-1", "--verbose", "0"]
    )  # fmt: skip
    assert code == 0
    import rl_zoo3.utils

    assert rl_zoo3.utils.ALGOS["naf"].__name__ == "NAF"
    assert (tmp_path / "naf" / "SkillTree-CheetahBox-v0_1" / "SkillTree-CheetahBox-v0.zip").is_file()
    from rl_zoo3 import hyperparams_opt

    assert hyperparams_opt.HYPERPARAMS_SAMPLER["naf"] is hyperparams_opt.HYPERPARAMS_SAMPLER["td3"]
    # What train() swaps in for the call is put back: rl-zoo3's ExperimentManager, the SIGTERM handler.
    import rl_zoo3.exp_manager
    import rl_zoo3.train

    assert rl_zoo3.train.ExperimentManager is rl_zoo3.exp_manager.ExperimentManager
    assert signal.getsignal(signal.SIGTERM) is sigterm_handler
