"""Kill an experiment run (SIGTERM, SIGINT, SIGKILL) and rerun it: it resumes from its checkpoint and repeats the
uninterrupted run exactly."""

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


def _rows(path):
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def _episodes(monitor):
    """monitor.csv's episodes (return, length and course metrics), without the wall-clock column."""
    with open(monitor) as file:
        lines = file.readlines()[1:]  # the JSON header line
    rows = list(csv.DictReader(lines))
    return [{key: value for key, value in row.items() if key != "t"} for row in rows]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The same run, never interrupted: what every resumed run must repeat."""
    root = tmp_path_factory.mktemp("uninterrupted")
    script = root / "run.py"
    script.write_text(SCRIPT)
    subprocess.run([sys.executable, str(script), str(root / "runs")], check=True, capture_output=True, timeout=300)
    return root / "runs" / "tiny" / "ddpg" / "seed0"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_killed_run_resumes_exactly(tmp_path, signum, uninterrupted):
    # SIGTERM/SIGINT checkpoint where they land, mid-episode; SIGKILL leaves the last periodic checkpoint.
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
    if signum == signal.SIGKILL:
        assert process.returncode == -signal.SIGKILL
    else:
        assert process.returncode == 130, err
        assert "interrupted" in err
    stopped_at = json.loads(state.read_text())["num_timesteps"]
    assert 1250 <= stopped_at < 3000
    assert stopped_at % 1000 != 0  # mid-episode (the course's episodes are 1000 steps)
    assert not (folder / "result.json").exists()

    subprocess.run([sys.executable, str(script), str(tmp_path / "runs")], check=True, capture_output=True, timeout=300)
    result = json.loads((folder / "result.json").read_text())
    assert result["steps"] == 3000 and result["low_level_steps"] == 3000  # counter restored, not restarted at 0
    assert (folder / "model.zip").is_file() and not (folder / "checkpoints").exists()  # the checkpoint made way
    rows = _rows(folder / "evaluations.csv")
    assert [int(row["timesteps"]) for row in rows] == [1000, 2000, 3000]  # none lost, none twice
    # The resumed run goes on with the interrupted episode, the same random streams and the same simulator state:
    # every evaluation, the final one and every training episode equal those of the run that was never interrupted.
    assert rows == _rows(uninterrupted / "evaluations.csv")
    reference = json.loads((uninterrupted / "result.json").read_text())
    assert result["final"] == reference["final"] and result["episodes"] == reference["episodes"]
    assert _episodes(folder / "monitor.csv") == _episodes(uninterrupted / "monitor.csv")
    assert len(_episodes(folder / "monitor.csv")) == 3


PARALLEL = """
import sys
from sb3_skilltree.experiments import Arm, Experiment, run_experiment

tiny = {"learning_starts": 100, "policy_kwargs": {"net_arch": [16, 16]}, "train_freq": 4}
arm = Arm("ddpg", "DDPG", "DDPG", "SkillTree/CheetahWalk-v0", 20000, overrides=tiny)
experiment = Experiment("par", "par", "-", (arm,), seeds=(0, 1, 2, 3), eval_interval=10000, eval_episodes=1, final_episodes=1)
if __name__ == "__main__":  # spawned workers import this file again
    try:
        run_experiment(experiment, runs_dir=sys.argv[1], workers=2, checkpoint_freq=250, progress_bar=False)
    except KeyboardInterrupt:
        sys.exit(130)
"""


def test_parallel_run_stops_every_worker_on_sigterm(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(PARALLEL)
    runs = tmp_path / "runs" / "par" / "ddpg"
    process = subprocess.Popen([sys.executable, str(script), str(tmp_path / "runs")], stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 180
    states = [runs / f"seed{k}" / "checkpoints" / "checkpoint.json" for k in range(4)]
    while sum(_checkpoint_step(p) >= 500 for p in states) < 2 and process.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert process.poll() is None, process.stderr.read() if process.stderr else ""
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=90)
    assert process.returncode == 130, err
    # The two running seeds stopped at their checkpoints; the two queued ones never started (nor trained to the end).
    assert not list(runs.glob("seed*/result.json"))
    started = sorted(p.parent.parent.name for p in runs.glob("seed*/checkpoints/checkpoint.json"))
    assert len(started) == 2
    assert all(_checkpoint_step(p) < 20000 for p in states if p.is_file())
