"""Kill an experiment run with SIGTERM / SIGINT and rerun it: it resumes from its checkpoint."""

import csv
import json
import signal
import subprocess
import sys
import time

import pytest

SCRIPT = """
import sys
from sb3_skilltree.checkpoint import TrainingInterrupted
from sb3_skilltree.experiments import Arm, Experiment, run_experiment

tiny = {"learning_starts": 100, "policy_kwargs": {"net_arch": [16, 16]}, "buffer_size": 4000}
arm = Arm("ddpg", "DDPG", "DDPG", "SkillTree/CheetahWalk-v0", 3000, overrides=tiny)
experiment = Experiment("tiny", "tiny", "-", (arm,), seeds=(0,), eval_interval=1000, eval_episodes=1, final_episodes=1)
try:
    run_experiment(experiment, runs_dir=sys.argv[1], workers=1, checkpoint_freq=250, progress_bar=False)
except TrainingInterrupted as error:
    print(error, file=sys.stderr)
    sys.exit(130)
"""


def _checkpoint_step(path):
    try:
        return json.loads(path.read_text())["num_timesteps"]
    except (OSError, ValueError, KeyError):
        return 0


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_killed_run_resumes(tmp_path, signum):
    script = tmp_path / "run.py"
    script.write_text(SCRIPT)
    folder = tmp_path / "runs" / "tiny" / "ddpg" / "seed0"
    state = folder / "checkpoints" / "checkpoint.json"
    process = subprocess.Popen([sys.executable, str(script), str(tmp_path / "runs")], stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while _checkpoint_step(state) < 1250 and process.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert process.poll() is None, process.stderr.read() if process.stderr else ""
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "interrupted" in err
    stopped_at = json.loads(state.read_text())["num_timesteps"]
    assert 1250 <= stopped_at < 3000
    assert not (folder / "result.json").exists()
    with open(folder / "monitor.csv") as file:
        episodes_before = len(file.readlines())

    subprocess.run([sys.executable, str(script), str(tmp_path / "runs")], check=True, capture_output=True, timeout=300)
    result = json.loads((folder / "result.json").read_text())
    assert result["steps"] == 3000 and result["low_level_steps"] == 3000  # counter restored, not restarted at 0
    assert (folder / "model.zip").is_file() and not (folder / "checkpoints").exists()  # the checkpoint made way
    with open(folder / "evaluations.csv", newline="") as file:
        assert [int(row["timesteps"]) for row in csv.DictReader(file)] == [1000, 2000, 3000]  # none lost, none twice
    with open(folder / "monitor.csv") as file:
        assert len(file.readlines()) >= episodes_before  # appended to, not overwritten
