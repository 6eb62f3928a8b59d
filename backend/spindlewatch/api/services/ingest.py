"""Trace upload: streamed to disk, validated in full, stored whole or not at all, job queued.

Steps (each failure answers a problem document and leaves nothing behind):
machine exists (404) -> content type (415) -> declared length (413) -> body streamed to a staging
file under the size limit while hashing (413) -> Idempotency-Key replay -> full validation of the
file (422, every problem with row, column and fix) and against the machine -> canonical Parquet
moved into the blob store -> trace row, job row and idempotency row in ONE transaction -> job
submitted. If the transaction fails the blob is deleted; staging files are always removed.

The body is either the raw file (Content-Type = its format, metadata in the query) or a
multipart/form-data form (``upload_form``: one ``file`` part streamed to the same staging file,
metadata as form fields or query parameters); both give the same stored trace, the same
validation and errors, and the same Idempotency-Key digest (body sha256 + metadata).
"""

from __future__ import annotations

import hashlib
import json
import math
import uuid
from collections.abc import AsyncIterator, Collection
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from spindlewatch.api.deps import ServiceState
from spindlewatch.api.problems import Problem, field_error, not_found
from spindlewatch.api.schemas import PositionSide, TorqueSignal, TraceKind, UploadAccepted
from spindlewatch.api.services import upload_form
from spindlewatch.machine import MachineDescription
from spindlewatch.store import repos
from spindlewatch.store.models import IdempotencyKey, Job, Machine, TraceRow, utcnow
from spindlewatch.traces.trace import Trace, ref_force_col

CONTENT_TYPES: dict[str, str] = {
    "text/csv": "csv", "application/csv": "csv",
    "application/gzip": "csv.gz", "application/x-gzip": "csv.gz",
    "application/vnd.apache.parquet": "parquet", "application/x-parquet": "parquet",
    "application/parquet": "parquet",
}
SUFFIX = {"csv": ".csv", "csv.gz": ".csv.gz", "parquet": ".parquet"}
JOB_KIND = {"process": "process", "identification": "identify", "calibration": "calibrate"}
"""The job an upload of each trace kind queues (``jobs.tasks.execute_job``)."""
TORQUE_UNITS = {"N*m", "Nm", "N.m", "N·m"}
POSITION_UNITS = {"mm"}


@dataclass(frozen=True)
class UploadParams:
    """Upload metadata (query parameters).

    kind : process | identification | calibration (a cut with a reference force column
    f<axis>_ref_n: calibrates the machine's drive model, ``drive.calibrate``);
    tool_length_mm : tool gauge length [mm] when the file has no tool_length_mm column;
    torque_signal : actual | setpoint (what the torque column is);
    position_side : load | motor (direct or indirect measuring system); torque_unit /
    position_unit : must be N*m / mm (v1 units; anything else is rejected, never converted);
    start_time : wall-clock time of trace time 0, with a UTC offset (default: the first sample
    is now, rounded to a whole second).
    """

    kind: TraceKind
    tool_length_mm: float | None
    torque_signal: TorqueSignal
    position_side: PositionSide
    torque_unit: str
    position_unit: str
    start_time: datetime | None


REQUIRED = {"kind": "process|identification|calibration", "torque_signal": "actual|setpoint",
            "position_side": "load|motor"}


class UploadMeta(BaseModel):
    """Upload metadata as given (query parameters or form fields), each optional here: which
    are required, and the defaults, are applied by :func:`resolve`."""

    model_config = ConfigDict(extra="forbid")
    kind: TraceKind | None = None
    torque_signal: TorqueSignal | None = None
    position_side: PositionSide | None = None
    tool_length_mm: float | None = Field(None, ge=0, le=1000)
    torque_unit: str | None = Field(None, max_length=20)
    position_unit: str | None = Field(None, max_length=20)
    start_time: datetime | None = None


def resolve(query: UploadMeta, form: dict[str, str] | None = None) -> UploadParams:
    """The upload's :class:`UploadParams` from the query and (multipart) the form fields.

    A value may come from either; given in both it must agree (422 ``form.<name>``). Missing
    kind / torque_signal / position_side: 422 naming where to add it.
    """
    errors = []
    merged = query.model_dump()
    if form is not None:
        try:
            fields = UploadMeta.model_validate(form)
        except ValidationError as e:
            raise Problem(422, "invalid-upload-form", "Invalid upload form",
                          f"{e.error_count()} form field(s) are invalid",
                          [field_error("form." + ".".join(str(x) for x in err["loc"]),
                                       err["msg"], "correct the field as the message says")
                           for err in e.errors()]) from e
        for name, v in fields.model_dump().items():
            if v is None:
                continue
            if merged[name] is not None and merged[name] != v:
                errors.append(field_error(f"form.{name}", "differs from the query parameter",
                                          f"give {name} once (form field or query)"))
            merged[name] = v
    for name, values in REQUIRED.items():
        if merged[name] is None:
            where = "form" if form is not None else "query"
            how = f"-F {name}=... (or ?{name}=...)" if form is not None else f"?{name}=..."
            errors.append(field_error(f"{where}.{name}", "Field required",
                                      f"add {name} ({values}) as {how}"))
    if errors:
        raise Problem(422, "invalid-upload-metadata", "Invalid upload metadata",
                      "the upload metadata is invalid", errors)
    return UploadParams(merged["kind"], merged["tool_length_mm"], merged["torque_signal"],
                        merged["position_side"], merged["torque_unit"] or "N*m",
                        merged["position_unit"] or "mm", merged["start_time"])


def is_multipart(content_type: str | None) -> bool:
    return (content_type or "").split(";")[0].strip().lower() == "multipart/form-data"


def media_format(content_type: str | None, content_encoding: str | None) -> str:
    """The trace format of a request's Content-Type (415 problem if unsupported)."""
    ct = (content_type or "").split(";")[0].strip().lower()
    fmt = CONTENT_TYPES.get(ct)
    enc = (content_encoding or "").strip().lower()
    if enc not in ("", "identity", "gzip") or (enc == "gzip" and fmt in ("parquet", "csv.gz")):
        # the body is never decoded by the server: an encoding we do not undo (br, deflate, a
        # gzip'd Parquet or a gzip'd gzip) would be parsed as garbage or, worse, guessed at
        raise Problem(415, "unsupported-content-encoding", "Unsupported content encoding",
                      f"Content-Encoding {enc!r} is not supported with Content-Type {ct!r}",
                      [field_error("header.Content-Encoding", f"got {enc}",
                                   "send the body unencoded, or gzip only a CSV body "
                                   "(Content-Encoding: gzip with text/csv, or "
                                   "Content-Type: application/gzip without Content-Encoding)")])
    if fmt == "csv" and enc == "gzip":
        fmt = "csv.gz"
    if fmt is None:
        raise Problem(415, "unsupported-media-type", "Unsupported media type",
                      f"Content-Type {ct or '(none)'!r} is not a trace format",
                      [field_error("header.Content-Type", f"got {ct or 'nothing'}",
                                   "send text/csv, application/gzip (gzip CSV) or "
                                   "application/vnd.apache.parquet")])
    return fmt


def check_units(p: UploadParams, form_fields: Collection[str] = ()) -> None:
    """422 on units other than N*m / mm, a tool length outside 0..1000 mm or a start time
    without offset; the field is named ``form.<name>`` if the form carried it, else query."""
    def at(name: str) -> str:
        return f"{'form' if name in form_fields else 'query'}.{name}"

    errors = []
    if p.torque_unit not in TORQUE_UNITS:
        errors.append(field_error(at("torque_unit"), f"unknown torque unit {p.torque_unit!r}",
                                  "convert the torque to N*m at the motor and send "
                                  "torque_unit=N*m (load %, A and the like are not converted)"))
    if p.position_unit not in POSITION_UNITS:
        errors.append(field_error(at("position_unit"),
                                  f"unknown position unit {p.position_unit!r}",
                                  "convert positions to mm and send position_unit=mm"))
    if p.tool_length_mm is not None and not (math.isfinite(p.tool_length_mm)
                                             and 0.0 <= p.tool_length_mm <= 1000.0):
        errors.append(field_error(at("tool_length_mm"), "must be a number in 0..1000 mm",
                                  "give the tool gauge length in mm"))
    if p.start_time is not None and p.start_time.utcoffset() is None:
        errors.append(field_error(at("start_time"), "no UTC offset",
                                  "give the offset (e.g. 2027-01-15T08:00:00Z or +01:00) or "
                                  "epoch seconds; a local time is not guessed"))
    if errors:
        raise Problem(422, "invalid-upload-metadata", "Invalid upload metadata",
                      "the upload metadata is invalid", errors)


async def stream_to_file(body: AsyncIterator[bytes], dest: Path, limit: int) -> tuple[str, int]:
    """Write the request body to ``dest`` chunk by chunk; sha256 and size. 413 past ``limit``.

    Not fsync'ed: the staging file is only read back by this request and then deleted; what is
    kept is the canonical Parquet, fsync'ed by ``put_file`` before the row commits. (An fsync
    here ran on the event loop: up to 512 MB flushed while every other request and stream
    acknowledgement of the process waited.)
    """
    h = hashlib.sha256()
    size = 0
    with open(dest, "wb") as f:
        async for chunk in body:
            size += len(chunk)
            if size > limit:
                raise _too_large(limit)
            h.update(chunk)
            f.write(chunk)
    return h.hexdigest(), size


def _too_large(limit: int) -> Problem:
    return Problem(413, "content-too-large", "Upload too large",
                   f"the body exceeds the limit of {limit} bytes",
                   [field_error("body", f"larger than {limit} bytes",
                                "split the trace into shorter files, send Parquet (smaller), "
                                "or raise SPINDLEWATCH_MAX_UPLOAD_BYTES")])


def params_digest(p: UploadParams, body_sha: str) -> str:
    h = hashlib.sha256(body_sha.encode())
    h.update(repr((p.kind, p.tool_length_mm, p.torque_signal, p.position_side,
                   p.start_time.isoformat() if p.start_time else None)).encode())
    return h.hexdigest()


async def upload(state: ServiceState, machine_id: int, body: AsyncIterator[bytes],
                 content_type: str | None, content_encoding: str | None,
                 content_length: str | None, query: UploadMeta,
                 idempotency_key: str | None) -> tuple[UploadAccepted, bool]:
    """Accept one trace upload (raw body or multipart form); returns (answer, replayed)."""
    desc = await run_in_threadpool(_machine, state, machine_id)
    form = is_multipart(content_type)
    limit = state.settings.max_upload_bytes
    params: UploadParams | None = None
    if form:
        enc = (content_encoding or "").strip().lower()
        if enc not in ("", "identity"):
            raise Problem(415, "unsupported-content-encoding", "Unsupported content encoding",
                          f"Content-Encoding {enc!r} is not supported on a multipart body",
                          [field_error("header.Content-Encoding", f"got {enc}",
                                       "send the form unencoded (a gzip CSV file part is fine)")])
        declared_max = limit + upload_form.FORM_SLACK_BYTES
        fmt = ""
    else:
        fmt = media_format(content_type, content_encoding)
        params = resolve(query)
        check_units(params)
        declared_max = limit
    if content_length is not None and content_length.isdigit() and \
            int(content_length) > declared_max:
        raise _too_large(limit)
    if idempotency_key is not None and not 1 <= len(idempotency_key) <= 200:
        raise Problem(422, "invalid-idempotency-key", "Invalid Idempotency-Key",
                      "the Idempotency-Key header must be 1..200 characters",
                      [field_error("header.Idempotency-Key", "bad length",
                                   "use a UUID per logical upload")])
    staging = state.blobs.staging_dir()
    raw = staging / f"{uuid.uuid4().hex}{SUFFIX[fmt] if fmt else '.form'}"
    canon = staging / f"{uuid.uuid4().hex}.parquet"
    try:
        if form:
            got = await upload_form.receive(body, content_type or "", raw, limit,
                                            _too_large(limit))
            fmt, sha = got.fmt or "", got.sha256
            params = resolve(query, got.fields)
            check_units(params, got.fields)
        else:
            sha, _size = await stream_to_file(body, raw, limit)
        assert params is not None  # resolved on both paths above
        digest = params_digest(params, sha)
        if idempotency_key is not None:
            prior = await run_in_threadpool(_replay, state, machine_id, idempotency_key, digest)
            if prior is not None:
                return prior, True
        trace, warnings = await run_in_threadpool(_validate, raw, fmt, desc, params)
        await run_in_threadpool(_write_canonical, trace, canon)
        key = f"traces/{machine_id}/{sha[:16]}-{uuid.uuid4().hex[:8]}.parquet"
        await run_in_threadpool(state.blobs.put_file, key, canon)  # fsyncs: off the event loop
        try:
            answer, waits = await run_in_threadpool(
                _record, state, machine_id, key, sha, digest, trace, params, idempotency_key,
                warnings)
        except _Replay as r:
            state.blobs.delete(key)
            return r.answer, True
        except BaseException:
            # a failed COMMIT may still have committed (connection lost after the server wrote
            # it): delete the blob only when no row points to it; if that cannot be checked
            # (database down) the start-up sweep removes it once it is an hour-old orphan
            try:
                referenced = await run_in_threadpool(_blob_referenced, state, key)
            except Exception:
                referenced = True
            if not referenced:
                state.blobs.delete(key)
            raise
        if waits is None:
            state.runner.submit(answer.job_id)
        return answer, False
    finally:
        raw.unlink(missing_ok=True)
        canon.unlink(missing_ok=True)


def _blob_referenced(state: ServiceState, key: str) -> bool:
    with state.db.session() as s:
        return s.scalar(select(TraceRow.id).where(TraceRow.blob_key == key).limit(1)) is not None


def _machine(state: ServiceState, machine_id: int) -> MachineDescription:
    with state.db.session() as s:
        m = s.get(Machine, machine_id)
        if m is None:
            raise not_found("machine", machine_id,
                            "Create it with POST /api/v1/machines or check the id.")
        return MachineDescription.from_dict(m.description)


def _validate(raw: Path, fmt: str, desc: MachineDescription, p: UploadParams
              ) -> tuple[Trace, list[dict[str, Any]]]:
    from spindlewatch.traces.io import read_trace
    from spindlewatch.traces.problems import TraceValidationError
    from spindlewatch.traces.validate import validate_against_machine

    try:
        trace = read_trace(raw, fmt=fmt)  # type: ignore[arg-type]
        mproblems = validate_against_machine(trace, desc)
        if any(q.severity == "error" for q in mproblems):
            raise TraceValidationError(mproblems)
    except TraceValidationError as e:
        raise Problem(422, "invalid-trace", "Invalid trace",
                      f"{len(e.errors)} error(s) in the trace; nothing was stored",
                      [_trace_error(q) for q in e.problems]) from e
    warnings = list(trace.meta.get("warnings", [])) + [q.to_dict() for q in mproblems]
    if p.kind == "calibration":
        check_reference_force(trace, desc)
    if trace.tool_length_mm is None:
        if p.tool_length_mm is None and p.kind == "process":
            raise Problem(422, "missing-tool-length", "Tool length missing",
                          "a process trace needs the tool length (bearing loads depend on it)",
                          [field_error("query.tool_length_mm", "missing",
                                       "add ?tool_length_mm=<gauge length in mm> or a "
                                       "tool_length_mm column")])
        tool = None if p.tool_length_mm is None else np.full(trace.n, p.tool_length_mm)
        trace = Trace(trace.time_s, trace.axes, trace.spindle_rpm, tool, trace.ref_force_n,
                      trace.meta)
    elif p.tool_length_mm is not None and not np.allclose(trace.tool_length_mm,
                                                          p.tool_length_mm):
        raise Problem(422, "tool-length-conflict", "Tool length conflict",
                      "the tool_length_mm parameter differs from the file's column",
                      [field_error("query.tool_length_mm", "differs from the column",
                                   "drop the parameter (the column is used) or fix the file")])
    return trace, warnings


def check_reference_force(trace: Trace, desc: MachineDescription) -> None:
    """422 when a calibration trace has no non-zero reference force on any axis of the machine
    (``drive.calibrate`` fits only where f<axis>_ref_n carries a force): refused at upload, not
    after a job has been queued for it."""
    refs = trace.ref_force_n or {}
    if any(a in refs and np.any(np.asarray(refs[a]) != 0.0) for a in desc.axes):
        return
    errors = [field_error(f"body.{ref_force_col(a)}",
                          "all zero" if a in refs else "column missing",
                          f"add the force on the tool along {a.upper()} [N] measured during "
                          "the cut (e.g. a dynamometer) as column " + ref_force_col(a))
              for a in desc.axes]
    cols = ", ".join(ref_force_col(a) for a in desc.axes)
    raise Problem(422, "missing-reference-force", "Reference force missing",
                  f"a calibration trace needs a non-zero reference force column ({cols}); "
                  "nothing was stored. Upload a cut without a known force as kind=process",
                  errors)


def _check_calibration_rate(s: Session, machine_id: int, version: int, fs: float) -> None:
    """422 when a calibration trace's sample rate is not its model's (``drive.calibrate``
    compares lines of the chain run at the model's rate): refused at upload, not by the job."""
    row = repos.model_version(s, machine_id, version)
    fs_model = None if row is None else float(json.loads(row.model_json).get("fs_hz", fs))
    if fs_model is not None and abs(fs - fs_model) > 1e-6 * fs_model:
        raise Problem(422, "calibration-rate", "Calibration trace at another sample rate",
                      f"the calibration trace is sampled at {fs:g} Hz, the drive model "
                      f"v{version} it would calibrate at {fs_model:g} Hz; nothing was stored",
                      [field_error("body.time_s", f"sample rate {fs:g} Hz",
                                   f"record the calibration cut at {fs_model:g} Hz, the rate of "
                                   "the identification trace")])


def _trace_error(q: Any) -> dict[str, Any]:
    where = "body"
    if q.row is not None:
        where += f".row[{q.row}]"
    if q.column is not None:
        where += f".{q.column}"
    return {"field": where, "message": q.message, "fix": q.hint, "code": q.code,
            "row": q.row, "column": q.column, "severity": q.severity}


def _write_canonical(trace: Trace, dest: Path) -> None:
    """The validated trace as Parquet (``traces.io.write_trace``: columns and meta, bit-exact)."""
    from spindlewatch.traces.io import write_trace

    write_trace(trace, dest)


class _Replay(Exception):  # noqa: N818 (control flow: answer with the prior upload)
    def __init__(self, answer: UploadAccepted) -> None:
        self.answer = answer


def _answer(job: Job, warnings: list[dict[str, Any]] | None = None) -> UploadAccepted:
    return UploadAccepted(
        trace_id=job.trace_id, job_id=job.id, status=job.status,
        model_version=job.model_version, waits_for_job=job.depends_on,
        warnings=warnings or [],
        links={"job": f"/api/v1/jobs/{job.id}", "trace": f"/api/v1/traces/{job.trace_id}"})


def _replay(state: ServiceState, machine_id: int, key: str, digest: str
            ) -> UploadAccepted | None:
    with state.db.session() as s:
        row = s.get(IdempotencyKey, (machine_id, key))
        if row is None:
            return None
        if row.request_sha256 != digest:
            raise Problem(422, "idempotency-key-reused", "Idempotency-Key reused",
                          f"Idempotency-Key {key!r} was used for a different upload",
                          [field_error("header.Idempotency-Key", "reused with another body",
                                       "use a new key for a new upload")])
        return _answer(s.get_one(Job, row.job_id))


def _record(state: ServiceState, machine_id: int, key: str, sha: str, digest: str,
            trace: Trace, p: UploadParams, idem: str | None, warnings: list[dict[str, Any]]
            ) -> tuple[UploadAccepted, int | None]:
    if p.start_time is not None:  # the wall clock of trace time 0, exactly as given
        epoch0 = p.start_time.timestamp()
    else:  # no clock given: the first sample is "now" (an arbitrary instant: whole seconds)
        epoch0 = float(round(utcnow().timestamp() - float(trace.time_s[0])))
    try:
        with state.db.session() as s:
            waits: int | None = None
            version: int | None = None
            if p.kind != "identification":  # pinned to the model current now, else wait for
                # the first; a calibration calibrates that model, a process trace is estimated
                version, pending = repos.model_for_new_process(s, machine_id)
                if pending is not None:
                    waits = pending.id
                elif version is None:
                    what = ("estimated" if p.kind == "process"
                            else "calibrated (calibration re-fits an identified model)")
                    raise Problem(409, "no-drive-model", "No drive model",
                                  f"machine {machine_id} has no drive model yet, so a {p.kind} "
                                  f"trace cannot be {what}",
                                  [field_error("query.kind", f"{p.kind} trace before any model",
                                               "upload an identification trace first "
                                               "(kind=identification)")])
                elif p.kind == "calibration":
                    _check_calibration_rate(s, machine_id, version, trace.fs)
            tool = trace.tool_length_mm
            row = TraceRow(
                machine_id=machine_id, kind=p.kind, source="upload", blob_key=key, sha256=sha,
                n_samples=trace.n, fs_hz=trace.fs, t_start=epoch0,
                duration_s=float(trace.time_s[-1] - trace.time_s[0]),
                tool_length_mm=None if tool is None else float(np.median(tool)),
                torque_signal=p.torque_signal, position_side=p.position_side,
                model_version=version, meta={"warnings": warnings})
            s.add(row)
            s.flush()
            job = Job(machine_id=machine_id, kind=JOB_KIND[p.kind], trace_id=row.id,
                      model_version=version, depends_on=waits,
                      max_attempts=state.settings.job_max_attempts)
            s.add(job)
            s.flush()
            if idem is not None:
                s.add(IdempotencyKey(machine_id=machine_id, key=idem, request_sha256=digest,
                                     trace_id=row.id, job_id=job.id))
                s.flush()
            return _answer(job, warnings), waits
    except IntegrityError as e:
        if idem is None:
            raise
        prior = _replay(state, machine_id, idem, digest)
        if prior is None:
            raise
        raise _Replay(prior) from e
