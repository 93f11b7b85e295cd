"""Optuna sweeps of ``python -m sb3_skilltree.zoo train -optimize`` shared by several workers."""

import os
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

optuna = pytest.importorskip("optuna")
pytest.importorskip("rl_zoo3")

from optuna.distributions import FloatDistribution  # noqa: E402
from optuna.storages import RetryHeartbeatStaleTrialCallback  # noqa: E402
from optuna.trial import TrialState  # noqa: E402

from sb3_skilltree.zoo.manager import GlobalBudgetStudy, make_storage  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HOST = socket.gethostname()
retried_trial_number = RetryHeartbeatStaleTrialCallback.retried_trial_number
N_PARAMS = 8  # rl-zoo3's DDPG/TD3 sampler draws 8 parameters, then trains
pytestmark = pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")


def _spec(tmp_path: Path, kind: str) -> str:
    return str(tmp_path / "study.log") if kind == "journal" else f"sqlite:///{tmp_path / 'study.db'}"


def _reader(spec: str) -> "optuna.storages.BaseStorage":
    """A plain Optuna storage on ``spec`` (no heartbeat, no retries), to look at the study from outside."""
    if spec.endswith(".log"):
        return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(spec))
    return optuna.storages.RDBStorage(spec, engine_kwargs={"connect_args": {"timeout": 1}})


def _trials(storage: "str | optuna.storages.BaseStorage", name: str = "S") -> list:
    """The study's trials ([] while it does not exist)."""
    try:
        return optuna.load_study(study_name=name, storage=_reader(storage) if isinstance(storage, str) else storage).trials
    except KeyError:
        return []


def _params(trial) -> tuple:
    return tuple(sorted(trial.params.items()))


@pytest.mark.parametrize("kind", ["journal", "sqlite"])
def test_budget_study_takes_over_a_dead_workers_trial(tmp_path, kind):
    """In-process: a RUNNING trial whose heartbeats stopped is failed, re-run with its parameters, and counted once."""
    spec = _spec(tmp_path, kind)
    storage = make_storage(spec, heartbeat_interval=1, grace_period=1)
    optuna.create_study(storage=storage, study_name="S", direction="maximize")
    dead = GlobalBudgetStudy("S", storage)
    with pytest.warns(UserWarning, match="Heartbeat"):  # Optuna's note that ask() alone sends no heartbeats
        orphan = dead.ask({"x": FloatDistribution(0, 1)})  # a worker that died at once: one heartbeat, then none
    storage.record_heartbeat(orphan._trial_id)
    time.sleep(2.5)  # SQLite's clock (CURRENT_TIMESTAMP) has 1 s resolution

    study = GlobalBudgetStudy("S", storage, sampler=optuna.samplers.RandomSampler(seed=0), max_total_trials=3)
    study.optimize(lambda trial: trial.suggest_float("x", 0, 1))
    trials = _trials(spec)
    assert [trial.state for trial in trials] == [TrialState.FAIL] + 3 * [TrialState.COMPLETE]
    assert retried_trial_number(trials[1]) == 0 and trials[1].params == trials[0].params
    assert {trial.user_attrs["worker"] for trial in trials[1:]} == {f"{HOST}:{os.getpid()}"}
    study.optimize(lambda trial: 1.0)  # the budget is spent: returns at once
    assert len(_trials(spec)) == 4


def test_interrupted_trial_is_queued_again(tmp_path):
    spec = _spec(tmp_path, "journal")
    storage = make_storage(spec, heartbeat_interval=1)
    optuna.create_study(storage=storage, study_name="S")
    study = GlobalBudgetStudy("S", storage, max_total_trials=2)

    def interrupted(trial) -> float:
        trial.suggest_float("x", 0, 1)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        study.optimize(interrupted)
    failed, queued = _trials(spec)
    assert (failed.state, queued.state) == (TrialState.FAIL, TrialState.WAITING)
    assert retried_trial_number(queued) == 0 and queued.params == failed.params
    study.optimize(lambda trial: trial.suggest_float("x", 0, 1))
    assert [trial.state for trial in _trials(spec)] == [TrialState.FAIL] + 2 * [TrialState.COMPLETE]


def _worker(spec: str, log_folder: Path, budget: int, output: Path) -> subprocess.Popen:
    command = [
        sys.executable, "-m", "sb3_skilltree.zoo", "train", "--algo", "ddpg", "--env", "Pendulum-v1", "-n", "1500",
        "-optimize", "--storage", spec, "--study-name", "S", "--max-total-trials", str(budget), "--seed", "0",
        "--n-evaluations", "1", "--eval-episodes", "1", "--pruner", "none", "--no-optim-plots", "--num-threads", "1",
        "--heartbeat-interval", "1", "--grace-period", "5", "-f", str(log_folder),
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    with output.open("w") as file:  # a file, not a pipe: a pipe nobody reads could fill up and block the worker
        return subprocess.Popen(command, cwd=ROOT, env=env, stdout=file, stderr=subprocess.STDOUT)


@pytest.mark.parametrize("kind", ["journal", "sqlite"])
def test_two_workers_one_killed_mid_trial(tmp_path, kind):
    """Two worker processes share a study; one is SIGKILLed while it runs a trial. The other re-runs that trial
    (same parameters) after the grace period, and the study ends with exactly the budget of COMPLETE trials."""
    spec, budget = _spec(tmp_path, kind), 6
    # Started together, both create the study.
    first, second = (
        _worker(spec, tmp_path, budget, tmp_path / "first.out"),
        _worker(spec, tmp_path, budget, tmp_path / "second.out"),
    )
    try:
        victim, survivor = f"{HOST}:{first.pid}", f"{HOST}:{second.pid}"
        reader = _reader(spec)
        deadline = time.monotonic() + 600  # only a bound on a hang: the moment comes within seconds
        killed = None
        # Both workers up, and the first one training (all parameters drawn; a kill while it draws them works as well:
        # the retry keeps the parameters drawn so far and draws the rest). The first worker is stopped while we look,
        # so that the trial we see RUNNING is the one the kill interrupts.
        while killed is None:
            assert first.poll() is None and second.poll() is None, "a worker ended before it could be killed"
            assert time.monotonic() < deadline, "no moment with both workers up and the first one running a trial"
            first.send_signal(signal.SIGSTOP)
            try:
                trials = _trials(reader)
            except optuna.exceptions.StorageInternalError:  # stopped while it held SQLite's lock
                trials = []
            running = [
                trial for trial in trials if trial.state == TrialState.RUNNING and trial.user_attrs.get("worker") == victim
            ]
            # (Not while the journal's lock file exists: a worker killed holding it blocks the others for the lock's
            # own 30 s grace period.)
            idle = not os.path.lexists(spec + ".lock")
            if (
                idle
                and running
                and len(running[0].params) == N_PARAMS
                and any(t.user_attrs.get("worker") == survivor for t in trials)
            ):
                first.send_signal(signal.SIGKILL)
                killed = running[0].number
            else:
                first.send_signal(signal.SIGCONT)
                time.sleep(0.05)
        first.wait(timeout=10)
        # Six short trials take ~1-2 min on 2 idle cores; the generous limit only catches a hung worker (a machine
        # busy with training runs once took over 180 s), and its output says where it was.
        try:
            second.wait(timeout=900)
        except subprocess.TimeoutExpired:
            pytest.fail("the surviving worker did not finish in 900 s; its output:\n" + (tmp_path / "second.out").read_text())
        assert second.returncode == 0, (tmp_path / "second.out").read_text()
    finally:  # never leave a worker behind, least of all a stopped one
        for process in (first, second):
            if process.poll() is None:
                process.kill()
                process.wait()

    trials = _trials(spec)
    states = Counter(trial.state for trial in trials)
    assert states[TrialState.COMPLETE] == budget, states  # none lost, none extra
    assert set(states) == {TrialState.COMPLETE, TrialState.FAIL}  # nothing left RUNNING or WAITING
    assert len({trial.number for trial in trials}) == len(trials)
    failed = [trial for trial in trials if trial.state == TrialState.FAIL]
    assert [trial.number for trial in failed] == [killed]
    retries = [trial for trial in trials if retried_trial_number(trial) == killed]
    assert len(retries) == 1 and retries[0].state == TrialState.COMPLETE
    assert retries[0].params == failed[0].params and retries[0].user_attrs["worker"] == survivor
    # Each parameter set was evaluated once, except the killed trial's, run again once.
    evaluated = Counter(_params(trial) for trial in trials)
    assert {params: n for params, n in evaluated.items() if n > 1} == {_params(failed[0]): 2}
    assert {trial.user_attrs["worker"] for trial in trials} == {victim, survivor}
