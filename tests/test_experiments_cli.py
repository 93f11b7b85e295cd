import pytest

from sb3_skilltree.experiments.__main__ import main


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("walk", "slope", "jump", "steps"):
        assert f"{name}: " in out


@pytest.mark.parametrize(
    "argv, match",
    [
        (["fly"], "unknown experiment 'fly'; allowed: walk, slope, jump, box, steps"),
        (["walk", "--arms", "ppo"], "experiment 'walk' has no arm 'ppo'"),
        (["box", "--arms", "naf_box"], "init_from 'naf_walk' is not one of its arms ['naf_box'] (if --arms left it out"),
        (["walk", "--steps", "0"], "--steps must be an integer >= 1, got 0"),
        (["walk", "--workers", "0"], "--workers must be an integer >= 1, got 0"),
        (["walk", "--checkpoint-freq", "0"], "--checkpoint-freq must be an integer >= 1, got 0"),
        (["walk", "--seeds", "-1"], "seeds[0] must be an integer >= 0, got -1"),
        (["walk", "--cpus-per-run", "0"], "--cpus-per-run must be in (0.0, inf), got 0.0"),
        (["walk", "--max-retries", "-1"], "--max-retries must be an integer >= 0, got -1"),
        (["walk", "--lease-ttl", "0"], "lease_ttl must be in (0.0, inf), got 0.0"),
    ],
)
def test_bad_arguments_exit_2_before_training(tmp_path, capsys, argv, match):
    assert main([*argv, "--runs-dir", str(tmp_path)]) == 2
    assert match in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_report_only_on_empty_runs(tmp_path, capsys):
    assert main(["slope", "--report-only", "--runs-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Slope without and with a run-up" in out and "| no run-up (case 1) | 0 |" in out


def test_malformed_yaml_names_the_file(tmp_path, capsys):
    (tmp_path / "ddpg.yml").write_text("SkillTree/CheetahWalk-v0:\n  learning_starts: [1, 2\n")
    (tmp_path / "naf.yml").write_text("default:\n  learning_starts: 100\n")
    assert main(["walk", "--hyperparams-dir", str(tmp_path), "--runs-dir", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / 'ddpg.yml'}: malformed YAML" in err
    assert not (tmp_path / "runs").exists()


def test_unknown_hyperparameter_names_file_key_and_allowed(tmp_path, capsys):
    (tmp_path / "ddpg.yml").write_text("default:\n  learning_startz: 100\n")
    (tmp_path / "naf.yml").write_text("default:\n  learning_starts: 100\n")
    assert main(["walk", "--hyperparams-dir", str(tmp_path), "--runs-dir", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert "ddpg.yml" in err and "'learning_startz'" in err and "allowed:" in err and "'learning_starts'" in err


def test_missing_hyperparameter_file(tmp_path, capsys):
    assert main(["walk", "--hyperparams-dir", str(tmp_path), "--runs-dir", str(tmp_path / "runs")]) == 2
    assert "no hyperparameter file" in capsys.readouterr().err


def test_relative_hyperparams_dir_is_read_from_the_working_directory(tmp_path, monkeypatch, capsys):
    # A relative folder names the same files as its absolute path: the error (a bad key) comes from reading them.
    (tmp_path / "hp").mkdir()
    (tmp_path / "hp" / "ddpg.yml").write_text("default:\n  learning_startz: 100\n")
    (tmp_path / "hp" / "naf.yml").write_text("default:\n  learning_starts: 100\n")
    monkeypatch.chdir(tmp_path)
    assert main(["walk", "--hyperparams-dir", "hp", "--runs-dir", "runs"]) == 2
    err = capsys.readouterr().err
    assert "'learning_startz'" in err and "no hyperparameter file" not in err
