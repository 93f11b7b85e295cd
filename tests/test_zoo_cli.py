import signal
import sys

import pytest

from sb3_skilltree import zoo
from sb3_skilltree.__main__ import main as cli_main
from sb3_skilltree.common.noise import DecayingNormalActionNoise
from sb3_skilltree.common.paths import hyperparams_file
from sb3_skilltree.hyperparams import HyperparameterError
from sb3_skilltree.version import __version__
from sb3_skilltree.zoo.options import TRAIN_FLAGS, split_options
from tests.course_helpers import needs_gl


def test_defaults_added_only_when_missing():
    args = zoo.zoo_argv("train", ["--algo", "naf", "--env", "SkillTree/CheetahBox-v0"])
    assert args[-4:] == ["--gym-packages", "sb3_skilltree", "--conf-file", str(hyperparams_file("naf"))]
    mine = zoo.zoo_argv("train", ["--algo=ddpg", "-conf", "mine.yml", "--gym-packages", "other"])
    assert mine == ["--algo=ddpg", "-conf", "mine.yml", "--gym-packages", "other"]
    assert zoo.zoo_argv("enjoy", ["--algo", "naf"]) == ["--algo", "naf", "--gym-packages", "sb3_skilltree"]
    assert zoo.zoo_argv("record_video", ["--algo", "naf"]) == ["--algo", "naf"]  # it has no --gym-packages


def test_help_and_version_exit_0_and_list_our_flags(capsys):
    assert zoo.main(["--help"]) == 0
    help_text = capsys.readouterr().out
    assert all(command in help_text for command in zoo.COMMANDS)
    assert all(flag.split()[0] in help_text for flag in TRAIN_FLAGS)
    assert zoo.main(["--version"]) == 0 and capsys.readouterr().out.strip() == f"sb3-skilltree {__version__}"
    assert zoo.main([]) == 2 and "a command is required" in capsys.readouterr().err
    assert cli_main(["zoo", "--help"]) == 0 and "record_video" in capsys.readouterr().out


def test_train_help_lists_our_flags_then_rl_zoo3s(capsys):
    pytest.importorskip("rl_zoo3")
    assert zoo.main(["train", "--help"]) == 0
    out = capsys.readouterr().out
    assert all(flag in out for flag in TRAIN_FLAGS) and "--n-timesteps" in out
    assert zoo.main(["train", "--no-such-flag"]) == 2


def test_the_help_table_names_exactly_the_flags_split_options_takes():
    argv = ["--resume", "--heartbeat-interval", "5", "--grace-period", "9", "--max-retry", "-1", "--algo", "naf"]
    found, rest = split_options(argv)
    assert rest == ["--algo", "naf"] and len(found) == len(TRAIN_FLAGS)
    assert {flag.split()[0] for flag in TRAIN_FLAGS} == {arg for arg in argv if arg.startswith("--")} - {"--algo"}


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


def test_zoo_train_builds_the_decaying_noise_of_a_conf_file(tmp_path, monkeypatch):
    pytest.importorskip("rl_zoo3")
    monkeypatch.setattr(sys, "argv", sys.argv[:1])
    conf = tmp_path / "ddpg.yml"
    entry = "  noise_type: normal\n  noise_std: 0.5\n  noise_std_final: 0.1\n  noise_decay_steps: 1000\n"
    conf.write_text("Pendulum-v1:\n  n_timesteps: 100\n  policy: MlpPolicy\n  learning_starts: 50\n" + entry)
    from stable_baselines3 import DDPG

    learned = []
    monkeypatch.setattr(DDPG, "learn", lambda self, *args, **kwargs: learned.append(self.action_noise) or self)
    args = ["train", "--algo", "ddpg", "--env", "Pendulum-v1", "-conf", str(conf), "-f", str(tmp_path), "--eval-freq", "-1"]
    assert zoo.main([*args, "--verbose", "0"]) == 0
    (noise,) = learned
    assert isinstance(noise, DecayingNormalActionNoise) and noise.decay_steps == 1000
    assert noise.initial_sigma.tolist() == [0.5] and noise.final_sigma.tolist() == [0.1]
    conf.write_text(conf.read_text().replace("  noise_type: normal\n", ""))
    with pytest.raises(HyperparameterError, match=r"\[Pendulum-v1\] noise_std_final and noise_decay_steps: .*normal"):
        zoo.main(args)


@needs_gl
def test_record_video_of_a_model_zoo_train_wrote(tmp_path, monkeypatch):
    pytest.importorskip("rl_zoo3")
    pytest.importorskip("moviepy")
    monkeypatch.setattr(sys, "argv", sys.argv[:1])
    env = ["--algo", "naf", "--env", "SkillTree/CheetahBox-v0", "-f", str(tmp_path / "logs")]
    assert zoo.main(["train", *env, "-n", "60", "--seed", "0", "--eval-freq", "-1", "--verbose", "0"]) == 0
    assert zoo.main(["record_video", *env, "--exp-id", "1", "-n", "20", "-o", str(tmp_path / "videos")]) == 0
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0
