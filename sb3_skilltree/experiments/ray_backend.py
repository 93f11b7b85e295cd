"""Run an experiment's (arm, seed) runs as Ray tasks on a cluster the user already has (``--backend ray``).

Each run is one task (``cpus_per_run`` CPUs) that calls :func:`~sb3_skilltree.experiments.runner.attempt_run` on
the runs folder, which must be a path every node sees (a shared filesystem). A task whose worker dies is retried
by Ray (``max_retries``); the retry takes over the run's lease (at once when the dead worker was on the same host,
else once the lease expires) and resumes from the run's last checkpoint. Ctrl-C on the driver asks every run to
checkpoint and stop (a stop file the runs' leases look for), waits for them, and re-raises; rerunning the
driver resumes. Each run's output goes to ``worker.log`` in its folder.

Ray is an optional extra (``pip install 'sb3-skilltree[ray]'``), imported only here.
"""

from __future__ import annotations

import contextlib
import os
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from sb3_skilltree.checkpoint import TrainingInterrupted
from sb3_skilltree.experiments.arms import Arm, Experiment
from sb3_skilltree.experiments.lease import DEFAULT_HEARTBEAT, DEFAULT_TTL, read_lease
from sb3_skilltree.experiments.runner import attempt_run, run_dir

#: Ray versions this backend is tested with: at least the first, below the second.
RAY_VERSIONS = ((2, 40), (3, 0))
RAY_EXTRA = "pip install 'sb3-skilltree[ray]'"
#: Seconds to wait for a cluster's address to answer.
CONNECT_TIMEOUT = 30.0
#: Seconds to wait for every node's check of the runs folder (a node may first have to start a worker process).
PROBE_TIMEOUT = 120.0
#: Seconds the driver waits, after Ctrl-C, for the runs to checkpoint before it cancels them.
STOP_GRACE = 300.0


class ClusterError(RuntimeError):
    """A node of the cluster cannot use the runs folder, or does not answer."""


def import_ray() -> Any:
    """Ray, if installed in a tested version.

    :raises ImportError: Ray is missing or outside :data:`RAY_VERSIONS`, naming the extra to install
    """
    try:
        import ray
    except ImportError:
        raise ImportError(f"--backend ray needs Ray, which is not installed: {RAY_EXTRA}") from None
    (low, high), version = RAY_VERSIONS, _version(ray.__version__)
    if version is None or not low <= version < high:
        tested = f">={'.'.join(map(str, low))},<{'.'.join(map(str, high))}"
        raise ImportError(f"Ray {ray.__version__} is installed; the ray backend is tested with {tested}: {RAY_EXTRA}")
    return ray


def _version(text: str) -> tuple[int, int] | None:
    """(major, minor) of a version string, None if it has no such prefix."""
    parts = text.split(".")
    if len(parts) < 2 or not parts[0].isdigit() or not parts[1].isdigit():
        return None
    return int(parts[0]), int(parts[1])


def check_address(address: str | None, timeout: float = CONNECT_TIMEOUT) -> None:
    """Fail fast on an address that cannot be a running cluster: not ``auto`` nor ``HOST:PORT``, or no answer.

    :param address: ``None`` or ``"auto"`` (a cluster started on this machine), or ``HOST:PORT`` of its head
    :param timeout: seconds to wait for the head's port
    :raises ValueError: a malformed address
    :raises ConnectionError: nothing answers at ``HOST:PORT`` within ``timeout``
    """
    if address in (None, "auto") or str(address).startswith("ray://"):
        return
    host, _, port = str(address).rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"--address must be 'auto' or HOST:PORT of a Ray head node, got {address!r}")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as error:
        raise ConnectionError(
            f"no Ray cluster answers at {address} ({error}); start one with `ray start --head` and pass the address it "
            "prints, or --address auto on one of its nodes"
        ) from None


def _folder_probe() -> Callable[[str, str], tuple[str, str | None]]:
    """The task each node runs: is the driver's runs folder the same folder there, and writable?

    Made here, as a closure, so that Ray ships it by value and a worker runs it without importing this package
    (which imports torch and MuJoCo: slow for a worker starting on a busy node).
    """

    def probe(runs_dir: str, token: str) -> tuple[str, str | None]:
        import pathlib

        import ray

        node = ray.util.get_node_ip_address()
        folder = pathlib.Path(runs_dir)
        if not (folder / token).is_file():
            return node, f"does not see {folder / token}, which the driver wrote: {runs_dir} is not a shared folder"
        try:
            (folder / f"{token}.{node}").write_text("ok")
            (folder / f"{token}.{node}").unlink()
        except OSError as error:
            return node, f"cannot write to {runs_dir}: {error}"
        return node, None

    return probe


def check_nodes(ray: Any, runs_dir: Path, timeout: float = PROBE_TIMEOUT) -> list[str]:
    """Every alive node sees the driver's runs folder and can write to it.

    :param ray: the connected Ray module
    :param runs_dir: the runs folder (absolute)
    :param timeout: seconds to wait for every node's answer
    :return: the node IPs
    :raises ClusterError: the driver cannot write the folder, a node does not see it, cannot write to it, or does not
        answer in time
    """
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    token = f".probe-{time.time_ns()}"
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
        (runs_dir / token).write_text("driver")
    except OSError as error:
        raise ClusterError(f"the driver cannot write the runs folder {runs_dir}: {error}") from None
    try:
        probe = ray.remote(num_cpus=0)(_folder_probe())
        nodes = [node for node in ray.nodes() if node.get("Alive")]
        refs = [
            probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(node["NodeID"], soft=False)).remote(
                str(runs_dir), token
            )
            for node in nodes
        ]
        ready, _ = ray.wait(refs, num_returns=len(refs), timeout=timeout)
        if len(ready) < len(refs):
            raise ClusterError(f"{len(refs) - len(ready)} of {len(refs)} Ray nodes did not answer within {timeout:.0f} s")
        answers = ray.get(refs)
    finally:
        (runs_dir / token).unlink(missing_ok=True)
    errors = [f"node {node}: {error}" for node, error in answers if error is not None]
    if errors:
        raise ClusterError("; ".join(errors) + " (docs/scaling.md: the runs folder must be shared by every node)")
    return [node for node, _ in answers]


def _remote_attempt(
    experiment: Experiment, arm: Arm, seed: int, runs_dir: str, driver: str, options: dict[str, Any]
) -> dict[str, Any] | None:
    """A Ray task: one attempt at a run, its output in the run folder's ``worker.log``."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    folder = run_dir(runs_dir, experiment, arm, seed)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "worker.log", "a") as log, contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        print(f"attempt by driver {driver} on node {node}, host {socket.gethostname()}, pid {os.getpid()}", flush=True)
        try:
            return attempt_run(experiment, arm, seed, runs_dir, driver, progress_bar=False, node=node, **options)
        except TrainingInterrupted as error:
            print(error, flush=True)
            return None


def run_on_ray(
    experiment: Experiment,
    todo: list[tuple[Arm, int]],
    runs_dir: str | Path,
    driver: str,
    address: str | None = "auto",
    cpus_per_run: float = 1.0,
    max_retries: int = 3,
    checkpoint_freq: int = 5000,
    progress_bar: bool = True,
    tensorboard_log: str | None = None,
    lease_ttl: float = DEFAULT_TTL,
    heartbeat: float = DEFAULT_HEARTBEAT,
    log: Callable[[str], None] = print,
) -> None:
    """Run ``todo`` as Ray tasks and wait for them (see the module's docstring).

    :param experiment: the experiment
    :param todo: the (arm, seed) runs to run
    :param runs_dir: root of all runs, a folder every node sees
    :param driver: this driver's id
    :param address: the cluster (``auto``, ``HOST:PORT``, ``ray://HOST:PORT``), already checked by
        :func:`check_address` (``run_experiment`` does)
    :param cpus_per_run: CPUs each run reserves
    :param max_retries: how often Ray reruns a task whose worker died
    :param checkpoint_freq: low-level steps between checkpoints
    :param progress_bar: one bar: runs done of all, and the steps of the runs in flight
    :param tensorboard_log: TensorBoard folder (shared too)
    :param lease_ttl: seconds without a heartbeat after which a run's lease may be taken over
    :param heartbeat: seconds between heartbeats
    :param log: where messages go
    :raises KeyboardInterrupt: on Ctrl-C, once every run in flight checkpointed (or ``STOP_GRACE`` passed)
    :raises ClusterError: a node cannot use the runs folder (before any run starts)
    :raises RuntimeError: a run failed (the first failure named)
    """
    ray = import_ray()
    runs_dir = Path(runs_dir).resolve()
    tensorboard = None if tensorboard_log is None else str(Path(tensorboard_log).resolve())
    ray.init(address=address, log_to_driver=False, ignore_reinit_error=True)
    try:
        nodes = check_nodes(ray, runs_dir)
        log(f"[{experiment.name}] Ray: {len(todo)} runs on {len(nodes)} nodes ({', '.join(sorted(set(nodes)))})")
        stop_file = runs_dir / experiment.name / f".stop-{driver}"
        options = dict(
            checkpoint_freq=checkpoint_freq,
            tensorboard_log=tensorboard,
            lease_ttl=lease_ttl,
            heartbeat=heartbeat,
            stop_file=str(stop_file),
        )
        task = ray.remote(num_cpus=cpus_per_run, max_retries=max_retries, retry_exceptions=False)(_remote_attempt)
        refs = {task.remote(experiment, arm, seed, str(runs_dir), driver, options): (arm, seed) for arm, seed in todo}
        try:
            failures = _wait(ray, experiment, refs, runs_dir, progress_bar)
        except KeyboardInterrupt:
            log(f"\n[{experiment.name}] stopping: every run checkpoints first ({stop_file})")
            stop_file.parent.mkdir(parents=True, exist_ok=True)
            stop_file.write_text(driver)
            ray.wait(list(refs), num_returns=len(refs), timeout=STOP_GRACE)
            for ref in refs:
                ray.cancel(ref, force=True)
            raise
        finally:
            stop_file.unlink(missing_ok=True)
    finally:
        ray.shutdown()
    if failures:
        (arm, seed), error = failures[0]
        raise RuntimeError(f"{len(failures)} run(s) failed; first: {arm.name} seed {seed}: {error}")


def _wait(
    ray: Any, experiment: Experiment, refs: dict[Any, tuple[Arm, int]], runs_dir: Path, progress_bar: bool
) -> list[tuple[tuple[Arm, int], BaseException]]:
    """Wait for every task, showing runs done and the steps of those in flight; the failures."""
    pending = list(refs)
    failures: list[tuple[tuple[Arm, int], BaseException]] = []
    total_steps, finished = sum(arm.steps for arm, _ in refs.values()), 0
    bar = tqdm(total=len(refs), desc=f"{experiment.name} (ray)", unit="run", disable=not progress_bar)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1, timeout=1.0)
            for ref in done:
                try:
                    if ray.get(ref) is not None:  # None: stopped before it finished
                        finished += refs[ref][0].steps
                except Exception as error:  # a run's own error (Ray wraps it): report it, let the others finish
                    failures.append((refs[ref], error))
                bar.update(1)
            in_flight = sum(
                int((read_lease(run_dir(runs_dir, experiment, arm, seed)) or {}).get("num_timesteps", 0))
                for ref in pending
                for arm, seed in [refs[ref]]
            )
            bar.set_postfix_str(f"steps {finished + in_flight}/{total_steps}", refresh=True)
    finally:
        bar.close()
    return failures
