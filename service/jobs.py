"""Long work (frame pairs) on worker threads, with progress a client can poll or follow.

A job has a state (queued, running, done, failed), the stage it is in, a progress fraction
that only grows, and a message when it failed. Jobs live in memory: the lasting record is the
pair row in the store, which a restart marks failed if its job was cut short.
"""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor

from .store import new_id

log = logging.getLogger("omnipolar.service")
KEEP_FINISHED = 1000  # finished jobs remembered for polling


class Job:
    def __init__(self, kind: str, subject_id: str) -> None:
        self.id = new_id()
        self.kind = kind
        self.subject_id = subject_id
        self.state = "queued"
        self.stage = "queued"
        self.progress = 0.0
        self.error: str | None = None
        self.created_ns = time.time_ns()
        self.finished_ns: int | None = None
        self.version = 0

    def as_dict(self) -> dict:
        return {
            "id": self.id,
            "kind": self.kind,
            "subject_id": self.subject_id,
            "state": self.state,
            "stage": self.stage,
            "progress": self.progress,
            "error": self.error,
            "created_ns": self.created_ns,
            "finished_ns": self.finished_ns,
        }


class Jobs:
    """Runs ``work(report)`` for each job; ``report(stage, progress)`` records its progress."""

    def __init__(self, workers: int) -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="pair")
        self._jobs: dict[str, Job] = {}
        self._cond = threading.Condition()

    def submit(self, kind: str, subject_id: str, work, on_error) -> Job:
        job = Job(kind, subject_id)
        with self._cond:
            self._jobs[job.id] = job
            self._forget_old()
        self._pool.submit(self._run, job, work, on_error)
        return job

    def get(self, job_id: str) -> dict | None:
        with self._cond:
            job = self._jobs.get(job_id)
            return None if job is None else job.as_dict()

    def wait_change(self, job_id: str, version: int, timeout_s: float) -> tuple[int, dict | None]:
        """(version, job) once the job changed past ``version`` or after ``timeout_s``."""
        with self._cond:
            job = self._jobs.get(job_id)
            if job is None:
                return version, None
            self._cond.wait_for(lambda: job.version > version, timeout_s)
            return job.version, job.as_dict()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def _update(self, job: Job, **fields) -> None:
        with self._cond:
            for name, value in fields.items():
                setattr(job, name, value)
            job.version += 1
            self._cond.notify_all()

    def _run(self, job: Job, work, on_error) -> None:
        def report(stage: str, progress: float) -> None:
            self._update(
                job, state="running", stage=stage, progress=max(job.progress, min(1.0, progress))
            )

        report("starting", 0.0)
        try:
            work(report)
        except Exception as error:
            message = str(error) or type(error).__name__
            if not isinstance(error, ValueError):
                log.exception("job %s failed", job.id)
                message = f"{type(error).__name__}: {message}"
            try:
                on_error(message)
            finally:
                self._update(
                    job, state="failed", stage="failed", error=message, finished_ns=time.time_ns()
                )
            return
        self._update(job, state="done", stage="done", progress=1.0, finished_ns=time.time_ns())

    def _forget_old(self) -> None:
        finished = [j for j in self._jobs.values() if j.finished_ns is not None]
        for job in sorted(finished, key=lambda j: j.finished_ns)[: -KEEP_FINISHED or None]:
            if len(self._jobs) <= KEEP_FINISHED:
                break
            del self._jobs[job.id]
