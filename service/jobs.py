"""Long work (frame pairs) on worker threads, from a queue that survives the process.

A job is a row of the store (``Store.create_pair`` makes it with its pair): its state (queued,
computing, done, failed), the stage it is in, a progress fraction that only grows within an
attempt, its attempts and the message when it failed. Workers take queued jobs in order;
``Store.claim_job`` makes an attempt exclusive and only that attempt may write the result, so
a pair is never computed into two results. A job that was computing when the service died is
queued again when the store opens (``Store.recover``) and ``start`` queues it to the workers:
it is recomputed from its stored request and frames. What lives in memory is what a restart
does not need: the stage and progress of the attempts running now, and the version counter
that wakes the clients that follow a job (polling or server-sent events).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

log = logging.getLogger("omnipolar.service")
HOLD_POLL_S = 0.05  # test only: how often a held job looks for its release file

Report = Callable[[str, float], None]


class _Stopping(Exception):
    """The service is stopping: leave the job to the next start."""


class Jobs:
    """Runs ``compute(job, report) -> result`` for each job on ``workers`` threads;
    ``report(stage, progress)`` records its progress.

    ``hold_until`` (test only): every attempt, once computing, waits until that file exists,
    so that a test can kill the service while a job is computing."""

    def __init__(self, workers: int, hold_until: Path | None = None) -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="pair")
        self._hold_until = hold_until
        self._store = None
        self._compute = None
        self._versions: dict[str, int] = {}
        self._live: dict[str, tuple[str, float]] = {}  # computing job -> (stage, progress)
        self._cond = threading.Condition()
        self._stopping = threading.Event()

    def start(self, store, compute: Callable[[dict, Report], dict]) -> int:
        """Serve ``store``'s jobs with ``compute``; queues the jobs left queued (by a restart,
        or by an earlier stop). Returns how many."""
        self._store = store
        self._compute = compute
        waiting = store.queued_jobs()
        for job_id in waiting:
            self.submit(job_id)
        return len(waiting)

    def submit(self, job_id: str) -> None:
        """Queue a job already recorded in the store (queued)."""
        self._pool.submit(self._run, job_id)

    def get(self, job_id: str) -> dict | None:
        """The job's row, with the stage and progress of its running attempt."""
        job = self._store.get_job(job_id)
        with self._cond:
            live = self._live.get(job_id)
        if job is not None and live is not None and job["state"] == "computing":
            job["stage"], job["progress"] = live
        return job

    def wait_change(self, job_id: str, version: int, timeout_s: float) -> tuple[int, dict | None]:
        """(version, job) once the job changed past ``version`` or after ``timeout_s``; a
        ``version`` below 0 answers at once."""
        with self._cond:
            self._cond.wait_for(lambda: self._versions.get(job_id, 0) > version, timeout_s)
            seen = self._versions.get(job_id, 0)
        return seen, self.get(job_id)

    def close(self) -> None:
        """Finish the job computing now; the queued ones stay queued in the store."""
        self._stopping.set()
        self._pool.shutdown(wait=True, cancel_futures=True)

    def _changed(self, job_id: str, live: tuple[str, float] | None = None) -> None:
        with self._cond:
            if live is None:
                self._live.pop(job_id, None)
            else:
                self._live[job_id] = live
            self._versions[job_id] = self._versions.get(job_id, 0) + 1
            self._cond.notify_all()

    def _hold(self) -> None:
        while not self._hold_until.exists():
            if self._stopping.wait(HOLD_POLL_S):
                raise _Stopping

    def _run(self, job_id: str) -> None:
        if self._stopping.is_set():
            return
        job = self._store.claim_job(job_id)
        if job is None:  # done, failed or taken already
            return
        attempt = job["attempts"]
        latest = ["computing", 0.0]
        self._changed(job_id, tuple(latest))

        def report(stage: str, progress: float) -> None:
            latest[:] = [stage, max(latest[1], min(1.0, float(progress)))]  # never goes back
            self._changed(job_id, tuple(latest))

        try:
            if self._hold_until is not None:
                self._hold()
            result = self._compute(job, report)
            self._store.finish_job(job_id, attempt, result)
        except _Stopping:
            return  # still computing in the store: the next start queues it again
        except Exception as error:
            message = str(error) or type(error).__name__
            if not isinstance(error, ValueError):
                log.exception("job %s failed", job_id)
                message = f"{type(error).__name__}: {message}"
            self._store.fail_job(job_id, attempt, message)
        finally:
            self._changed(job_id)
