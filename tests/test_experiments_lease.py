"""Run folder leases: one holder at a time, takeover only once expired, a lost lease stops a run without writing."""

import json
import os
import pickle
import subprocess
import sys
import threading
import time

import pytest

from sb3_skilltree.experiments import Arm, Experiment
from sb3_skilltree.experiments.lease import LEASE, Lease, LeaseLost, check_lease_times, lease_expired, read_lease
from sb3_skilltree.experiments.runner import attempt_run, run_dir, run_one

TINY = {"learning_starts": 100, "policy_kwargs": {"net_arch": [16, 16]}, "buffer_size": 4000}


def tiny(steps: int = 600) -> Experiment:
    arm = Arm("ddpg", "DDPG", "DDPG", "SkillTree/CheetahWalk-v0", steps, overrides=TINY)
    return Experiment("tiny", "tiny", "-", (arm,), seeds=(0,), eval_interval=200, eval_episodes=1, final_episodes=1)


def test_one_holder_at_a_time_and_release(tmp_path):
    first, second = Lease(tmp_path, "a"), Lease(tmp_path, "b")
    assert first.acquire()
    try:
        assert not second.acquire()  # held by a live process with a fresh heartbeat
        record = read_lease(tmp_path)
        assert record["token"] == first.token and record["driver"] == "a" and record["pid"] == os.getpid()
    finally:
        first.release()
    assert read_lease(tmp_path) is None
    assert second.acquire()
    second.release()


def test_expired_lease_is_taken_over_and_the_old_holder_loses_it(tmp_path):
    old = Lease(tmp_path, "old", ttl=0.5, heartbeat=0.25)
    assert old.acquire()
    old._stop.set()  # the holder stalls: no more heartbeats
    old._thread.join()
    assert not Lease(tmp_path, "new").acquire()  # not yet expired
    time.sleep(0.6)
    assert lease_expired(read_lease(tmp_path))
    new = Lease(tmp_path, "new")
    assert new.acquire()
    try:
        old.renew()  # the stalled holder wakes up: the lease is someone else's now
        assert old.lost
        with pytest.raises(LeaseLost, match=r"lost the lease of .* to .* \(driver new\): stopped without writing") as info:
            old.check()
        assert pickle.loads(pickle.dumps(info.value)).folder == tmp_path
        assert read_lease(tmp_path)["token"] == new.token  # the old one's release leaves the new lease alone
        old.release()
        assert read_lease(tmp_path)["token"] == new.token
    finally:
        new.release()


def test_lease_of_a_dead_process_on_this_host_is_free_at_once(tmp_path):
    process = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead = Lease(tmp_path, "dead")
    record = {**dead._record(time.time()), "pid": int(process.stdout)}
    (tmp_path / LEASE).write_text(json.dumps(record))
    taker = Lease(tmp_path, "taker")
    assert taker.acquire()
    taker.log_taken()
    taker.release()
    (entry,) = [json.loads(line) for line in (tmp_path / "lease.log").read_text().splitlines()]
    assert entry["previous"] == record["token"] and entry["driver"] == "taker"


def test_heartbeat_renews_reports_progress_and_sees_the_stop_file(tmp_path):
    stop = tmp_path / "stop"
    lease = Lease(tmp_path, "a", ttl=3.0, heartbeat=0.2, stop_file=stop)
    assert lease.acquire()
    try:
        first = read_lease(tmp_path)["heartbeat"]
        lease.num_timesteps = 123
        time.sleep(1.3)
        record = read_lease(tmp_path)
        assert record["heartbeat"] > first and record["num_timesteps"] == 123
        assert not lease.stop_requested
        stop.write_text("x")
        time.sleep(1.3)
        assert lease.stop_requested and not lease.lost
    finally:
        lease.release()


def test_unreachable_folder_past_ttl_loses_the_lease(tmp_path, monkeypatch):
    lease = Lease(tmp_path, "a", ttl=0.3, heartbeat=0.1)
    assert lease.acquire()
    lease._stop.set()
    lease._thread.join()
    monkeypatch.setattr(Lease, "_write_temporary", lambda self, now: (_ for _ in ()).throw(OSError("gone")))
    lease.renew()
    assert not lease.lost  # within ttl: keep going
    time.sleep(0.4)
    lease.renew()
    assert lease.lost


def test_a_holder_that_stalled_past_ttl_gives_the_lease_up_without_writing(tmp_path):
    """Once its heartbeat is older than ttl another worker may be taking the lease: renewing could overwrite that."""
    lease = Lease(tmp_path, "a", ttl=0.3, heartbeat=0.1)
    assert lease.acquire()
    lease._stop.set()  # the holder stalls: no more heartbeats
    lease._thread.join()
    time.sleep(0.4)
    before = (tmp_path / LEASE).read_text()
    lease.renew()  # the record still names it, but it has expired
    assert lease.lost and (tmp_path / LEASE).read_text() == before
    with pytest.raises(LeaseLost):
        lease.check()
    taker = Lease(tmp_path, "b")
    assert taker.acquire()  # expired: free for the next worker
    taker.release()


@pytest.mark.parametrize(
    "ttl, heartbeat, error, match",
    [(0, 1, ValueError, "lease_ttl"), (10, 10, ValueError, "heartbeat"), (10, "1", TypeError, "heartbeat")],
)
def test_bad_lease_times(tmp_path, ttl, heartbeat, error, match):
    with pytest.raises(error, match=match):
        check_lease_times(ttl, heartbeat)
    with pytest.raises(error, match=match):
        Lease(tmp_path, "a", ttl, heartbeat)
    assert not list(tmp_path.iterdir())


def test_lost_lease_stops_a_run_without_writing(tmp_path):
    experiment = tiny(3000)
    arm = experiment.arms[0]
    folder = run_dir(tmp_path, experiment, arm, 0)
    # No background heartbeat during the run: one racing the takeover below could write our lease back over it.
    lease = Lease(folder, "a", ttl=60, heartbeat=30)
    assert lease.acquire()
    check = lease.check

    def take_over_then_check():  # another worker takes the run once the first checkpoint exists; a heartbeat sees it
        if (folder / "checkpoints" / "checkpoint.json").is_file() and read_lease(folder)["token"] == lease.token:
            (folder / LEASE).write_text(json.dumps({**read_lease(folder), "token": "other", "driver": "b"}))
            lease.renew()
        check()

    lease.check = take_over_then_check  # type: ignore[method-assign]
    with pytest.raises(LeaseLost, match=r"\(driver b\)"):
        run_one(experiment, arm, 0, tmp_path, checkpoint_freq=250, progress_bar=False, lease=lease)
    lease.release()
    state = json.loads((folder / "checkpoints" / "checkpoint.json").read_text())
    rows = (folder / "evaluations.csv").read_text().splitlines()
    time.sleep(0.5)
    # Nothing written after the loss was seen: the checkpoint and evaluations stay as they were, no result.
    assert json.loads((folder / "checkpoints" / "checkpoint.json").read_text()) == state
    assert (folder / "evaluations.csv").read_text().splitlines() == rows
    assert not (folder / "result.json").exists() and read_lease(folder)["token"] == "other"


def test_attempt_waits_for_the_holder_and_reads_its_result(tmp_path):
    experiment = tiny()
    arm = experiment.arms[0]
    folder = run_dir(tmp_path, experiment, arm, 0)
    holder = Lease(folder, "first")
    assert holder.acquire()

    def finish():  # the holder trains the run meanwhile
        run_one(experiment, arm, 0, tmp_path, progress_bar=False, lease=holder)
        holder.release()

    worker = threading.Thread(target=finish)
    worker.start()
    result = attempt_run(experiment, arm, 0, tmp_path, "second", heartbeat=0.5)
    worker.join()
    assert result == json.loads((folder / "result.json").read_text())
    assert not (folder / "lease.log").exists()  # the second attempt never took the lease


def test_attempt_honours_a_stop_file_while_waiting(tmp_path):
    experiment = tiny()
    arm = experiment.arms[0]
    holder = Lease(run_dir(tmp_path, experiment, arm, 0), "first")
    assert holder.acquire()
    stop = tmp_path / "stop"
    stop.write_text("x")
    try:
        assert attempt_run(experiment, arm, 0, tmp_path, "second", heartbeat=0.5, stop_file=stop) is None
    finally:
        holder.release()
