"""Trace upload and listing."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, get_args

from fastapi import APIRouter, Header, Query, Request, Response
from sqlalchemy import select

from spindlewatch.api.deps import IdPath, SessionDep, StateDep
from spindlewatch.api.problems import not_found
from spindlewatch.api.schemas import (
    PositionSide,
    TorqueSignal,
    TraceKind,
    TraceOut,
    UploadAccepted,
)
from spindlewatch.api.services import ingest, machines
from spindlewatch.store.models import TraceRow
from spindlewatch.store.repos import as_utc

router = APIRouter(prefix="/api/v1", tags=["traces"])

_FORM_SCHEMA = {
    "type": "object", "required": ["file"],
    "properties": {
        "file": {"type": "string", "format": "binary", "description": (
            "the trace file (CSV, gzip CSV or Parquet); its format from the part's Content-Type "
            "or, if that is missing or application/octet-stream, its file name "
            "(*.csv, *.csv.gz, *.parquet)")},
        "kind": {"type": "string", "enum": list(get_args(TraceKind))},  # as the query's
        "torque_signal": {"type": "string", "enum": ["actual", "setpoint"]},
        "position_side": {"type": "string", "enum": ["load", "motor"]},
        "tool_length_mm": {"type": "number", "minimum": 0, "maximum": 1000},
        "torque_unit": {"type": "string", "maxLength": 20},
        "position_unit": {"type": "string", "maxLength": 20},
        "start_time": {"type": "string", "description": "ISO 8601 with offset, or epoch s"},
    },
    "additionalProperties": False,
}
_BODY = {"requestBody": {"required": True, "content": {
    **{ct: {"schema": {"type": "string", "format": "binary"}} for ct in
       ("text/csv", "application/gzip", "application/vnd.apache.parquet")},
    "multipart/form-data": {"schema": _FORM_SCHEMA}}}}
_REQ = ("required: here, or as a form field of a multipart body")


@router.post("/machines/{machine_id}/traces", status_code=202, response_model=UploadAccepted,
             openapi_extra=_BODY, responses={200: {"model": UploadAccepted,
                                                   "description": "Idempotent replay"}})
async def upload_trace(
    machine_id: IdPath, request: Request, state: StateDep, response: Response,
    kind: Annotated[TraceKind | None, Query(
        description=f"process | identification | calibration (a cut with a reference force "
                    f"f<axis>_ref_n that calibrates the current drive model) ({_REQ})")] = None,
    torque_signal: Annotated[TorqueSignal | None, Query(
        description=f"what the torque column holds: actual torque or the torque setpoint "
                    f"({_REQ})")] = None,
    position_side: Annotated[PositionSide | None, Query(
        description=f"positions from the load side (direct) or motor side (indirect) "
                    f"({_REQ})")] = None,
    tool_length_mm: Annotated[float | None, Query(
        ge=0, le=1000, description="tool gauge length [mm] if the file has no column")] = None,
    torque_unit: Annotated[str | None, Query(max_length=20,
                                             description="must be N*m (default)")] = None,
    position_unit: Annotated[str | None, Query(max_length=20,
                                               description="must be mm (default)")] = None,
    start_time: Annotated[datetime | None, Query(
        description="wall-clock time of trace time 0 (ISO 8601); default now")] = None,
    idempotency_key: Annotated[str | None, Header(alias="Idempotency-Key")] = None,
) -> UploadAccepted:
    """Upload a v1 trace; 202 with the trace and job ids.

    The body is the file itself (Content-Type text/csv, application/gzip or
    application/vnd.apache.parquet; metadata in the query) or a multipart/form-data form
    (``curl -F file=@trace.csv -F kind=process ...``: one part ``file``, metadata as form
    fields or query parameters). Both are streamed to disk and validated in full before
    anything is stored; an identification trace yields a new drive model version, a process
    trace is estimated with the model version current at its upload (with no model yet, it
    waits for the pending first identification), a calibration trace (a cut with a known
    force in f<axis>_ref_n columns) re-fits that model version's transfer stage on the force
    and yields a new model version.
    """
    query = ingest.UploadMeta(kind=kind, torque_signal=torque_signal,
                              position_side=position_side, tool_length_mm=tool_length_mm,
                              torque_unit=torque_unit, position_unit=position_unit,
                              start_time=start_time)
    answer, replayed = await ingest.upload(
        state, machine_id, request.stream(), request.headers.get("content-type"),
        request.headers.get("content-encoding"), request.headers.get("content-length"),
        query, idempotency_key)
    if replayed:
        response.status_code = 200
    response.headers["Location"] = answer.links["job"]
    return answer


def trace_out(t: TraceRow) -> TraceOut:
    return TraceOut(id=t.id, machine_id=t.machine_id, kind=t.kind, source=t.source,
                    n_samples=t.n_samples, fs_hz=t.fs_hz, t_start=t.t_start,
                    duration_s=t.duration_s, tool_length_mm=t.tool_length_mm,
                    torque_signal=t.torque_signal, position_side=t.position_side,
                    model_version=t.model_version, stream_id=t.stream_id,
                    segment_index=t.segment_index, sha256=t.sha256,
                    created_at=as_utc(t.created_at) or "")


@router.get("/machines/{machine_id}/traces", response_model=list[TraceOut])
def list_traces(machine_id: IdPath, s: SessionDep,
                limit: Annotated[int, Query(ge=1, le=1000)] = 100) -> list[TraceOut]:
    machines.get(s, machine_id)
    rows = s.scalars(select(TraceRow).where(TraceRow.machine_id == machine_id)
                     .order_by(TraceRow.id.desc()).limit(limit)).all()
    return [trace_out(t) for t in rows]


@router.get("/traces/{trace_id}", response_model=TraceOut)
def get_trace(trace_id: IdPath, s: SessionDep) -> TraceOut:
    t = s.get(TraceRow, trace_id)
    if t is None:
        raise not_found("trace", trace_id, "List a machine's traces with "
                        "GET /api/v1/machines/{id}/traces.")
    return trace_out(t)
