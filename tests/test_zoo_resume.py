"""``python -m sb3_skilltree.zoo train``: SIGTERM saves like SIGINT, ``--resume`` continues from the latest checkpoint."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sb3_skilltree import zoo
from sb3_skilltree.zoo.options import complete_pickle, saved_num_timesteps

pytest.importorskip("rl_zoo3")

ROOT = Path(__file__).resolve().parents[1]
TOTAL = 2000
TRAIN = [
    "train", "--algo", "ddpg", "--env", "Pendulum-v1", "-n", str(TOTAL), "--save-freq", "250", "--save-replay-buffer",
    "--eval-freq", "-1", "--seed", "0", "--verbose", "0", "--num-threads", "1", "--log-interval", "-2",
    "--hyperparams", "policy_kwargs:dict(net_arch=[32,32])", "learning_starts:100",
]  # fmt: skip


def _zoo(log_folder: Path, *extra: str) -> tuple[subprocess.Popen, Path]:
    """``python -m sb3_skilltree.zoo train ...`` in the background, with its output in a file (a pipe nobody reads
    could fill up and block it)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-m", "sb3_skilltree.zoo", *TRAIN, "-f", str(log_folder), *extra]
    output = log_folder / f"zoo_{len(list(log_folder.glob('zoo_*.out')))}.out"
    with output.open("w") as file:
        return subprocess.Popen(command, cwd=ROOT, env=env, stdout=file, stderr=subprocess.STDOUT), output


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:  # the test failed: leave nothing running
        process.kill()
        process.wait()


def _interrupt_after_checkpoint(log_folder: Path, sig: int, ready: str = "rl_model_replay_buffer_250_steps.pkl") -> Path:
    """Start a run, send it ``sig`` once the file ``ready`` is complete in its run folder."""
    run = log_folder / "ddpg" / "Pendulum-v1_1"
    process, output = _zoo(log_folder)
    deadline = time.monotonic() + 120
    try:
        while not (complete_pickle(run / ready) if ready.endswith(".pkl") else saved_num_timesteps(run / ready)):
            assert process.poll() is None, output.read_text()
            assert time.monotonic() < deadline, f"no {ready} within 120 s"
            time.sleep(0.02)
        process.send_signal(sig)
        process.wait(timeout=120)
    finally:
        _stop(process)
    assert process.returncode == (0 if sig == signal.SIGTERM else -signal.SIGKILL), output.read_text()
    return run


def _resume(log_folder: Path) -> Path:
    process, output = _zoo(log_folder, "--resume")
    try:
        process.wait(timeout=180)
    finally:
        _stop(process)
    assert process.returncode == 0, output.read_text()
    assert "Resuming at step" in output.read_text(), output.read_text()
    return log_folder / "ddpg" / "Pendulum-v1_2"


def _buffer(path: Path):
    from stable_baselines3.common.save_util import load_from_pkl

    return load_from_pkl(path)


def _assert_continues(resumed: Path, checkpoint: zoo.Checkpoint) -> None:
    """The resumed run ends at TOTAL steps and its buffer starts with the checkpoint's transitions."""
    assert saved_num_timesteps(resumed / "Pendulum-v1.zip") == TOTAL
    assert checkpoint.replay_buffer is not None
    before, after = _buffer(checkpoint.replay_buffer), _buffer(resumed / "replay_buffer.pkl")
    assert before.pos > 0
    # One buffer row per step; an interrupt between env.step and the buffer write may drop one transition.
    assert checkpoint.num_timesteps - 1 <= before.pos <= checkpoint.num_timesteps
    assert after.pos == before.pos + TOTAL - checkpoint.num_timesteps
    for field in ("observations", "actions", "rewards", "next_observations", "dones"):
        np.testing.assert_array_equal(getattr(after, field)[: before.pos], getattr(before, field)[: before.pos])
    assert np.abs(after.observations[before.pos : after.pos]).sum() > 0  # and the rest was filled by the resumed run


def test_sigterm_saves_and_resume_continues(tmp_path):
    run = _interrupt_after_checkpoint(tmp_path, signal.SIGTERM)
    steps = saved_num_timesteps(run / "Pendulum-v1.zip")  # the save on interrupt
    assert steps is not None and 250 <= steps < TOTAL
    checkpoint = zoo.find_checkpoint(tmp_path, "ddpg", "Pendulum-v1")
    assert checkpoint == zoo.Checkpoint(run / "Pendulum-v1.zip", steps, run / "replay_buffer.pkl")
    _assert_continues(_resume(tmp_path), checkpoint)
    # The resumed run is now the latest: resuming again finds its final save, with nothing left to train.
    assert zoo.find_checkpoint(tmp_path, "ddpg", "Pendulum-v1").num_timesteps == TOTAL


def test_sigkill_resumes_from_the_last_checkpoint(tmp_path):
    # Killed once the 750-step checkpoint model is written: the 500-step buffer before it is surely complete.
    run = _interrupt_after_checkpoint(tmp_path, signal.SIGKILL, ready="rl_model_750_steps.zip")
    assert not (run / "Pendulum-v1.zip").exists()  # no save on SIGKILL: the checkpoints are all there is
    checkpoint = zoo.find_checkpoint(tmp_path, "ddpg", "Pendulum-v1")
    assert checkpoint.model.name.startswith("rl_model_") and checkpoint.num_timesteps >= 500  # at most one interval lost
    _assert_continues(_resume(tmp_path), checkpoint)


def test_checkpoint_choice(tmp_path):
    """Newest run first; in it, a checkpoint whose buffer is complete, then the most steps; cut-off files are skipped."""
    from stable_baselines3 import DDPG
    from stable_baselines3.common.save_util import save_to_pkl

    model = DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, buffer_size=10)
    runs = tmp_path / "ddpg"
    for run_id in ("1", "2", "3", "x"):
        (runs / f"Pendulum-v1_{run_id}").mkdir(parents=True)

    def save(path: Path, steps: int, buffer: bool = True, cut: bool = False) -> None:
        model.num_timesteps = steps
        model.save(path)
        if buffer:
            pickle = path.parent / (
                "replay_buffer.pkl" if path.name == "Pendulum-v1.zip" else f"rl_model_replay_buffer_{steps}_steps.pkl"
            )
            save_to_pkl(pickle, model.replay_buffer)
            if cut:
                pickle.write_bytes(pickle.read_bytes()[:-10])

    save(runs / "Pendulum-v1_1" / "rl_model_750_steps.zip", 750)
    save(runs / "Pendulum-v1_2" / "rl_model_250_steps.zip", 250)
    save(runs / "Pendulum-v1_2" / "rl_model_500_steps.zip", 500, cut=True)  # killed while writing the buffer
    (runs / "Pendulum-v1_2" / "Pendulum-v1.zip").write_bytes(b"PK\x03\x04 cut")  # killed while writing the model
    # Pendulum-v1_3: killed before its first checkpoint; Pendulum-v1_x: not a run folder
    found = zoo.find_checkpoint(tmp_path, "ddpg", "Pendulum-v1")
    assert (found.model.parent.name, found.num_timesteps) == ("Pendulum-v1_2", 250)
    assert found.replay_buffer == runs / "Pendulum-v1_2" / "rl_model_replay_buffer_250_steps.pkl"
    save(runs / "Pendulum-v1_3" / "Pendulum-v1.zip", 900, buffer=False)  # no buffer saved: still better than nothing
    assert zoo.find_checkpoint(tmp_path, "ddpg", "Pendulum-v1") == zoo.Checkpoint(
        runs / "Pendulum-v1_3" / "Pendulum-v1.zip", 900
    )


def test_resume_errors(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", sys.argv[:1])
    assert zoo.main(["train", "--algo", "ddpg", "--env", "Pendulum-v1", "-f", str(tmp_path), "--resume"]) == 2
    error = capsys.readouterr().err
    assert f"no checkpoint of ddpg on Pendulum-v1 in {tmp_path / 'ddpg'}/Pendulum-v1_<id>/" in error
    assert "rl_model_<steps>_steps.zip" in error
    assert zoo.main(["train", "--resume", "-i", "model.zip"]) == 2
    assert "drop -i" in capsys.readouterr().err
    assert zoo.main(["train", "--heartbeat-interval", "0"]) == 2
    assert "--heartbeat-interval must be at least 1" in capsys.readouterr().err


def test_split_options():
    found, rest = zoo.split_options(
        ["--algo", "naf", "--resume", "--heartbeat-interval", "5", "--grace-period=20", "--max-retry", "-1", "-n", "-1"]
    )
    assert found == {"resume": True, "heartbeat_interval": 5, "grace_period": 20, "max_retry": None}
    assert rest == ["--algo", "naf", "-n", "-1"]
