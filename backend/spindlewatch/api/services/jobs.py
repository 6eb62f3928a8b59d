"""Job views and re-processing batches."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import object_session

from spindlewatch.api.deps import ServiceState
from spindlewatch.api.problems import Problem, field_error
from spindlewatch.api.schemas import BatchOut, JobOut
from spindlewatch.api.services import machines
from spindlewatch.store import repos
from spindlewatch.store.models import Batch, Job, TraceRow
from spindlewatch.store.repos import as_utc


def detail(j: Job) -> str:
    """The job's state in words (``JobOut.detail``): above all, a job queued behind the
    identification of the machine's first drive model says so, with that job's state."""
    tries = f"attempt {j.attempts} of {j.max_attempts}"
    if j.status == "queued" and j.depends_on is not None:
        s = object_session(j)
        dep = s.get(Job, j.depends_on) if s is not None else None
        state = "" if dep is None else \
            f" ({dep.status}, attempt {dep.attempts} of {dep.max_attempts})"
        what = {"diagnose": "diagnoses the model", "calibrate": "calibrates the drive model "
                "version"}.get(j.kind, "is estimated with the drive model version")
        return (f"waiting for identification job {j.depends_on}{state}: the machine had no "
                f"drive model when this job was created, so it {what} that job produces; it "
                "starts when that job is done and fails if that job fails for good")
    if j.status == "queued" and j.attempts > 0:
        first = (j.error or "").strip().splitlines()[:1]
        return f"queued for a retry after {tries} failed: {first[0] if first else 'error'}"
    if j.status == "queued":
        return "queued, waiting for a worker"
    if j.status == "running":
        return f"running ({tries})"
    if j.status == "done":
        model = f" with drive model v{j.model_version}" if j.model_version is not None and \
            j.kind == "process" else ""
        return f"done{model} after {j.attempts} attempt(s)"
    first = (j.error or "").strip().splitlines()[:1]
    return f"failed after {j.attempts} attempt(s): {first[0] if first else 'no error text'}"


def out(j: Job) -> JobOut:
    return JobOut(id=j.id, machine_id=j.machine_id, kind=j.kind, trace_id=j.trace_id,
                  status=j.status,
                  attempts=j.attempts, max_attempts=j.max_attempts, progress=j.progress,
                  error=j.error, model_version=j.model_version, depends_on=j.depends_on,
                  batch_id=j.batch_id, result=j.result or {},
                  created_at=as_utc(j.created_at) or "", started_at=as_utc(j.started_at),
                  finished_at=as_utc(j.finished_at), run_seconds=j.run_seconds,
                  detail=detail(j))


def batch_out(b: Batch, counts: dict[str, int]) -> BatchOut:
    done, failed = counts.get("done", 0), counts.get("failed", 0)
    return BatchOut(id=b.id, machine_id=b.machine_id, kind=b.kind, model_version=b.model_version,
                    total=b.total, done=done, failed=failed,
                    progress=(done + failed) / b.total if b.total else 1.0)


def reprocess(state: ServiceState, machine_id: int) -> BatchOut:
    """One process job per stored process trace, all with the current model version."""
    with state.db.session() as s:
        machines.get(s, machine_id)
        cur = repos.current_model(s, machine_id)
        if cur is None:
            raise Problem(409, "no-drive-model", "No drive model",
                          f"machine {machine_id} has no drive model to re-process with",
                          [field_error("path.machine_id", "no model",
                                       "upload an identification trace first")])
        traces = s.scalars(select(TraceRow).where(TraceRow.machine_id == machine_id,
                                                  TraceRow.kind == "process")
                           .order_by(TraceRow.t_start)).all()
        b = Batch(machine_id=machine_id, kind="reprocess", model_version=cur.version,
                  total=len(traces))
        s.add(b)
        s.flush()
        ids = []
        for t in traces:
            j = Job(machine_id=machine_id, kind="process", trace_id=t.id,
                    model_version=cur.version, batch_id=b.id,
                    max_attempts=state.settings.job_max_attempts)
            s.add(j)
            s.flush()
            ids.append(j.id)
        answer = batch_out(b, {})
    for jid in ids:
        state.runner.submit(jid)
    return answer
