"""A run folder's lease: at most one worker trains a run, on one host or across the nodes of a cluster.

A worker takes the lease of ``runs/<experiment>/<arm>/seed<k>/`` before it trains and holds it while it trains:
``lease.json`` names the holder (a fresh token per attempt, the driver, host and pid) and the time of its last
heartbeat, which a thread renews every ``heartbeat`` seconds. Another worker may take the lease only once it has
expired: no heartbeat for ``ttl`` seconds, or a holder on the same host whose process is gone. Every attempt that
takes the lease to train appends to ``lease.log``.

A holder that finds the lease taken from it, or that stalled past ``ttl`` (so that another worker may be taking it
over: its node was cut off from the shared folder, or its heartbeat did not run), has *lost* it: :attr:`Lease.lost`
turns true and the run stops without writing anything more. The lease needs a folder every node sees with POSIX
rename and hard-link semantics (a local disk, NFS, Lustre, CephFS); see docs/scaling.md.
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
import uuid
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from sb3_skilltree.common.checks import check_number

LEASE = "lease.json"
LEASE_LOG = "lease.log"
#: Seconds without a heartbeat after which a lease may be taken over.
DEFAULT_TTL = 60.0
#: Seconds between heartbeats.
DEFAULT_HEARTBEAT = 10.0


class LeaseLost(RuntimeError):
    """Another worker took the run's lease: this one stopped without writing.

    :param folder: the run folder
    :param holder: the record of the lease now
    """

    def __init__(self, folder: str | Path, holder: dict[str, Any] | None) -> None:
        self.folder, self.holder = Path(folder), holder
        who = "nobody" if holder is None else f"{holder.get('host')} pid {holder.get('pid')} (driver {holder.get('driver')})"
        super().__init__(f"lost the lease of {self.folder} to {who}: stopped without writing")

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across processes and Ray tasks
        return type(self), (self.folder, self.holder)


def check_lease_times(ttl: float, heartbeat: float) -> None:
    """A lease's ``ttl`` is a positive number of seconds and its ``heartbeat`` positive and below it.

    :param ttl: seconds without a heartbeat after which a lease may be taken over
    :param heartbeat: seconds between heartbeats
    :raises TypeError: not numbers
    :raises ValueError: out of range
    """
    check_number("lease_ttl", ttl, 0.0, low_open=True)
    check_number("heartbeat", heartbeat, 0.0, ttl, low_open=True, high_open=True)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def read_lease(folder: str | Path) -> dict[str, Any] | None:
    """The lease record of a run folder, None when there is none (or it cannot be read).

    :param folder: the run folder
    """
    try:
        record = json.loads((Path(folder) / LEASE).read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and "token" in record else None


def lease_expired(record: dict[str, Any] | None, now: float | None = None) -> bool:
    """Whether a lease may be taken: none, no heartbeat for its ``ttl``, or its holder's process on this host is gone.

    :param record: from :func:`read_lease`
    :param now: the time (default: now)
    """
    if record is None:
        return True
    now = time.time() if now is None else now
    if now - float(record.get("heartbeat", 0.0)) > float(record.get("ttl", DEFAULT_TTL)):
        return True
    return record.get("host") == socket.gethostname() and not _pid_alive(int(record.get("pid", -1)))


class Lease:
    """The lease of one run folder for one attempt at the run.

    :param folder: the run folder
    :param driver: the driver's id (written in the record, to tell who holds a run)
    :param ttl: seconds without a heartbeat after which others may take the lease, > ``heartbeat``
    :param heartbeat: seconds between heartbeats, > 0
    :param stop_file: a file whose existence asks the run to checkpoint and stop (looked for every second)
    :param node: where the holder runs, for the record (a Ray node id)
    """

    def __init__(
        self,
        folder: str | Path,
        driver: str,
        ttl: float = DEFAULT_TTL,
        heartbeat: float = DEFAULT_HEARTBEAT,
        stop_file: str | Path | None = None,
        node: str | None = None,
    ) -> None:
        check_lease_times(ttl, heartbeat)
        self.folder, self.driver, self.ttl, self.heartbeat = Path(folder), driver, float(ttl), float(heartbeat)
        self.token, self.node = uuid.uuid4().hex, node
        self.num_timesteps = 0  # reported with each heartbeat (the driver's progress bar reads it)
        self.stop_file = None if stop_file is None else Path(stop_file)
        self._lost = threading.Event()
        self._stop = threading.Event()
        self._stop_requested = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_beat = 0.0
        self._previous: str | None = None

    @property
    def stop_requested(self) -> bool:
        """True once the stop file exists: the run should checkpoint and stop."""
        return self._stop_requested.is_set()

    @property
    def lost(self) -> bool:
        """True once another worker holds the lease (or none could be renewed for ``ttl`` seconds)."""
        return self._lost.is_set()

    def _record(self, now: float) -> dict[str, Any]:
        return {
            "token": self.token,
            "driver": self.driver,
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "node": self.node,
            "heartbeat": now,
            "ttl": self.ttl,
            "num_timesteps": int(self.num_timesteps),
        }

    def _write_temporary(self, now: float) -> Path:
        temporary = self.folder / f"{LEASE}.{self.token}.tmp"
        temporary.write_text(json.dumps(self._record(now)))
        return temporary

    def acquire(self) -> bool:
        """Take the lease if it is free or expired.

        :return: True if this attempt holds it now, False if another live worker does
        """
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / LEASE
        now = time.time()
        record = read_lease(self.folder)
        if not lease_expired(record, now):
            return False
        temporary = self._write_temporary(now)
        try:
            if record is None and not path.exists():
                try:
                    os.link(temporary, path)  # atomic create: fails if another worker created it first
                except FileExistsError:
                    return False
            else:
                os.replace(temporary, path)  # take over an expired lease
        finally:
            temporary.unlink(missing_ok=True)
        if (read_lease(self.folder) or {}).get("token") != self.token:  # another taker renamed after us
            return False
        self._last_beat, self._previous = now, (record or {}).get("token")
        self._thread = threading.Thread(target=self._beat, name=f"lease {self.folder}", daemon=True)
        self._thread.start()
        return True

    def log_taken(self) -> None:
        """Append this attempt's taking of the lease to ``lease.log`` (with the token it took over, if any)."""
        with open(self.folder / LEASE_LOG, "a") as log:
            log.write(json.dumps({**self._record(time.time()), "event": "acquired", "previous": self._previous}) + "\n")

    def _beat(self) -> None:
        next_beat = time.monotonic() + self.heartbeat
        while not self._stop.wait(min(1.0, self.heartbeat)):
            if self.stop_file is not None and self.stop_file.exists():
                self._stop_requested.set()
            if time.monotonic() >= next_beat:
                self.renew()
                next_beat = time.monotonic() + self.heartbeat

    def renew(self) -> None:
        """One heartbeat: the lease is renewed if still ours, else marked lost.

        A holder whose last heartbeat is older than ``ttl`` (it stalled) marks the lease lost without writing, even if
        the record still names it: from then on another worker may take the lease, and a renewal written between its
        read of the record and its own replace would overwrite that takeover.
        """
        now = time.time()
        if now - self._last_beat > self.ttl:
            self._lost.set()
            self._stop.set()
            return
        try:
            record = read_lease(self.folder)
            if record is None or record.get("token") != self.token:
                self._lost.set()
                self._stop.set()
                return
            os.replace(self._write_temporary(now), self.folder / LEASE)
            self._last_beat = now
        except OSError:  # the shared folder is unreachable: others may take over after ttl (the next beats see it)
            pass

    def check(self) -> None:
        """Raise :class:`LeaseLost` if the lease was lost (call it before every write)."""
        if self._lost.is_set():
            raise LeaseLost(self.folder, read_lease(self.folder))

    def release(self) -> None:
        """Stop the heartbeat and remove the lease if it is still ours."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if not self._lost.is_set() and (read_lease(self.folder) or {}).get("token") == self.token:
            (self.folder / LEASE).unlink(missing_ok=True)


class LeaseCallback(BaseCallback):
    """Reports the step with each heartbeat, and ends training at once (:class:`LeaseLost`) when the lease is lost.

    Put it first among a run's callbacks, so a lost lease stops the run before anything else writes.

    :param lease: the run's lease
    """

    def __init__(self, lease: Lease) -> None:
        super().__init__()
        self.lease = lease

    def _on_step(self) -> bool:
        self.lease.num_timesteps = self.num_timesteps
        self.lease.check()
        return True
