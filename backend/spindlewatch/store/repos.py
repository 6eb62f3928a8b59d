"""Repositories: the only code that writes or reads the tables (sessions come from ``Database``).

Segment results are written by :func:`write_segment_results` in the caller's transaction: the
rows of that segment (trace) are deleted and re-inserted, so a job that runs twice (a worker
killed after the write but before reporting back, a re-process) replaces instead of adding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np
from sqlalchemy import (
    ColumnElement,
    and_,
    case,
    delete,
    false,
    func,
    literal,
    or_,
    select,
    true,
)
from sqlalchemy.orm import Session

from spindlewatch.pipeline import QUANTITIES, STAT_NAMES, PipelineResult, bucket_aggregates
from spindlewatch.store.aggregates import LEVELS_S, rollup
from spindlewatch.store.models import (
    BearingAgg,
    DamageLedger,
    DriveModelRow,
    Job,
    Machine,
    MaintenanceEvent,
    TraceResult,
    TraceRow,
    utcnow,
)

UNFINISHED = ("queued", "running")


# --- machines -------------------------------------------------------------------------------
def list_machines(s: Session) -> Sequence[Machine]:
    return s.scalars(select(Machine).order_by(Machine.id)).all()


def machine_by_name(s: Session, name: str) -> Machine | None:
    return s.scalars(select(Machine).where(Machine.name == name)).first()


# --- drive models ---------------------------------------------------------------------------
def current_model(s: Session, machine_id: int) -> DriveModelRow | None:
    """The newest drive-model version of the machine, or None."""
    return s.scalars(select(DriveModelRow).where(DriveModelRow.machine_id == machine_id)
                     .order_by(DriveModelRow.version.desc()).limit(1)).first()


def model_version(s: Session, machine_id: int, version: int) -> DriveModelRow | None:
    return s.scalars(select(DriveModelRow).where(DriveModelRow.machine_id == machine_id,
                                                 DriveModelRow.version == version)).first()


def add_model(s: Session, machine_id: int, model_json: str, trace_id: int,
              report: dict[str, Any]) -> DriveModelRow:
    """Append the next model version (1, 2, ...) of the machine."""
    cur = current_model(s, machine_id)
    row = DriveModelRow(machine_id=machine_id, version=(cur.version + 1) if cur else 1,
                        model_json=model_json, trace_id=trace_id, report=report)
    s.add(row)
    s.flush()
    return row


# --- jobs -----------------------------------------------------------------------------------
def unfinished_jobs(s: Session) -> Sequence[Job]:
    return s.scalars(select(Job).where(Job.status.in_(UNFINISHED)).order_by(Job.id)).all()


def dependents(s: Session, job_id: int) -> Sequence[Job]:
    return s.scalars(select(Job).where(Job.depends_on == job_id,
                                       Job.status.in_(UNFINISHED)).order_by(Job.id)).all()


def pending_identification(s: Session, machine_id: int) -> Job | None:
    """The newest unfinished identification job of the machine, if any."""
    return s.scalars(select(Job).where(Job.machine_id == machine_id, Job.kind == "identify",
                                       Job.status.in_(UNFINISHED))
                     .order_by(Job.id.desc()).limit(1)).first()


def model_for_new_process(s: Session, machine_id: int) -> tuple[int | None, Job | None]:
    """The drive model a process trace arriving now is estimated with: ``(version, waits)``.

    The rule (issue 5: "estimated with the model version current at its upload"): the newest
    version at upload is pinned, even while another identification is pending (that one
    yields a newer version for later traces; a re-process applies it to this one). Only when
    the machine has no model yet is the newest pending identification job returned as
    ``waits``: the process job depends on it and is estimated with the version it produces.
    ``(None, None)``: no model and none pending (the caller refuses the trace).
    """
    cur = current_model(s, machine_id)
    if cur is not None:
        return cur.version, None
    return None, pending_identification(s, machine_id)


def mark_finished(job: Job, status: str, *, error: str | None = None,
                  result: dict[str, Any] | None = None) -> None:
    job.status = status
    job.error = error
    job.finished_at = utcnow()
    job.progress = 1.0 if status == "done" else job.progress
    if result is not None:
        job.result = result
    if job.started_at is not None:
        started = job.started_at if job.started_at.tzinfo else job.started_at.replace(
            tzinfo=job.finished_at.tzinfo)
        job.run_seconds = (job.finished_at - started).total_seconds()


# --- results --------------------------------------------------------------------------------
def write_segment_results(s: Session, trace: TraceRow, job: Job, model_version: int,
                          res: PipelineResult, blob_key: str, epoch0: float,
                          fs: float) -> None:
    """Replace every result row of segment ``trace`` with ``res`` (one transaction: the caller's).

    epoch0 : epoch seconds of trace time 0; the 1 s buckets are whole seconds of epoch time
        (floor(epoch0 + time_s)): with a whole-second epoch0 they are the pipeline's own
        buckets, otherwise they are re-aggregated at the epoch's fraction of a second;
    fs : sample rate [Hz] (running time of the segment = samples / fs).
    All rows are built before the first write statement, so the database write lock (SQLite:
    one writer at a time, e.g. the stream group commit) is held only for the statements.
    """
    tid = trace.id
    whole = math.floor(epoch0)
    frac = epoch0 - whole
    b = res.buckets if frac == 0.0 else bucket_aggregates(
        res.time_s + frac, {"fr": res.fr_n, "fa": res.fa_n, "p": res.p_n}, res.revs, res.damage)
    t_start = epoch0 + float(res.time_s[0]) if res.time_s.shape[0] else epoch0
    t_end = epoch0 + float(res.time_s[-1]) if res.time_s.shape[0] else epoch0
    tot = res.damage.sum(axis=0)
    ledger = [DamageLedger(machine_id=trace.machine_id, trace_id=tid, bearing=name,
                           t_start=t_start, t_end=t_end,
                           running_s=res.time_s.shape[0] / fs, revs=res.revs_total,
                           damage=float(tot[i]),
                           p_max_n=float(res.p_n[:, i].max()) if res.p_n.shape[0] else 0.0,
                           model_version=model_version, job_id=job.id)
              for i, name in enumerate(res.bearing_names)]
    bucket_t = b.bucket_s + whole
    rows: list[tuple[Any, ...]] = []
    for lv in LEVELS_S:
        keys, n, stats = rollup(bucket_t, b.n, b.stats, lv)
        nl, kl = n.tolist(), keys.tolist()
        for i, name in enumerate(res.bearing_names):
            const = (trace.machine_id, name, lv)
            cols = [stats[k][:, i].tolist() for k in STAT_NAMES]  # column-wise, then zipped
            rows.extend((*const, k, tid, nn, *v) for k, nn, *v in zip(kl, nl, *cols, strict=True))
    for model in (BearingAgg, DamageLedger, TraceResult):
        s.execute(delete(model).where(model.trace_id == tid))
    s.add(TraceResult(trace_id=tid, machine_id=trace.machine_id, blob_key=blob_key,
                      t_start=t_start, t_end=t_end, model_version=model_version, job_id=job.id))
    s.add_all(ledger)
    if rows:
        insert_agg_rows(s, rows)


AGG_COLUMNS = ("machine_id", "bearing", "level_s", "bucket_t", "trace_id", "n", *STAT_NAMES)


def insert_agg_rows(s: Session, rows: list[tuple[Any, ...]]) -> None:
    """Insert ``bearing_agg`` rows given as tuples in AGG_COLUMNS order, in the session's
    transaction, as ONE driver executemany: a 1 h segment has ~14 600 rows, and the ORM bulk
    path (per-row "insert commands", then per-row parameter dicts) cost ~40 us of CPU per row
    against ~16 us here (measured, thread CPU per 1 h segment: SQLite 0.57 -> 0.23 s,
    PostgreSQL 0.75 -> 0.32 s; the same rows)."""
    conn = s.connection()
    mark = "?" if conn.dialect.paramstyle == "qmark" else "%s"
    sql = (f"INSERT INTO {BearingAgg.__tablename__} ({', '.join(AGG_COLUMNS)}) "
           f"VALUES ({', '.join([mark] * len(AGG_COLUMNS))})")
    conn.exec_driver_sql(sql, rows)


def bearing_names(s: Session, machine_id: int) -> list[str]:
    """Bearings with stored results, in first-seen order."""
    rows = s.execute(select(DamageLedger.bearing, func.min(DamageLedger.id))
                     .where(DamageLedger.machine_id == machine_id)
                     .group_by(DamageLedger.bearing)).all()
    return [r[0] for r in sorted(rows, key=lambda r: r[1])]


def history(s: Session, machine_id: int, bearing: str, level_s: int, t0: float, t1: float,
            quantity: str) -> dict[str, np.ndarray]:
    """Buckets of one bearing at ``level_s`` in [t0, t1): t, n, sum, sumsq, min, max of quantity.

    Rows of several segments in one bucket are combined in SQL (sums add, min/max). Read
    through the driver's cursor straight into a float64 array: SQLAlchemy's per-row Result
    processing was half the CPU of a 10 080-row (7-day, 60 s level) query (48 -> 26 ms).
    """
    if quantity not in (*QUANTITIES, "revs", "damage"):
        raise ValueError(f"unknown quantity {quantity!r}")
    if quantity in ("revs", "damage"):  # a whitelisted column name, never user text
        aggs = f"sum({quantity}), sum({quantity} * {quantity}), min({quantity}), max({quantity})"
    else:
        aggs = (f"sum({quantity}_sum), sum({quantity}_sumsq), min({quantity}_min), "
                f"max({quantity}_max)")
    lo = int(np.floor(t0 / level_s) * level_s)
    sql = (f"SELECT bucket_t, sum(n), {aggs} FROM {BearingAgg.__tablename__} "
           "WHERE machine_id = ? AND bearing = ? AND level_s = ? AND bucket_t >= ? "
           "AND bucket_t < ? GROUP BY bucket_t ORDER BY bucket_t")
    rows = _driver_rows(s, sql, (machine_id, bearing, level_s, lo, t1))
    arr = np.array(rows, dtype=np.float64).reshape(-1, 6)
    return {"t": arr[:, 0], "n": arr[:, 1], "sum": arr[:, 2], "sumsq": arr[:, 3],
            "min": arr[:, 4], "max": arr[:, 5]}


def _driver_rows(s: Session, sql: str, params: tuple[Any, ...]) -> list[tuple[Any, ...]]:
    """Run ``sql`` (``?`` placeholders) on the session's own connection (its transaction)
    through the DBAPI cursor; plain tuples, no SQLAlchemy row or type processing."""
    conn = s.connection()
    if conn.dialect.paramstyle != "qmark":
        sql = sql.replace("?", "%s")
    cur = conn.connection.driver_connection.cursor()  # type: ignore[union-attr]
    try:
        cur.execute(sql, params)
        return list(cur.fetchall())
    finally:
        cur.close()


def replacement_time(s: Session, machine_id: int, bearing: str, before: float | None = None
                     ) -> float | None:
    """Epoch time of the last event that resets ``bearing`` (its own or whole-spindle)."""
    q = (select(func.max(MaintenanceEvent.at))
         .where(MaintenanceEvent.machine_id == machine_id,
                MaintenanceEvent.kind.in_(("bearing_replaced", "spindle_replaced")),
                (MaintenanceEvent.bearing == bearing) | MaintenanceEvent.bearing.is_(None)))
    if before is not None:
        q = q.where(MaintenanceEvent.at <= before)
    v = s.scalar(q)
    return None if v is None else float(v)


def damage_since(s: Session, machine_id: int, bearing: str, since: float | None) -> float:
    """Miner damage of ``bearing`` accumulated from epoch ``since`` on (None: all history).

    Whole segments after ``since`` come from the ledger; a segment straddling ``since`` is summed
    from its 1 s buckets at or after ``since``.
    """
    base = select(func.coalesce(func.sum(DamageLedger.damage), 0.0)).where(
        DamageLedger.machine_id == machine_id, DamageLedger.bearing == bearing)
    if since is None:
        return float(s.scalar(base) or 0.0)
    whole = float(s.scalar(base.where(DamageLedger.t_start >= since)) or 0.0)
    straddle = select(DamageLedger.trace_id).where(
        DamageLedger.machine_id == machine_id, DamageLedger.bearing == bearing,
        DamageLedger.t_start < since, DamageLedger.t_end >= since)
    part = s.scalar(select(func.coalesce(func.sum(BearingAgg.damage), 0.0)).where(
        BearingAgg.machine_id == machine_id, BearingAgg.bearing == bearing,
        BearingAgg.level_s == 1, BearingAgg.bucket_t >= since,
        BearingAgg.trace_id.in_(straddle)))
    return whole + float(part or 0.0)


def ledger(s: Session, machine_id: int, bearing: str) -> Sequence[DamageLedger]:
    return s.scalars(select(DamageLedger).where(DamageLedger.machine_id == machine_id,
                                                DamageLedger.bearing == bearing)
                     .order_by(DamageLedger.t_start, DamageLedger.id)).all()


RESET_KINDS = ("bearing_replaced", "spindle_replaced")


@dataclass(frozen=True)
class BearingTotals:
    """One bearing's damage-ledger totals since its last replacement (what a fleet row needs).

    damage : Miner damage since ``since`` (whole segments starting at/after it plus the 1 s
        buckets at/after it of a segment straddling it) [-]; damage_total : all history [-];
    hours : spindle-running hours since ``since`` (samples / fs) [h]; revs : revolutions since
        ``since``; t_first / t_last : first start / last end [epoch s] of the segments ending
        at/after ``since`` (None if there are none); since : the replacement time or None.
    """

    bearing: str
    damage: float
    damage_total: float
    hours: float
    revs: float
    since: float | None
    t_first: float | None
    t_last: float | None


def bearing_totals(s: Session, machine_ids: Sequence[int]) -> dict[int, list[BearingTotals]]:
    """:class:`BearingTotals` of every bearing of ``machine_ids`` (in first-seen order per
    machine) in at most four statements whatever the number of machines and bearings.

    The same quantities as :func:`replacement_time`, :func:`damage_since` and the per-row
    sums of ``api.services.results.bearing_damage``, grouped in SQL: (1) the last reset event
    per machine and bearing (NULL bearing = the whole spindle); (2) one grouped pass over the
    ledger where "before the reset" is the OR over those events, so since = max(own event,
    spindle event) needs no per-row subquery; (3) the segments straddling a reset and (4)
    their 1 s buckets at/after it (only when some segment straddles one).
    """
    ids = list(machine_ids)
    if not ids:
        return {}
    L = DamageLedger
    events: list[tuple[int, str | None, float]] = [
        (int(m), b, float(at)) for m, b, at in s.execute(
            select(MaintenanceEvent.machine_id, MaintenanceEvent.bearing,
                   func.max(MaintenanceEvent.at))
            .where(MaintenanceEvent.machine_id.in_(ids), MaintenanceEvent.kind.in_(RESET_KINDS))
            .group_by(MaintenanceEvent.machine_id, MaintenanceEvent.bearing))]

    def applies(m: int, b: str | None) -> ColumnElement[bool]:
        return and_(L.machine_id == m, true() if b is None else L.bearing == b)

    before = or_(false(), *[and_(applies(m, b), L.t_start < at) for m, b, at in events])
    ended = or_(false(), *[and_(applies(m, b), L.t_end < at) for m, b, at in events])
    zero = literal(0.0)
    rows = s.execute(
        select(L.machine_id, L.bearing, func.min(L.id), func.sum(L.damage),
               func.sum(case((before, zero), else_=L.damage)),
               func.sum(case((before, zero), else_=L.running_s)),
               func.sum(case((before, zero), else_=L.revs)),
               func.min(case((ended, None), else_=L.t_start)),
               func.max(case((ended, None), else_=L.t_end)))
        .where(L.machine_id.in_(ids)).group_by(L.machine_id, L.bearing)).all()
    since: dict[tuple[int, str | None], float] = {(m, b): at for m, b, at in events}

    def since_of(m: int, b: str) -> float | None:
        v = [x for x in (since.get((m, b)), since.get((m, None))) if x is not None]
        return max(v) if v else None

    extra: dict[tuple[int, str], tuple[float, float, float]] = {}
    if events:
        straddle = s.execute(select(L.machine_id, L.bearing, L.trace_id)
                             .where(L.machine_id.in_(ids), before, ~ended)).all()
        if straddle:
            conds = [and_(BearingAgg.trace_id == t, BearingAgg.bearing == b,
                          BearingAgg.bucket_t >= since_of(int(m), str(b)))
                     for m, b, t in straddle]
            for m, b, n, revs, dmg, fs in s.execute(
                    select(BearingAgg.machine_id, BearingAgg.bearing,
                           func.coalesce(func.sum(BearingAgg.n), 0),
                           func.coalesce(func.sum(BearingAgg.revs), 0.0),
                           func.coalesce(func.sum(BearingAgg.damage), 0.0), TraceRow.fs_hz)
                    .join(TraceRow, TraceRow.id == BearingAgg.trace_id)
                    .where(BearingAgg.level_s == 1, or_(*conds))
                    .group_by(BearingAgg.machine_id, BearingAgg.bearing, BearingAgg.trace_id,
                              TraceRow.fs_hz)):
                h0, r0, d0 = extra.get((int(m), str(b)), (0.0, 0.0, 0.0))
                extra[(int(m), str(b))] = (h0 + float(n) / float(fs) / 3600.0,
                                           r0 + float(revs), d0 + float(dmg))
    out: dict[int, list[BearingTotals]] = {}
    for m, b, _first, total, dmg, run_s, revs, t_first, t_last in sorted(
            rows, key=lambda r: (r[0], r[2])):
        h, r, d = extra.get((int(m), str(b)), (0.0, 0.0, 0.0))
        out.setdefault(int(m), []).append(BearingTotals(
            bearing=str(b), damage=float(dmg or 0.0) + d, damage_total=float(total or 0.0),
            hours=float(run_s or 0.0) / 3600.0 + h, revs=float(revs or 0.0) + r,
            since=since_of(int(m), str(b)),
            t_first=None if t_first is None else float(t_first),
            t_last=None if t_last is None else float(t_last)))
    return out


def model_versions(s: Session, machine_ids: Sequence[int]) -> dict[int, int]:
    """Current (newest) drive-model version per machine, one grouped statement."""
    return {int(m): int(v) for m, v in s.execute(
        select(DriveModelRow.machine_id, func.max(DriveModelRow.version))
        .where(DriveModelRow.machine_id.in_(list(machine_ids)))
        .group_by(DriveModelRow.machine_id))}


def job_counts(s: Session, machine_ids: Sequence[int]) -> dict[int, dict[str, int]]:
    """Jobs per machine and status, one grouped statement."""
    out: dict[int, dict[str, int]] = {}
    for m, st, n in s.execute(select(Job.machine_id, Job.status, func.count())
                              .where(Job.machine_id.in_(list(machine_ids)))
                              .group_by(Job.machine_id, Job.status)):
        out.setdefault(int(m), {})[str(st)] = int(n)
    return out


def last_data_times(s: Session, machine_ids: Sequence[int]) -> dict[int, float]:
    """End of the newest result per machine [epoch s], one grouped statement."""
    return {int(m): float(t) for m, t in s.execute(
        select(TraceResult.machine_id, func.max(TraceResult.t_end))
        .where(TraceResult.machine_id.in_(list(machine_ids)))
        .group_by(TraceResult.machine_id))}


def results_in_range(s: Session, machine_id: int, t0: float, t1: float) -> Sequence[TraceResult]:
    return s.scalars(select(TraceResult).where(TraceResult.machine_id == machine_id,
                                               TraceResult.t_end >= t0, TraceResult.t_start < t1)
                     .order_by(TraceResult.t_start)).all()


def last_data_at(s: Session, machine_id: int) -> float | None:
    v = s.scalar(select(func.max(TraceResult.t_end)).where(TraceResult.machine_id == machine_id))
    return None if v is None else float(v)


ORPHAN_AGE_S = 3600.0
"""Age [s] after which a trace blob no row points to is an orphan: an upload stores its blob,
then commits its row within seconds (a 512 MB body is on disk before the blob is written), so an
hour-old unreferenced blob is one whose commit never happened (crash, DB failure)."""


def sweep_orphan_blobs(s: Session, blobs: Any, age_s: float = ORPHAN_AGE_S) -> dict[str, int]:
    """Remove upload blobs (``traces/``) no trace row references and stale staging files, both
    older than ``age_s``: what a process killed between the blob write and the DB commit left.

    Returns ``{"traces": n, "staging": m}`` (files removed). Stream segment blobs are not swept:
    their keys are fixed per segment, so a re-cut after a crash overwrites them.
    """
    keys = blobs.keys_older_than("traces/", age_s)
    known: set[str] = set()
    for i in range(0, len(keys), 500):
        known.update(s.scalars(select(TraceRow.blob_key).where(
            TraceRow.blob_key.in_(keys[i:i + 500]))))
    gone = [k for k in keys if k not in known]
    for k in gone:
        blobs.delete(k)
    return {"traces": len(gone), "staging": blobs.sweep_staging(age_s)}


def as_utc(dt: datetime | None) -> str | None:
    """ISO 8601 of a stored datetime (SQLite returns naive UTC)."""
    if dt is None:
        return None
    return (dt if dt.tzinfo else dt.replace(tzinfo=utcnow().tzinfo)).isoformat()
