"""The Ray backend on a real local cluster: a head and a second node on this machine, one CPU each.

Every run here is a tiny DDPG on the walk course; the local backend's results (in-process, same machine) are what
the Ray runs must equal, whether they ran straight through, had their worker killed, or were stopped and rerun.
"""

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from sb3_skilltree.experiments import Arm, Experiment, run_experiment
from sb3_skilltree.experiments import ray_backend
from sb3_skilltree.experiments.lease import read_lease

ray = pytest.importorskip("ray")
from ray.cluster_utils import Cluster  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = {"learning_starts": 100, "policy_kwargs": {"net_arch": [16, 16]}, "buffer_size": 4000}
DRIVER = """
import sys
from sb3_skilltree.experiments import Arm, Experiment, run_experiment

runs, address, steps, seeds = sys.argv[1], sys.argv[2], int(sys.argv[3]), tuple(int(s) for s in sys.argv[4].split(","))
arm = Arm("ddpg", "DDPG", "DDPG", "SkillTree/CheetahWalk-v0", steps, overrides={TINY!r})
experiment = Experiment("tiny", "tiny", "-", (arm,), seeds=seeds, eval_interval=1000, eval_episodes=1, final_episodes=1)
try:
    run_experiment(experiment, runs_dir=runs, checkpoint_freq=250, progress_bar=False, backend="ray", address=address)
except KeyboardInterrupt:
    sys.exit(130)
print("driver done", flush=True)
""".replace("{TINY!r}", repr(TINY))


def tiny(steps: int, seeds: tuple[int, ...]) -> Experiment:
    arm = Arm("ddpg", "DDPG", "DDPG", "SkillTree/CheetahWalk-v0", steps, overrides=TINY)
    return Experiment("tiny", "tiny", "-", (arm,), seeds=seeds, eval_interval=1000, eval_episodes=1, final_episodes=1)


@pytest.fixture(scope="module")
def cluster():
    # A short temporary folder of its own (Ray's sockets live there; a deep pytest path can exceed their length limit)
    memory, temp_dir = 80 * 1024**2, tempfile.mkdtemp(prefix="ray-")
    # Ray writes the cluster's address to <RAY_TMPDIR or /tmp>/ray/ray_current_cluster, a folder only a default-temp-dir
    # node creates: keep it in the temporary folder too (a fresh machine has no /tmp/ray)
    previous = os.environ.get("RAY_TMPDIR")
    os.environ["RAY_TMPDIR"] = temp_dir
    os.makedirs(os.path.join(temp_dir, "ray"), exist_ok=True)
    try:
        cluster = Cluster(
            initialize_head=True,
            head_node_args={"num_cpus": 1, "object_store_memory": memory, "temp_dir": temp_dir},
            enable_token_auth=False,
        )
        cluster.add_node(num_cpus=1, object_store_memory=memory, temp_dir=temp_dir)
        cluster.wait_for_nodes()
        yield cluster
        cluster.shutdown()
    finally:
        if previous is None:
            del os.environ["RAY_TMPDIR"]
        else:
            os.environ["RAY_TMPDIR"] = previous
        shutil.rmtree(temp_dir, ignore_errors=True)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The local backend's runs (one process), seeds 0 and 1 of 1000 steps and seed 0 of 3000."""
    root = tmp_path_factory.mktemp("local")
    run_experiment(tiny(1000, (0, 1)), runs_dir=root / "short", workers=1, checkpoint_freq=250, progress_bar=False)
    run_experiment(tiny(3000, (0,)), runs_dir=root / "long", workers=1, checkpoint_freq=250, progress_bar=False)
    return root


def run_folder(runs: Path, seed: int) -> Path:
    return runs / "tiny" / "ddpg" / f"seed{seed}"


def same_results(a: Path, b: Path) -> None:
    """Equal evaluation rows, final evaluation and training episodes (wall-clock columns aside)."""
    for name in ("evaluations.csv",):
        with open(a / name) as x, open(b / name) as y:
            assert list(csv.DictReader(x)) == list(csv.DictReader(y))
    ra, rb = (json.loads((folder / "result.json").read_text()) for folder in (a, b))
    assert ra["final"] == rb["final"] and ra["episodes"] == rb["episodes"] and ra["low_level_steps"] == rb["low_level_steps"]


def acquisitions(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "lease.log").read_text().splitlines()]


def start_driver(tmp_path: Path, runs: Path, address: str, steps: int, seeds: str) -> subprocess.Popen:
    script = tmp_path / "driver.py"
    script.write_text(DRIVER)
    return subprocess.Popen(
        [sys.executable, str(script), str(runs), address, str(steps), seeds],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


#: Seconds a wait may last before the test calls the driver hung: a guard against hangs, not a speed check (a Ray
#: worker on a busy 2-core machine took over 180 s to reach its first checkpoints).
HANG = 600


def wait_for(condition, timeout: float = HANG, process: subprocess.Popen | None = None) -> None:
    deadline = time.time() + timeout
    while not condition():
        if process is not None and process.poll() is not None:
            pytest.fail(f"driver ended early: {process.communicate()}")
        assert time.time() < deadline, "timed out"
        time.sleep(0.1)


def checkpoint_step(folder: Path) -> int:
    try:
        return json.loads((folder / "checkpoints" / "checkpoint.json").read_text())["num_timesteps"]
    except (OSError, ValueError, KeyError):
        return 0


def test_runs_on_both_nodes_and_equal_the_local_backend(tmp_path, cluster, local):
    runs = tmp_path / "runs"
    results = run_experiment(
        tiny(1000, (0, 1)), runs_dir=runs, checkpoint_freq=250, progress_bar=False, backend="ray", address=cluster.address
    )
    assert [r["seed"] for r in results] == [0, 1]
    nodes = set()
    for seed in (0, 1):
        same_results(run_folder(runs, seed), run_folder(local / "short", seed))
        (acquired,) = acquisitions(run_folder(runs, seed))
        nodes.add(acquired["node"])
        assert read_lease(run_folder(runs, seed)) is None  # released
        assert "attempt by driver" in (run_folder(runs, seed) / "worker.log").read_text()
    assert len(nodes) == 2  # one run per node: each node has one CPU


def test_killed_worker_is_retried_and_resumes_from_its_checkpoint(tmp_path, cluster, local):
    runs = tmp_path / "runs"
    folder = run_folder(runs, 0)
    driver = start_driver(tmp_path, runs, cluster.address, 3000, "0")
    wait_for(lambda: checkpoint_step(folder) >= 1250, process=driver)
    holder = read_lease(folder)
    assert holder is not None
    os.kill(holder["pid"], signal.SIGKILL)  # the worker process dies mid-run
    out, err = driver.communicate(timeout=HANG)
    assert driver.returncode == 0 and "driver done" in out, err
    first, second = acquisitions(folder)
    assert second["previous"] == first["token"] and second["pid"] != first["pid"]  # the retry took the dead one's lease
    # No evaluation row lost or doubled, and every figure equal to the run that was never killed.
    same_results(folder, run_folder(local / "long", 0))


@pytest.mark.slow  # ~45 s; the lease logic it relies on is tested without Ray in test_experiments_lease.py
def test_second_driver_takes_no_run_the_first_holds(tmp_path, cluster, local):
    runs = tmp_path / "runs"
    first = start_driver(tmp_path, runs, cluster.address, 1000, "0,1")
    wait_for(lambda: all(read_lease(run_folder(runs, seed)) for seed in (0, 1)), process=first)
    second = start_driver(tmp_path, runs, cluster.address, 1000, "0,1")
    for driver in (first, second):
        out, err = driver.communicate(timeout=HANG)
        assert driver.returncode == 0 and "driver done" in out, err
    for seed in (0, 1):
        (acquired,) = acquisitions(run_folder(runs, seed))  # taken once, by the first driver; the second waited
        assert acquired["driver"].rsplit("-", 2)[1] == str(first.pid)
        same_results(run_folder(runs, seed), run_folder(local / "short", seed))


@pytest.mark.slow  # ~40 s; the stop file and exact resume are tested without Ray too
def test_ctrl_c_checkpoints_every_run_and_a_rerun_resumes(tmp_path, cluster, local):
    runs = tmp_path / "runs"
    driver = start_driver(tmp_path, runs, cluster.address, 3000, "0")
    folder = run_folder(runs, 0)
    wait_for(lambda: checkpoint_step(folder) >= 750, process=driver)
    driver.send_signal(signal.SIGINT)
    _, err = driver.communicate(timeout=HANG)
    assert driver.returncode == 130, err
    assert not (folder / "result.json").exists() and checkpoint_step(folder) >= 750
    assert read_lease(folder) is None  # the worker checkpointed, stopped and released its lease
    assert "interrupted by a stop request" in (folder / "worker.log").read_text()
    rerun = start_driver(tmp_path, runs, cluster.address, 3000, "0")
    _, err = rerun.communicate(timeout=HANG)
    assert rerun.returncode == 0, err
    same_results(folder, run_folder(local / "long", 0))


def test_unreachable_address_fails_fast(tmp_path):
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    started = time.time()
    result = subprocess.run(
        [sys.executable, "-m", "sb3_skilltree.experiments", "walk", "--backend", "ray", "--address", f"127.0.0.1:{port}",
         "--runs-dir", str(tmp_path / "runs")],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2 and time.time() - started < 60
    assert f"no Ray cluster answers at 127.0.0.1:{port}" in result.stderr
    assert not (tmp_path / "runs").exists()


def test_bad_address_missing_ray_and_untested_version(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="--address must be 'auto' or HOST:PORT"):
        ray_backend.check_address("nowhere")
    with pytest.raises(ValueError, match="unknown backend 'slurm'"):
        run_experiment(tiny(1000, (0,)), runs_dir=tmp_path, backend="slurm")
    monkeypatch.setattr(ray, "__version__", "1.13.0")
    with pytest.raises(ImportError, match=r"Ray 1\.13\.0 is installed; the ray backend is tested with >=2\.40,<3\.0"):
        run_experiment(tiny(1000, (0,)), runs_dir=tmp_path, backend="ray")
    monkeypatch.setitem(sys.modules, "ray", None)  # as if not installed
    with pytest.raises(ImportError, match=r"needs Ray, which is not installed: pip install 'sb3-skilltree\[ray\]'"):
        run_experiment(tiny(1000, (0,)), runs_dir=tmp_path, backend="ray")
    assert not list(tmp_path.iterdir())  # nothing written


def test_runs_folder_a_node_cannot_write_is_refused_before_any_run(tmp_path, cluster):
    blocker = tmp_path / "file"
    blocker.write_text("a file, not a folder")
    with pytest.raises(ray_backend.ClusterError, match=r"cannot write the runs folder .*file/runs"):
        run_experiment(tiny(1000, (0,)), runs_dir=blocker / "runs", backend="ray", address=cluster.address)
