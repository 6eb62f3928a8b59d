"""Live streams: chunks of v1 rows with a per-stream sequence number, durable before the ack.

One stream (``stream_id`` chosen by the collector) belongs to one machine. ``append`` validates a
chunk (columns fixed by the first chunk, finite values in physical ranges, time strictly
increasing and continuing the previous chunk at the machine's rate) and, in ONE transaction,
stores it and advances ``last_seq``. Only after the commit (SQLite: WAL + synchronous=FULL,
i.e. fsync'ed) is the chunk acknowledged. A chunk with ``seq <= last_seq`` is a duplicate:
acknowledged again, not stored again; a chunk beyond ``last_seq + 1`` is refused with the
sequence to resume from. So a collector that lost its connection reconnects, reads
``last_seq`` from the hello, and resends from there: no loss, no duplicate. Chunks arriving
together (many collectors) share one transaction and one fsync (group commit), each
acknowledged after that commit.

Segments: cut at whole epoch seconds k*S apart (S = SPINDLEWATCH_SEGMENT_S rounded to whole
seconds; :func:`segment_grid`), so 1 s buckets never straddle segments while the start time is
kept exactly. Segment k is cut when a sample at or after its end has arrived (or at ``end``),
off the acknowledgement path, in the cutting process (the chunks are already durable; open
streams are re-cut at start-up); it is stored as a trace with ``WARMUP_SAMPLES(fs)`` leading
samples of the previous segment (the estimator's warm-up, dropped by the pipeline), so its
results do not depend on how the stream was chunked.
"""

from __future__ import annotations

import asyncio
import hashlib
import logging
import math
import multiprocessing as mp
import os
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
from sqlalchemy import CursorResult, Table, bindparam, delete, insert, select, update
from sqlalchemy.orm import Session

from spindlewatch.api.deps import ServiceState
from spindlewatch.api.problems import Problem, field_error
from spindlewatch.machine import MachineDescription
from spindlewatch.store import repos
from spindlewatch.store.models import Job, Machine, StreamChunk, StreamRow, TraceRow, utcnow
from spindlewatch.traces.trace import TIME, TOOL_LENGTH, Trace

MAX_CHUNK_ROWS = 50_000
log = logging.getLogger("spindlewatch.streams")


@dataclass(frozen=True)
class StreamOptions:
    """Per-stream metadata given when the stream is opened (see ``ingest.UploadParams``)."""

    torque_signal: str = "actual"
    position_side: str = "load"
    tool_length_mm: float | None = None
    start_time: float | None = None  # epoch s of stream time 0


@dataclass
class AppendResult:
    """What to tell the collector: ``status`` ack | duplicate | gap | invalid | ended."""

    status: str
    seq: int
    last_seq: int
    errors: list[dict[str, Any]] = field(default_factory=list)
    jobs: list[int] = field(default_factory=list)
    segments: list[int] = field(default_factory=list)

    def message(self) -> dict[str, Any]:
        kind = {"ack": "ack", "duplicate": "ack"}.get(self.status, "error")
        out: dict[str, Any] = {"type": kind, "seq": self.seq, "last_seq": self.last_seq,
                               "status": self.status}
        if self.errors:
            out["errors"] = self.errors
        if self.segments:
            out["segments"] = self.segments
        return out


_STATE_COLS = ("id", "machine_id", "last_seq", "t0_epoch", "first_time_s", "last_time_s",
               "columns", "next_segment", "samples", "ended", "meta")
_UPDATE_COLS = ("last_seq", "t0_epoch", "first_time_s", "last_time_s", "columns", "samples")


@dataclass
class _StreamState:
    """The columns of a ``streams`` row the ack path reads and advances (times in stream s)."""

    id: str
    machine_id: int
    last_seq: int
    t0_epoch: float
    first_time_s: float | None
    last_time_s: float | None
    columns: list[str]
    next_segment: int
    samples: int
    ended: bool
    meta: dict[str, Any]
    changed: bool = False


@dataclass
class _Pending:
    """One chunk waiting for the group commit; ``finish`` wakes its caller (a blocked thread
    through ``done``, or a coroutine through ``notify``, run by the writer thread)."""

    stream_id: str
    seq: int
    columns: list[str]
    rows: Any
    done: threading.Event = field(default_factory=threading.Event)
    notify: Callable[[], object] | None = None
    result: AppendResult | None = None
    due: bool = False
    t_put: float = field(default_factory=time.perf_counter)  # [s] when it reached the writer

    def finish(self) -> None:
        self.done.set()
        if self.notify is not None:
            self.notify()


class StreamService:
    """Stream bookkeeping shared by the WebSocket endpoint and the MQTT bridge (thread-safe)."""

    def __init__(self, state: ServiceState) -> None:
        self.state = state
        self._locks: dict[str, threading.Lock] = {}
        self._guard = threading.Lock()
        self._cuts: queue.Queue[str] = queue.Queue()
        self._writes: queue.Queue[_Pending] = queue.Queue()
        self._machines: dict[int, tuple[Any, MachineDescription]] = {}
        self._pool: ProcessPoolExecutor | None = None
        self._enders: ThreadPoolExecutor | None = None
        # set to a list to record, per chunk: (stream_id, seq, t_put, t_batch, t_executed,
        # t_committed) [time.perf_counter s]: where the ack time goes (benchmarks/bench_stream)
        self.timings: list[tuple[str, int, float, float, float, float]] | None = None
        # (stream_id, seq, t frame received, t ack sent) by the WebSocket handler
        self.sent: list[tuple[str, int, float, float]] | None = None
        threading.Thread(target=self._cutter, name="sw-stream-cutter", daemon=True).start()
        threading.Thread(target=self._writer, name="sw-stream-writer", daemon=True).start()

    def _lock(self, stream_id: str) -> threading.Lock:
        with self._guard:
            return self._locks.setdefault(stream_id, threading.Lock())

    # --- open ---------------------------------------------------------------------------------
    def open(self, machine_id: int, stream_id: str, opts: StreamOptions) -> dict[str, Any]:
        """Create or resume ``stream_id``; returns the hello (with ``last_seq``)."""
        with self.state.db.session() as s:
            m = s.get(Machine, machine_id)
            if m is None:
                raise Problem(404, "not-found", "machine not found",
                              f"machine {machine_id} does not exist")
            row = s.get(StreamRow, stream_id)
            if row is not None and row.machine_id != machine_id:
                raise Problem(409, "stream-of-other-machine", "Stream belongs to another machine",
                              f"stream {stream_id!r} belongs to machine {row.machine_id}",
                              [field_error("query.stream_id", "used by another machine",
                                           "choose a new stream id")])
            if row is None:
                if repos.current_model(s, machine_id) is None and \
                        repos.pending_identification(s, machine_id) is None:
                    raise Problem(409, "no-drive-model", "No drive model",
                                  f"machine {machine_id} has no drive model to estimate with",
                                  [field_error("path.machine_id", "no model",
                                               "upload an identification trace first")])
                row = StreamRow(id=stream_id, machine_id=machine_id, last_seq=-1,
                                t0_epoch=float(opts.start_time) if opts.start_time
                                is not None else math.nan,  # exact: see segment_grid
                                meta={"torque_signal": opts.torque_signal,
                                      "position_side": opts.position_side,
                                      "tool_length_mm": opts.tool_length_mm})
                s.add(row)
                s.flush()
            return {"type": "hello", "stream_id": stream_id, "machine_id": machine_id,
                    "last_seq": row.last_seq, "ended": row.ended,
                    "segment_s": self.segment_s, "columns": row.columns or None}

    @property
    def segment_s(self) -> int:
        return max(round(self.state.settings.segment_s), 1)

    # --- append -------------------------------------------------------------------------------
    def append(self, stream_id: str, seq: int, columns: list[str], rows: Any) -> AppendResult:
        """Validate and durably store one chunk (module doc); blocks until committed.

        Group commit: a writer thread takes every chunk waiting at that moment (from all
        streams) into ONE transaction and one fsync, then releases the callers, so the commit
        cost is shared when many collectors send at once.
        """
        p = _Pending(stream_id, seq, list(columns), rows)
        self._writes.put(p)
        p.done.wait()
        return self._settled(p)

    async def append_async(self, stream_id: str, seq: int, columns: list[str], rows: Any
                           ) -> AppendResult:
        """:meth:`append` for the event loop: the coroutine waits for the group commit without
        holding a thread. (A blocked thread per chunk in flight ran the 40-thread pool of the
        server dry whenever commits slowed down or streams ended, and every further chunk then
        queued for a thread before it even reached the writer.)"""
        loop = asyncio.get_running_loop()
        woken: asyncio.Future[None] = loop.create_future()

        def wake() -> None:
            if not woken.done():
                woken.set_result(None)

        p = _Pending(stream_id, seq, list(columns), rows,
                     notify=lambda: loop.call_soon_threadsafe(wake))
        self._writes.put(p)
        await woken
        return self._settled(p)

    def _settled(self, p: _Pending) -> AppendResult:
        assert p.result is not None
        if p.due:  # cut off the acknowledgement path: the chunks are durable, the cut can wait
            self._cuts.put(p.stream_id)
        return p.result

    def _writer(self) -> None:
        while True:
            batch = [self._writes.get()]
            while len(batch) < 512:
                try:
                    batch.append(self._writes.get_nowait())
                except queue.Empty:
                    break
            t_batch = t_exec = time.perf_counter()
            try:
                with self.state.db.session() as s:
                    self._write_batch(s, batch)
                    t_exec = time.perf_counter()  # statements done (incl. write-lock wait)
            except Exception:  # nothing of the batch is stored: the collectors resend
                log.exception("stream write of %d chunks failed", len(batch))
                for p in batch:
                    p.result = AppendResult("unavailable", p.seq, -1, [field_error(
                        "seq", "the chunk could not be stored", "resend it")])
                    p.due = False
            t_commit = time.perf_counter()
            if self.timings is not None:
                self.timings.extend((p.stream_id, p.seq, p.t_put, t_batch, t_exec, t_commit)
                                    for p in batch)
            for p in batch:
                p.finish()

    def _write_batch(self, s: Session, batch: list[_Pending]) -> None:
        """The chunks of one group commit: one SELECT of their streams (PostgreSQL: locked FOR
        UPDATE), one multi-row INSERT of the valid chunks, one executemany UPDATE of the streams
        that advanced (Core statements: no ORM unit of work per chunk on the ack path)."""
        st_t = cast(Table, StreamRow.__table__)
        ch_t = cast(Table, StreamChunk.__table__)
        ids = sorted({p.stream_id for p in batch})
        q = select(*(st_t.c[c] for c in _STATE_COLS)).where(st_t.c.id.in_(ids)) \
            .with_for_update()
        states = {r.id: _StreamState(**r._mapping) for r in s.execute(q)}
        machines: dict[int, MachineDescription] = {}
        chunks: list[dict[str, Any]] = []
        for p in batch:
            st = states.get(p.stream_id)
            if st is None:
                p.result = AppendResult("invalid", p.seq, -1, [field_error(
                    "query.stream_id", f"stream {p.stream_id!r} was never opened",
                    "connect to the stream endpoint to open it")])
                continue
            if st.machine_id not in machines:
                machines[st.machine_id] = self._machine(s, st.machine_id)
            p.result, p.due, chunk = self._append_one(st, machines[st.machine_id], p)
            if chunk is not None:
                chunks.append(chunk)
        if chunks:
            s.execute(insert(ch_t), chunks)
        ups = [{"b_id": st.id, **{f"b_{c}": getattr(st, c) for c in _UPDATE_COLS}}
               for st in states.values() if st.changed]
        if ups:
            s.execute(update(st_t).where(st_t.c.id == bindparam("b_id")).values(
                {c: bindparam(f"b_{c}", type_=st_t.c[c].type) for c in _UPDATE_COLS}), ups)

    def _append_one(self, st: _StreamState, machine: MachineDescription, p: _Pending
                    ) -> tuple[AppendResult, bool, dict[str, Any] | None]:
        """Check one chunk against its stream's state (advanced in place when accepted):
        the result, whether a segment became due, and the chunk row to insert."""
        seq = p.seq
        if st.ended:
            return AppendResult("ended", seq, st.last_seq, [field_error(
                "stream_id", "the stream has ended", "open a new stream id")]), False, None
        if seq <= st.last_seq:
            return AppendResult("duplicate", seq, st.last_seq), False, None
        if seq != st.last_seq + 1:
            return AppendResult("gap", seq, st.last_seq, [field_error(
                "seq", f"expected {st.last_seq + 1}, got {seq}",
                f"resend from seq {st.last_seq + 1}")]), False, None
        data, errors = self._parse(st, machine, p.columns, p.rows)
        if errors:
            return AppendResult("invalid", seq, st.last_seq, errors), False, None
        assert data is not None
        t = data[:, 0]
        if not st.columns:
            st.columns = list(p.columns)
            st.first_time_s = float(t[0])
            if math.isnan(st.t0_epoch):  # the first sample is now (exact, see segment_grid)
                st.t0_epoch = utcnow().timestamp() - float(t[0])
        chunk = {"stream_id": p.stream_id, "seq": seq, "t_first": float(t[0]),
                 "t_last": float(t[-1]), "n": int(t.shape[0]),
                 "payload": np.ascontiguousarray(data, dtype=np.float64).tobytes()}
        st.last_seq = seq
        st.last_time_s = float(t[-1])
        st.samples += int(t.shape[0])
        st.changed = True
        frac, origin = segment_grid(st.t0_epoch, st.first_time_s or 0.0)
        due = st.last_time_s + frac >= origin + (st.next_segment + 1) * self.segment_s
        return AppendResult("ack", seq, seq), due, chunk

    def _machine(self, s: Session, machine_id: int) -> MachineDescription:
        """The machine's description, parsed once per version (``updated_at``)."""
        key = (machine_id, s.scalar(select(Machine.updated_at).where(Machine.id == machine_id)))
        cached = self._machines.get(machine_id)
        if cached is None or cached[0] != key:
            cached = (key, MachineDescription.from_dict(s.get_one(Machine, machine_id)
                                                        .description))
            self._machines[machine_id] = cached
        return cached[1]

    def cut(self, stream_id: str) -> list[int]:
        """Cut the completed segments of ``stream_id`` now; returns their indices."""
        segs, _ = self._run_cut(stream_id, final=False)
        return segs

    def _run_cut(self, stream_id: str, *, final: bool) -> tuple[list[int], AppendResult | None]:
        """Cut in the cutting process (:func:`cut_stream`), then submit the jobs that may run."""
        with self._lock(stream_id):
            out = self._cut_pool().submit(
                cut_stream, self.state.db.url, str(self.state.blobs.root), stream_id,
                self.segment_s, self.state.settings.job_max_attempts, final).result()
        if out.get("missing"):
            raise Problem(404, "not-found", "stream not found",
                          f"stream {stream_id!r} was never opened")
        for j, w in zip(out["jobs"], out["waits"], strict=True):
            if w is None:
                self.state.runner.submit(j)
        if not final:
            return out["segments"], None
        return out["segments"], AppendResult(
            "ended", -1, out["last_seq"], segments=out["segments"],
            jobs=[j for j, w in zip(out["jobs"], out["waits"], strict=True) if w is None])

    def _cut_pool(self) -> ProcessPoolExecutor:
        """The cutting process (started on first use; spawn: no inherited threads or locks)."""
        with self._guard:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"),
                                                 initializer=_background_process)
            return self._pool

    def close(self) -> None:
        """Stop the cutting process (queued cuts of open streams are redone by ``recover``)."""
        with self._guard:
            pool, self._pool = self._pool, None
            enders, self._enders = self._enders, None
        if enders is not None:
            enders.shutdown(wait=True, cancel_futures=True)
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    def flush(self) -> None:
        """Block until every queued segment cut is done (tests, shutdown)."""
        self._cuts.join()

    def _cutter(self) -> None:
        while True:
            batch = [self._cuts.get()]
            while True:  # every stream due at this moment, each cut once
                try:
                    batch.append(self._cuts.get_nowait())
                except queue.Empty:
                    break
            for sid in dict.fromkeys(batch):
                try:
                    self.cut(sid)
                except Exception:  # logged; the stream's chunks stay, the next chunk retries
                    log.exception("cutting segments of stream %s failed", sid)
            for _ in batch:
                self._cuts.task_done()

    def recover(self) -> None:
        """Queue a cut for every open stream (segments completed before a restart)."""
        with self.state.db.session() as s:
            for sid in s.scalars(select(StreamRow.id).where(StreamRow.ended.is_(False))):
                self._cuts.put(sid)

    def end(self, stream_id: str) -> AppendResult:
        """Cut the last, partial segment and close the stream."""
        _, result = self._run_cut(stream_id, final=True)
        assert result is not None
        return result

    async def end_async(self, stream_id: str) -> AppendResult:
        """:meth:`end` on a few threads of its own: many streams ending at once (each waits for
        its cut in the cutting process) never take the server's shared thread pool."""
        with self._guard:
            if self._enders is None:
                self._enders = ThreadPoolExecutor(4, thread_name_prefix="sw-stream-end")
            pool = self._enders
        return await asyncio.get_running_loop().run_in_executor(pool, self.end, stream_id)

    # --- validation ---------------------------------------------------------------------------
    def _parse(self, row: _StreamState, machine: MachineDescription, columns: list[str],
               rows: Any) -> tuple[np.ndarray | None, list[dict[str, Any]]]:
        from spindlewatch.traces.validate import validate_columns, value_problems

        errs: list[dict[str, Any]] = []
        if row.columns and list(columns) != list(row.columns):
            return None, [field_error("columns", "differ from the stream's first chunk",
                                      f"send the columns {row.columns} in that order")]
        if not columns or columns[0] != TIME:
            return None, [field_error("columns", "the first column must be time_s",
                                      "put time_s first")]
        cp = [q for q in validate_columns(list(columns)) if q.severity == "error"]
        if cp:
            return None, [field_error(f"columns.{q.column or ''}", q.message, q.hint)
                          for q in cp]
        try:
            data = np.asarray(rows, dtype=np.float64)
        except (TypeError, ValueError):
            return None, [field_error("rows", "not a rectangular table of numbers",
                                      "send rows as a list of lists of numbers")]
        if data.ndim != 2 or data.shape[1] != len(columns) or not 1 <= data.shape[0] \
                <= MAX_CHUNK_ROWS:
            return None, [field_error("rows", f"shape {data.shape} does not match "
                                      f"{len(columns)} columns (1..{MAX_CHUNK_ROWS} rows)",
                                      "send one list per row with one value per column")]
        axes = {c.split("_", 1)[0] for c in columns if c.endswith("_torque_nm")}
        missing = sorted(set(machine.axes) - axes)
        if missing or axes - set(machine.axes):
            errs.append(field_error("columns", f"stream axes {sorted(axes)} differ from the "
                                    f"machine's {sorted(machine.axes)}",
                                    "send the torque/position/setpoint columns of every "
                                    "machine axis and no others"))
        if TOOL_LENGTH not in columns and row.meta.get("tool_length_mm") is None:
            errs.append(field_error("query.tool_length_mm", "missing",
                                    "give tool_length_mm when opening the stream or send a "
                                    "tool_length_mm column"))
        cols = {c: data[:, i] for i, c in enumerate(columns)}
        for q in value_problems(cols):
            if q.severity == "error" and q.code != "too_few_rows":
                where = "rows" + (f"[{q.row - 1}]" if q.row is not None else "")
                errs.append(field_error(f"{where}.{q.column or ''}", q.message, q.hint))
        if row.last_time_s is not None:
            dt = float(data[0, 0]) - row.last_time_s
            if not abs(dt * machine.sample_rate_hz - 1.0) <= 0.5:
                errs.append(field_error(
                    "rows[0].time_s", f"time {data[0, 0]!r} s does not continue the stream "
                    f"(last {row.last_time_s!r} s, expected one step of "
                    f"{1.0 / machine.sample_rate_hz!r} s)",
                    "send the samples in order without gaps; resend from last_seq + 1"))
        return (None if errs else data), errs


# --- segments (run in the cutting process) -----------------------------------------------------
def segment_overlap(s: Session, machine_id: int, fs: float
                    ) -> tuple[int | None, int | None, int, int]:
    """``(version, waits, warm-up, look-ahead)`` of the segments cut now for ``machine_id``.

    The model rule of uploads (``repos.model_for_new_process``): the job is pinned to the newest
    drive-model ``version`` even while an identification is pending; only a machine without any
    model has its jobs wait for the pending identification (job id ``waits``). The overlap
    [samples] is what THAT model's estimate needs (``drive.estimate.model_warmup_samples``, 20 s
    for the example machine instead of the 60 s bound: 2-3x less work per 10 s segment;
    ``model_lookahead_samples``: the future samples it reads); for a model still to come, the
    bounds for any model, ``WARMUP_SAMPLES(fs)`` and ``LOOKAHEAD_SAMPLES(fs)``."""
    from spindlewatch.drive.estimate import (
        LOOKAHEAD_SAMPLES,
        WARMUP_SAMPLES,
        model_lookahead_samples,
        model_warmup_samples,
    )
    from spindlewatch.drive.model import DriveModel

    version, waits = repos.model_for_new_process(s, machine_id)
    row = repos.model_version(s, machine_id, version) if version is not None else None
    if row is None:
        return None, waits.id if waits is not None else None, WARMUP_SAMPLES(fs), \
            LOOKAHEAD_SAMPLES(fs)
    model = DriveModel.from_json(row.model_json)
    return version, None, model_warmup_samples(model, fs), model_lookahead_samples(model)


def segment_grid(t0_epoch: float, first_time_s: float) -> tuple[float, int]:
    """The segment grid of a stream: ``(frac, origin)`` in shifted stream time u = time_s + frac.

    frac = t0_epoch - floor(t0_epoch) [s] (t0_epoch: epoch s of stream time 0, kept exactly as
    the collector gave it); the 1 s buckets of a segment are floor(u) + floor(t0_epoch), the
    same float expression as ``repos.write_segment_results``; segment k holds the samples with
    origin + k*S <= u < origin + (k+1)*S, origin = floor(first_time_s + frac). Its bounds are
    whole epoch seconds, so no 1 s bucket straddles two segments whatever the fraction of the
    start time (before, the start time was rounded to a whole second to get that, which moved
    every sample of the stream by up to 0.5 s against the wall clock).
    """
    frac = t0_epoch - math.floor(t0_epoch)
    return frac, math.floor(first_time_s + frac)


def _background_process() -> None:
    """Initializer of the cutting process: CPU priority below the server's, whose threads
    acknowledge chunks (``jobs.runner.BACKGROUND_NICE``), commits without fsync."""
    from spindlewatch.jobs.runner import BACKGROUND_NICE, lower_priority
    from spindlewatch.store.db import background_durability

    lower_priority(BACKGROUND_NICE)
    background_durability()  # its commits acknowledge nothing; the chunks are already durable


def cut_stream(db_url: str, blob_root: str, stream_id: str, segment_s: int, max_attempts: int,
               final: bool) -> dict[str, Any]:
    """:func:`_cut_once` until no new drive model came between its read and its write (a
    model's warm-up decides the segments' overlap), at most 5 times."""
    for _ in range(5):
        out = _cut_once(db_url, blob_root, stream_id, segment_s, max_attempts, final)
        if out is not None:
            return out
    raise RuntimeError(f"stream {stream_id!r}: the drive model changed during 5 cuts in a row; "
                       "the chunks are kept, the next chunk or a restart cuts again")


def _cut_once(db_url: str, blob_root: str, stream_id: str, segment_s: int, max_attempts: int,
              final: bool) -> dict[str, Any] | None:
    """Cut every complete segment of ``stream_id`` (and, when ``final``, the rest, then end it)
    into traces + queued jobs; a plain function of primitives, run in the cutting process.

    Three phases so the database write lock (SQLite: one writer, shared with the stream group
    commit that acknowledges chunks) is held only for a few short statements: (1) read the stream
    row and its chunks (no write lock), (2) write the segment Parquet blobs (no database),
    (3) one short transaction: advance ``next_segment`` only if it is still what phase 1 read
    (compare-and-set: a concurrent cutter of the same stream makes this one a no-op), insert the
    trace and job rows, delete the chunks no later segment needs. Returns ``{"segments",
    "jobs", "waits", "last_seq"}`` (``waits[i]``: the identification job that job i waits for),
    or ``{"missing": True}`` for an unknown stream; None (nothing written) when the machine's
    drive model changed between (1) and (3). Each segment carries the warm-up and look-ahead of
    the model its job is pinned to (:func:`segment_overlap`); it is cut once the look-ahead
    samples after its end have arrived, or at the stream's end (the whole trace's own end).
    """
    from spindlewatch.drive.estimate import WARMUP_SAMPLES
    from spindlewatch.jobs.tasks import database
    from spindlewatch.store.blobs import LocalBlobStore
    from spindlewatch.traces.io import write_trace

    db = database(db_url)
    blobs = LocalBlobStore(Path(blob_root))
    out: dict[str, Any] = {"segments": [], "jobs": [], "waits": [], "last_seq": -1}
    # (segment index, rows incl. warm-up and look-ahead, warm-up samples, look-ahead samples)
    plan: list[tuple[int, np.ndarray, int, int]] = []
    with db.session() as s:  # (1) reads only
        row = s.get(StreamRow, stream_id)
        if row is None:
            return {"missing": True}
        out["last_seq"] = row.last_seq
        if row.ended:
            return out
        machine = MachineDescription.from_dict(s.get_one(Machine, row.machine_id).description)
        fs = machine.sample_rate_hz
        keep = WARMUP_SAMPLES(fs)  # chunks kept for the next segment: enough for any model
        pinned, waits, warm, look = segment_overlap(s, row.machine_id, fs)
        first_next = k = row.next_segment
        cols = list(row.columns or [])
        mid, meta, t0_epoch = row.machine_id, dict(row.meta), row.t0_epoch
        b_cut = 0.0  # end of the last segment cut [stream s]
        frac = 0.0
        if row.first_time_s is not None and row.last_time_s is not None:
            frac, origin = segment_grid(t0_epoch, row.first_time_s)
            last_u = row.last_time_s + frac
            while True:
                a = origin + k * segment_s  # [a, b) in shifted time u = time_s + frac
                b = a + segment_s
                if last_u < b and not (final and last_u >= a):
                    break
                lo_t = a - frac - (warm + 2) / fs * 1.01
                chunks = s.scalars(select(StreamChunk).where(
                    StreamChunk.stream_id == stream_id, StreamChunk.t_last >= lo_t,
                    StreamChunk.t_first < b - frac + (look + 1) / fs)
                    .order_by(StreamChunk.seq)).all()
                data = np.concatenate([np.frombuffer(c.payload, dtype=np.float64)
                                       .reshape(c.n, len(cols)) for c in chunks])
                u = data[:, 0] + frac
                i0 = int(np.searchsorted(u, a, side="left"))
                i1 = int(np.searchsorted(u, b, side="left"))
                if not final and data.shape[0] - i1 < look:
                    break  # the estimate at the end reads samples not yet arrived: wait for them
                start = max(i0 - warm, 0)
                stop = min(i1 + look, data.shape[0])  # the stream's end: the trace's own end
                if i1 - i0 >= 2:  # a final remainder of one sample has no rate: not processed
                    plan.append((k, data[start:stop], i0 - start, stop - i1))
                k += 1
                b_cut = b
                if final and last_u < b:
                    break
        if k == first_next and not final:
            return out
    staged: list[tuple[int, np.ndarray, int, Trace, str]] = []
    for seg, data, warmup, ahead in plan:  # (2) blobs, outside any transaction
        cd = {c: data[:, i].copy() for i, c in enumerate(cols)}
        tool = meta.get("tool_length_mm")
        if TOOL_LENGTH not in cd and tool is not None:
            cd[TOOL_LENGTH] = np.full(data.shape[0], float(tool))
        trace = Trace.from_columns(cd, meta={"stream_id": stream_id, "segment": seg,
                                             "lookahead_samples": ahead})
        key = f"streams/{mid}/{stream_id}/{seg:08d}.parquet"
        staging = blobs.staging_dir() / f"{stream_id}-{seg}-{os.getpid()}.parquet"
        write_trace(trace, staging)
        blobs.put_file(key, staging)
        staged.append((seg, data, warmup, trace, key))
    with db.session() as s:  # (3) the short write transaction
        values: dict[str, Any] = {"next_segment": k}
        if final:
            values["ended"] = True
        res: CursorResult[Any] = s.execute(update(StreamRow).where(  # type: ignore[assignment]
            StreamRow.id == stream_id, StreamRow.next_segment == first_next,
            StreamRow.ended.is_(False)).values(**values))
        if res.rowcount != 1:  # another cutter advanced this stream meanwhile: its rows stand
            return out
        version, pending = repos.model_for_new_process(s, mid)
        if (version, pending.id if pending is not None else None) != (pinned, waits):
            s.rollback()  # another model meanwhile: its warm-up may be longer; cut again
            return None
        for seg, data, warmup, trace, key in staged:
            tr = TraceRow(machine_id=mid, kind="process", source="stream", blob_key=key,
                          sha256=hashlib.sha256(data.tobytes()).hexdigest(), n_samples=trace.n,
                          fs_hz=trace.fs, t_start=t0_epoch,
                          duration_s=float(trace.time_s[-1] - trace.time_s[0]),
                          warmup_samples=warmup,
                          tool_length_mm=None if trace.tool_length_mm is None
                          else float(np.median(trace.tool_length_mm)),
                          torque_signal=str(meta.get("torque_signal", "actual")),
                          position_side=str(meta.get("position_side", "load")),
                          model_version=version, stream_id=stream_id, segment_index=seg)
            s.add(tr)
            s.flush()
            job = Job(machine_id=mid, kind="process", trace_id=tr.id, model_version=version,
                      depends_on=waits, max_attempts=max_attempts)
            s.add(job)
            s.flush()
            out["segments"].append(seg)
            out["jobs"].append(job.id)
            out["waits"].append(waits)
        if k > first_next:
            s.execute(delete(StreamChunk).where(
                StreamChunk.stream_id == stream_id,
                StreamChunk.t_last < b_cut - frac - (keep + 2) / fs * 1.01))
    return out
