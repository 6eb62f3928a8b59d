"""What a Dask worker runs: one job, from its row to its committed result.

``execute_job(job_id, db_url, blob_root)`` is a plain function of primitives (picklable for
process and remote workers). Each worker process keeps one ``Database`` per URL. The job row is
the durable record: the attempt counter is bumped when work starts, and the result rows plus the
``done`` status are committed in ONE transaction keyed by the segment (trace) — a worker killed
before that commit leaves nothing; one killed after it leaves a ``done`` job that a re-run skips.

Returns ``"done"``, ``"skipped"`` (already finished), ``"retry"`` (failed, attempts left) or
``"failed"``; the runner schedules retries with backoff.
"""

from __future__ import annotations

import json
import threading
import traceback
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from spindlewatch.alerts.evaluate import evaluate_segment
from spindlewatch.jobs.diagnosis_task import run_diagnosis  # also registers its effects
from spindlewatch.machine import MachineDescription
from spindlewatch.store import repos
from spindlewatch.store.blobs import LocalBlobStore
from spindlewatch.store.db import Database
from spindlewatch.store.models import Job, Machine, TraceResult, TraceRow, utcnow
from spindlewatch.traces.trace import Trace

_DBS: dict[str, Database] = {}
_LOCK = threading.Lock()


def database(url: str) -> Database:
    """The worker process's Database for ``url`` (created once)."""
    with _LOCK:
        if url not in _DBS:
            _DBS[url] = Database(url)
        return _DBS[url]


def load_trace(blobs: LocalBlobStore, row: TraceRow) -> Trace:
    """The stored trace of ``row`` (canonical Parquet written at ingest, columns and meta)."""
    from spindlewatch.traces.io import read_trace

    return read_trace(blobs.local_path(row.blob_key), fmt="parquet")


def jsonable(x: Any) -> Any:
    """A JSON-compatible copy of a report (dataclasses, numpy scalars/arrays, mappings)."""
    if is_dataclass(x) and not isinstance(x, type):
        return jsonable(asdict(x))
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist()) if x.size <= 64 else f"<array shape {x.shape}>"
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if x is None or isinstance(x, (str, int, float, bool)):
        return x
    return str(x)


def execute_job(job_id: int, db_url: str, blob_root: str) -> str:
    """Run job ``job_id`` to completion (see the module docstring for the outcomes)."""
    db = database(db_url)
    blobs = LocalBlobStore(Path(blob_root))
    with db.session() as s:
        job = s.get(Job, job_id)
        if job is None or job.status in ("done", "failed"):
            return "skipped"
        job.status = "running"
        job.attempts += 1
        job.started_at = utcnow()
        job.progress = 0.1
        job.error = None
    try:
        if job.kind == "identify":
            _identify(db, blobs, job_id)
        elif job.kind == "calibrate":  # a known-force cut: new model version
            _calibrate(db, blobs, job_id)
        elif job.kind == "diagnose":  # issue 8: report + augmented model version
            run_diagnosis(db, blobs, job_id)
        else:
            _process(db, blobs, job_id)
        return "done"
    except Exception as e:  # the error text goes to the job row; the runner decides on retry
        text = f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=8)}"
        with db.session() as s:
            job = s.get(Job, job_id)
            if job is None:
                return "failed"
            if job.attempts >= job.max_attempts:
                repos.mark_finished(job, "failed", error=text)
                return "failed"
            job.status = "queued"
            job.error = text
            return "retry"


def _identify(db: Database, blobs: LocalBlobStore, job_id: int) -> None:
    from spindlewatch.drive.identify import identify

    with db.session() as s:
        job = s.get_one(Job, job_id)
        trace_row = s.get_one(TraceRow, job.trace_id)
        machine = MachineDescription.from_dict(s.get_one(Machine, job.machine_id).description)
    trace = load_trace(blobs, trace_row)
    _progress(db, job_id, 0.2)
    result = identify(trace, machine)
    report = jsonable(getattr(result, "report", {}))
    with db.session() as s:
        job = s.get_one(Job, job_id)
        if job.status == "done":
            return
        row = repos.add_model(s, job.machine_id, result.model.to_json(), job.trace_id,
                              report if isinstance(report, dict) else {"report": report})
        job.model_version = row.version
        repos.mark_finished(job, "done", result={"model_version": row.version})
        for dep in repos.dependents(s, job.id):
            dep.model_version = row.version
            s.get_one(TraceRow, dep.trace_id).model_version = row.version


def _calibrate(db: Database, blobs: LocalBlobStore, job_id: int) -> None:
    """The machine's newest model version calibrated on the trace's reference force
    (``drive.calibrate.calibrate``), stored as the NEXT model version; its report holds per
    axis the calibration note and misfits, and the axes left as they were with why. Newest at
    the time the job runs, not the version pinned at upload (``job.model_version``: current
    then, or the one the first identification produced): the result becomes the current model,
    so calibrating an older pin would silently undo an identification that landed since. A
    ``CalibrationError`` (no axis calibrated: too few force lines, a fit no better than the
    air-cut stage, another sample rate) fails the attempt with its message."""
    from spindlewatch.drive.calibrate import calibrate
    from spindlewatch.drive.model import DriveModel

    with db.session() as s:
        job = s.get_one(Job, job_id)
        trace_row = s.get_one(TraceRow, job.trace_id)
        machine = MachineDescription.from_dict(s.get_one(Machine, job.machine_id).description)
        mrow = repos.current_model(s, job.machine_id)
        if mrow is None:
            raise RuntimeError(f"calibration job {job_id} has no drive model version to "
                               "calibrate: upload an identification trace first")
        base = mrow.version
        model_json = mrow.model_json
    trace = load_trace(blobs, trace_row)
    _progress(db, job_id, 0.2)
    result = calibrate(DriveModel.from_json(model_json), [trace], machine)
    _progress(db, job_id, 0.8)
    report = {
        "source": "calibration", "base_model_version": base, "trace_id": trace_row.id,
        "axes": {a: {"note": c.note(), "misfit_before": c.misfit_before,
                     "misfit_rigid": c.misfit_rigid, "misfit_two_mass": c.misfit_two_mass,
                     "n_lines": c.n_lines, "band_hz": list(c.band_hz), "two_mass": c.two_mass}
                 for a, c in result.axes.items()},
        "skipped": dict(result.skipped)}
    with db.session() as s:
        job = s.get_one(Job, job_id)
        if job.status == "done":
            return
        row = repos.add_model(s, job.machine_id, result.model.to_json(), job.trace_id,
                              jsonable(report))
        job.model_version = row.version
        repos.mark_finished(job, "done", result={"model_version": row.version,
                                                 "base_model_version": base,
                                                 "calibrated_axes": sorted(result.axes)})


def _process(db: Database, blobs: LocalBlobStore, job_id: int) -> None:
    from spindlewatch.drive.model import DriveModel
    from spindlewatch.pipeline import run_pipeline

    with db.session() as s:
        job = s.get_one(Job, job_id)
        trace_row = s.get_one(TraceRow, job.trace_id)
        machine = MachineDescription.from_dict(s.get_one(Machine, job.machine_id).description)
        version = job.model_version
        if version is None:
            cur = repos.current_model(s, job.machine_id)
            if cur is None:
                raise RuntimeError(f"machine {job.machine_id} has no drive model: upload an "
                                   "identification trace first")
            version = cur.version
        mrow = repos.model_version(s, job.machine_id, version)
        if mrow is None:
            raise RuntimeError(f"drive model version {version} of machine {job.machine_id} "
                               "is missing")
        model_json = mrow.model_json
    trace = load_trace(blobs, trace_row)
    _progress(db, job_id, 0.3)
    res = run_pipeline(trace, machine, DriveModel.from_json(model_json),
                       warmup_samples=trace_row.warmup_samples,  # stream segments: overlap
                       lookahead_samples=int(trace.meta.get("lookahead_samples", 0)))
    _progress(db, job_id, 0.8)
    key = f"results/{trace_row.machine_id}/{trace_row.id}-v{version}.parquet"
    blobs.put_bytes(key, results_parquet(res))
    replaced: str | None = None
    with db.session() as s:
        job = s.get_one(Job, job_id)
        if job.status == "done":
            return
        tr = s.get_one(TraceRow, job.trace_id)
        prior = s.get(TraceResult, tr.id)
        replaced = prior.blob_key if prior is not None and prior.blob_key != key else None
        repos.write_segment_results(s, tr, job, version, res, key, tr.t_start, trace.fs)
        # alerts + their outbox rows in this same transaction (issue 6); a re-process of old
        # segments re-evaluates the state rules but does not re-raise past segment events
        evaluate_segment(s, tr, res, reprocess=job.batch_id is not None)
        job.model_version = version
        repos.mark_finished(job, "done", result={
            "model_version": version, "samples": int(res.time_s.shape[0]),
            "damage": res.damage_total, "revs": res.revs_total})
    if replaced is not None:  # a re-process with another model version: the old full-rate
        blobs.delete(replaced)  # results no row points to any more (they leaked, one per run)


def _progress(db: Database, job_id: int, fraction: float) -> None:
    """Record how far the running job is (0..1) for GET /jobs/{id}."""
    with db.session() as s:
        job = s.get(Job, job_id)
        if job is not None and job.status == "running":
            job.progress = fraction


def results_parquet(res: Any) -> bytes:
    """Full-rate results as Parquet bytes: time_s, f{axis}_n, {bearing}_{fr,fa,p}_n, damage."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    cols: dict[str, Any] = {"time_s": res.time_s}
    for a, f in res.force_n.items():
        cols[f"f{a}_n"] = f
    cols["revs"] = res.revs
    for i, b in enumerate(res.bearing_names):
        cols[f"{b}_fr_n"] = res.fr_n[:, i]
        cols[f"{b}_fa_n"] = res.fa_n[:, i]
        cols[f"{b}_p_n"] = res.p_n[:, i]
        cols[f"{b}_damage"] = res.damage[:, i]
    buf = io.BytesIO()
    table = pa.table(cols)
    table = table.replace_schema_metadata({"bearings": json.dumps(list(res.bearing_names))})
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()
