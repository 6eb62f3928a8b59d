"""Live streaming over WebSocket: ``/api/v1/machines/{id}/stream?stream_id=...``.

Protocol (JSON text frames):

- server -> ``{"type": "hello", "stream_id", "last_seq", "segment_s", "columns"}`` on connect;
  a resumed stream resends from ``last_seq + 1``.
- client -> ``{"type": "chunk", "seq": n, "columns": [...v1 names, time_s first],
  "rows": [[...], ...]}``; server -> ``{"type": "ack", "seq": n, "last_seq": n}`` once stored
  durably (``"status": "duplicate"`` for an already stored seq), or ``{"type": "error",
  "status": "gap"|"invalid"|"ended", "errors": [{field, message, fix}]}`` (nothing stored).
- or, cheaper to parse, a binary frame: uint32 LE header length, a JSON header ``{"seq": n,
  "columns": [...]}``, then the rows as float64 little-endian row-major; the same replies.
- client -> ``{"type": "end"}``: the last partial segment is cut; server -> ``{"type": "ended"}``.
"""

from __future__ import annotations

import json
import time
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Query, WebSocket, WebSocketDisconnect
from starlette.concurrency import run_in_threadpool

from spindlewatch.api.deps import IdPath
from spindlewatch.api.problems import Problem
from spindlewatch.api.schemas import PositionSide, TorqueSignal
from spindlewatch.api.services.streams import StreamOptions, StreamService

router = APIRouter(prefix="/api/v1", tags=["streams"])


def stream_service(ws: WebSocket) -> StreamService:
    svc: StreamService = ws.app.state.streams
    return svc


Chunk = tuple[int, list[str], Any]  # seq, columns, rows (lists of numbers or an (n, c) array)


@router.websocket("/machines/{machine_id}/stream")
async def stream(ws: WebSocket, machine_id: IdPath,
                 stream_id: Annotated[str, Query(pattern=r"^[A-Za-z0-9_.-]{1,100}$")],
                 torque_signal: TorqueSignal = "actual", position_side: PositionSide = "load",
                 tool_length_mm: Annotated[float | None, Query(ge=0, le=1000)] = None,
                 start_time: Annotated[float | None, Query(ge=0, le=1e11)] = None) -> None:
    """The acknowledgement path holds no thread while a chunk waits for its group commit (the
    coroutine awaits the writer); only JSON text frames are parsed in the thread pool."""
    await ws.accept()
    svc = stream_service(ws)
    opts = StreamOptions(torque_signal, position_side, tool_length_mm, start_time)
    try:
        hello = await run_in_threadpool(svc.open, machine_id, stream_id, opts)
    except Problem as p:
        await ws.send_json({"type": "error", "status": p.slug, "detail": p.detail,
                            "errors": p.errors})
        await ws.close(code=4000 + p.status if p.status < 1000 else 4000)
        return
    await ws.send_json(hello)
    try:
        while True:
            msg = await ws.receive()
            t_recv = time.perf_counter()
            if msg.get("type") == "websocket.disconnect":
                return
            parsed: Chunk | str | dict[str, Any]
            if msg.get("bytes") is not None:
                parsed = parse_binary(msg["bytes"])  # a small JSON header: cheap on the loop
            else:
                parsed = await run_in_threadpool(parse_message, msg.get("text") or "")
            if isinstance(parsed, dict):
                reply = parsed
            elif isinstance(parsed, str):  # "end"
                r = await svc.end_async(stream_id)
                reply = {"type": "ended", "last_seq": r.last_seq, "segments": r.segments}
            else:
                reply = (await svc.append_async(stream_id, *parsed)).message()
            await ws.send_json(reply)
            if svc.sent is not None:  # benchmarks/bench_stream: when the ack left the server
                svc.sent.append((stream_id, int(reply.get("seq", -1)), t_recv,
                                 time.perf_counter()))
            if reply.get("type") == "ended":
                await ws.close()
                return
    except (WebSocketDisconnect, RuntimeError):  # dropped mid-exchange: the client resumes
        return


def parse_binary(frame: bytes) -> Chunk | dict[str, Any]:
    """A binary chunk: uint32 LE header length, the JSON header ``{"seq", "columns"}``, then
    the rows as float64 little-endian, row-major (n x len(columns)); no JSON number parsing.
    Returns the chunk, or the error reply."""
    bad = {"type": "error", "status": "invalid", "errors": [
        {"field": "frame", "message": "not a binary chunk (uint32 header length, JSON header, "
         "float64 rows)", "fix": "see docs/service.md, streaming"}]}
    if len(frame) < 4:
        return bad
    n = int.from_bytes(frame[:4], "little")
    try:
        head = json.loads(frame[4:4 + n])
    except ValueError:
        return bad
    seq, columns = head.get("seq") if isinstance(head, dict) else None, \
        head.get("columns") if isinstance(head, dict) else None
    body = frame[4 + n:]
    if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0 or \
            not isinstance(columns, list) or not columns or \
            not all(isinstance(c, str) for c in columns) or \
            len(body) % (8 * len(columns)) != 0:
        return bad
    return seq, columns, np.frombuffer(body, dtype="<f8").reshape(-1, len(columns))


def parse_message(text: str) -> Chunk | str | dict[str, Any]:
    """One JSON text frame: a chunk, ``"end"``, or the reply (pong, or the error)."""
    try:
        msg = json.loads(text)
    except ValueError:
        return {"type": "error", "status": "invalid", "errors": [
            {"field": "frame", "message": "not JSON", "fix": "send one JSON object per frame"}]}
    if not isinstance(msg, dict):
        return {"type": "error", "status": "invalid", "errors": [
            {"field": "frame", "message": "not an object", "fix": "send a JSON object"}]}
    kind = msg.get("type", "chunk")
    if kind == "end":
        return "end"
    if kind == "ping":
        return {"type": "pong"}
    seq, columns, rows = msg.get("seq"), msg.get("columns"), msg.get("rows")
    if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0 or \
            not isinstance(columns, list) or not all(isinstance(c, str) for c in columns) or \
            not isinstance(rows, list):
        return {"type": "error", "status": "invalid", "seq": seq, "errors": [
            {"field": "frame", "message": "a chunk needs seq (int >= 0), columns (list of "
             "names) and rows (list of lists)", "fix": "see docs/service.md, streaming"}]}
    return seq, columns, rows


def handle_binary(svc: StreamService, stream_id: str, frame: bytes) -> dict[str, Any]:
    """One binary frame -> the reply, blocking (for callers on a thread)."""
    parsed = parse_binary(frame)
    if isinstance(parsed, dict):
        return parsed
    return svc.append(stream_id, *parsed).message()


def handle_message(svc: StreamService, stream_id: str, text: str) -> dict[str, Any]:
    """One JSON text frame -> the reply, blocking (the MQTT bridge, on a thread)."""
    parsed = parse_message(text)
    if isinstance(parsed, dict):
        return parsed
    if isinstance(parsed, str):  # "end"
        r = svc.end(stream_id)
        return {"type": "ended", "last_seq": r.last_seq, "segments": r.segments}
    return svc.append(stream_id, *parsed).message()
