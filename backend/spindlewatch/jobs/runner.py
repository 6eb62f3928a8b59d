"""The job runner: submits job rows to Dask, retries with backoff, recovers at start-up.

``SPINDLEWATCH_DASK_SCHEDULER`` unset -> an in-process ``LocalCluster`` (threads by default;
``SPINDLEWATCH_DASK_PROCESSES=true`` for worker processes with a nanny that restarts a killed
worker); set -> ``Client(address)`` of a remote scheduler whose workers see the same database and
blob store. The job rows are the durable record, Dask only executes: at start-up every unfinished
job whose dependency is done is submitted again (jobs of a crashed service complete), a task
returning ``retry`` is resubmitted after ``backoff * 2**(attempts-1)`` seconds, and the dependents
of an identification job are submitted when it finishes.
"""

from __future__ import annotations

import heapq
import logging
import os
import queue
import threading
import time
import uuid
from typing import Any

from spindlewatch.jobs.tasks import execute_job
from spindlewatch.settings import Settings
from spindlewatch.store import repos
from spindlewatch.store.db import Database, background_durability
from spindlewatch.store.models import Job

log = logging.getLogger("spindlewatch.jobs")
BACKGROUND_NICE = 10  # niceness of local worker processes and the stream cutting process


def lower_priority(nice: int) -> None:
    """Set the niceness of EVERY thread of this process to ``nice`` (Linux applies nice per
    thread, so ``os.nice`` alone would leave the other threads at the API's priority)."""
    tids = [int(t) for t in os.listdir("/proc/self/task")] if os.path.isdir("/proc/self/task") \
        else [0]
    for tid in tids:
        try:
            os.setpriority(os.PRIO_PROCESS, tid, nice)
        except OSError:  # a thread that ended meanwhile, or not permitted: run at normal priority
            continue


def run_job(job_id: int, db_url: str, blob_root: str, nice: int = 0) -> str:
    """``tasks.execute_job`` in a Dask worker; ``nice`` > 0 first lowers that worker process's
    CPU priority and its SQLite commits to ``synchronous=NORMAL`` (``store.db.
    background_durability``; local worker processes only, never the API's own process)."""
    if nice > 0:  # a local worker process: background CPU and background durability
        lower_priority(nice)
        background_durability()
    return execute_job(job_id, db_url, blob_root)


class JobRunner:
    """Owns the Dask client and a supervisor thread; thread-safe ``submit(job_id)``."""

    def __init__(self, settings: Settings, db: Database) -> None:
        self.settings = settings
        self.db = db
        self.cluster: Any = None
        self.client: Any = None
        self._done: queue.Queue[tuple[int, Any]] = queue.Queue()
        self._delayed: list[tuple[float, int]] = []
        self._lock = threading.Lock()
        self._inflight: dict[int, Any] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._nice = 0

    # --- life cycle ---------------------------------------------------------------------------
    def start(self) -> None:
        """Connect to (or start) Dask, start the supervisor, resubmit unfinished jobs."""
        from distributed import Client, LocalCluster

        if self.settings.dask_scheduler:
            self.client = Client(self.settings.dask_scheduler, timeout="20s")  # type: ignore[no-untyped-call]
        else:
            procs = self.settings.dask_processes
            net: dict[str, Any] = {"host": "127.0.0.1", "scheduler_port": 0} if procs else {}
            self.cluster = LocalCluster(  # type: ignore[no-untyped-call]
                n_workers=self.settings.dask_workers, threads_per_worker=2 if not procs else 1,
                processes=procs, dashboard_address=None, silence_logs=logging.ERROR, **net)
            self.client = Client(self.cluster)  # type: ignore[no-untyped-call]
            # local worker processes share the CPUs with the API: below its priority, so the
            # stream acknowledgements never queue behind segment jobs (threads: the GIL decides)
            self._nice = BACKGROUND_NICE if procs else 0
        self._thread = threading.Thread(target=self._supervise, name="sw-jobs", daemon=True)
        self._thread.start()
        self.recover()

    def close(self) -> None:
        """Stop the supervisor and Dask (jobs in flight stay queued/running: recovered later)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self._lock:
            client, cluster = self.client, self.cluster
            self.client = self.cluster = None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

    def recover(self) -> int:
        """Submit every unfinished job that may run now; returns how many."""
        with self.db.session() as s:
            jobs = repos.unfinished_jobs(s)
            ready = [j.id for j in jobs if j.depends_on is None
                     or (s.get(Job, j.depends_on) is not None
                         and s.get_one(Job, j.depends_on).status == "done")]
            failed_deps = [j for j in jobs if j.depends_on is not None
                           and s.get(Job, j.depends_on) is not None
                           and s.get_one(Job, j.depends_on).status == "failed"]
            for fj in failed_deps:
                repos.mark_finished(fj, "failed",
                                    error=f"the identification job {fj.depends_on} it waits for "
                                          "failed; upload a new identification trace")
        for jid in ready:
            self.submit(jid)
        return len(ready)

    # --- submission ---------------------------------------------------------------------------
    def submit(self, job_id: int) -> None:
        """Hand ``job_id`` to Dask now (no-op if it is already in flight, or if the runner is not
        started: the job row stays queued and is submitted by :meth:`recover` at start)."""
        with self._lock:
            if job_id in self._inflight or self.client is None:
                return
            fut = self.client.submit(run_job, job_id, self.db.url,
                                     str(self.settings.blob_dir.resolve()), self._nice,
                                     key=f"sw-job-{job_id}-{uuid.uuid4().hex[:8]}", pure=False)
            self._inflight[job_id] = fut
        fut.add_done_callback(lambda f, j=job_id: self._done.put((j, f)))

    def in_flight(self) -> int:
        with self._lock:
            return len(self._inflight)

    def wait_idle(self, timeout: float = 60.0) -> bool:
        """Block until no job is queued or running (tests, the demo); False on timeout."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.db.session() as s:
                busy = len(repos.unfinished_jobs(s))
            if busy == 0:
                return True
            time.sleep(0.05)
        return False

    # --- supervisor ---------------------------------------------------------------------------
    def _supervise(self) -> None:
        while not self._stop.is_set():
            try:
                job_id, fut = self._done.get(timeout=0.1)
            except queue.Empty:
                job_id, fut = -1, None
            if fut is not None:
                self._finished(job_id, fut)
            now = time.monotonic()
            while self._delayed and self._delayed[0][0] <= now:
                _, jid = heapq.heappop(self._delayed)
                self._safe_submit(jid)

    def _safe_submit(self, job_id: int) -> None:
        try:
            self.submit(job_id)
        except Exception:
            log.exception("could not submit job %s; it stays queued for the next start", job_id)

    def _finished(self, job_id: int, fut: Any) -> None:
        with self._lock:
            self._inflight.pop(job_id, None)
        if fut.status == "cancelled":
            return
        try:
            outcome = fut.result()
        except Exception as e:  # e.g. KilledWorker after repeated worker deaths
            outcome = self._record_error(job_id, f"{type(e).__name__}: {e}")
        if outcome == "retry":
            with self.db.session() as s:
                attempts = s.get_one(Job, job_id).attempts
            delay = self.settings.job_backoff_s * 2 ** max(attempts - 1, 0)
            heapq.heappush(self._delayed, (time.monotonic() + delay, job_id))
        elif outcome == "done":
            with self.db.session() as s:
                deps = [d.id for d in repos.dependents(s, job_id)]
            for d in deps:
                self._safe_submit(d)
        elif outcome == "failed":
            with self.db.session() as s:
                for dj in repos.dependents(s, job_id):
                    repos.mark_finished(dj, "failed", error=f"the identification job {job_id} "
                                        "it waits for failed; upload a new identification trace")

    def _record_error(self, job_id: int, text: str) -> str:
        with self.db.session() as s:
            job = s.get(Job, job_id)
            if job is None or job.status == "done":
                return "skipped"
            job.error = text
            if job.attempts >= job.max_attempts:
                repos.mark_finished(job, "failed", error=text)
                return "failed"
            job.status = "queued"
            return "retry"
