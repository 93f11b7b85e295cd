"""The examples run as a user would run them (tiny budgets), and print what they promise."""

import runpy
import sys
from pathlib import Path

import pytest
import torch as th

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TINY_TREE = """
root: top
nodes:
  walk: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 40, hyperparams: ddpg, overrides: {learning_starts: 20}}
  jump: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 30, hyperparams: ddpg, init_from: walk,
         overrides: {learning_starts: 10}}
  top: {algorithm: dqn, children: [walk, jump], course: SkillTree/CheetahSteps-v0, steps: 12, hyperparams: dqn,
        overrides: {learning_starts: 4}}
"""


def run_example(name: str, *args: str, monkeypatch: pytest.MonkeyPatch) -> None:
    th.set_num_threads(1)
    monkeypatch.setattr(sys, "argv", [name, *args])
    runpy.run_path(str(EXAMPLES / name), run_name="__main__")


def test_naf_skill(tmp_path, monkeypatch, capsys):
    out = tmp_path / "walk_naf.skill.pt"
    run_example(
        "naf_skill.py",
        "--steps",
        "60",
        "--learning-starts",
        "20",
        "--episodes",
        "1",
        "--out",
        str(out),
        monkeypatch=monkeypatch,
    )
    assert out.is_file() and "mean return" in capsys.readouterr().out


def test_compose_skills(monkeypatch, capsys):
    run_example("compose_skills.py", "--meta-steps", "30", "--episodes", "1", monkeypatch=monkeypatch)
    assert "tree over ['walk', 'jump']" in capsys.readouterr().out


def test_train_tree(tmp_path, monkeypatch, capsys):
    (tmp_path / "tiny.yml").write_text(TINY_TREE)
    run_example("train_tree.py", str(tmp_path / "tiny.yml"), "--out", str(tmp_path / "out"), monkeypatch=monkeypatch)
    assert "top: Skill(" in capsys.readouterr().out and (tmp_path / "out" / "manifest.json").is_file()
