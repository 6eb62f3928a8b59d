"""Live streaming over the WebSocket: a stream dropped mid-chunk and resumed gives exactly the
results of an uninterrupted stream (no loss, no duplicate), and both equal the whole-trace
pipeline (segments with warm-up overlap; damage adds up over segments to float rounding)."""

from __future__ import annotations

import concurrent.futures
import json
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from spindlewatch.api.testing import RunningService
from spindlewatch.store import repos
from spindlewatch.traces.trace import Trace

T0 = 1_800_000_000


def machine_with_model(svc: RunningService, name: str, sim_files: dict[str, Path],
                       local: dict[str, Any]) -> int:
    desc = tomllib.loads(sim_files["machine"].read_text())
    mid: int = svc.client.post("/api/v1/machines", json={"name": name, "description": desc}
                               ).json()["id"]
    with svc.state.db.session() as s:  # the model identified from the same file (see e2e)
        repos.add_model(s, mid, local["model"].to_json(), None, {})  # type: ignore[arg-type]
    return mid


def rows_of(trace: Trace) -> tuple[list[str], np.ndarray]:
    cols = trace.columns()
    names = list(cols)
    return names, np.column_stack([cols[c] for c in names])


def url(mid: int, sid: str) -> str:
    return f"/api/v1/machines/{mid}/stream?stream_id={sid}&start_time={T0}"


def send_all(ws: Any, names: list[str], data: np.ndarray, cuts: list[int], first_seq: int,
             ) -> None:
    for k in range(len(cuts) - 1):
        seq = first_seq + k
        ws.send_json({"type": "chunk", "seq": seq, "columns": names,
                      "rows": data[cuts[k]:cuts[k + 1]].tolist()})
        ack = ws.receive_json()
        assert ack["type"] == "ack" and ack["seq"] == seq, ack


def wait_idle(svc: RunningService) -> None:
    assert svc.state.runner.wait_idle(120.0), "stream segment jobs did not finish"


def damage(svc: RunningService, mid: int) -> dict[str, float]:
    d = svc.client.get(f"/api/v1/machines/{mid}/damage").json()
    return {b["bearing"]: b["damage"] for b in d["bearings"]}


def test_dropped_stream_resumes_without_loss_or_duplicate(
        svc: RunningService, sim_files: dict[str, Path], local: dict[str, Any]) -> None:
    names, data = rows_of(local["trace"])
    n = data.shape[0]
    c = svc.client
    # A: uninterrupted, 1 s chunks
    ma = machine_with_model(svc, "stream-a", sim_files, local)
    with c.websocket_connect(url(ma, "a")) as ws:
        hello = ws.receive_json()
        assert hello["type"] == "hello" and hello["last_seq"] == -1
        send_all(ws, names, data, [*range(0, n, 250), n], 0)
        ws.send_json({"type": "end"})
        assert ws.receive_json()["type"] == "ended"
    # B: odd chunk sizes; the connection drops with a chunk sent but not acknowledged
    mb = machine_with_model(svc, "stream-b", sim_files, local)
    cuts = [*range(0, n, 97), n]
    half = len(cuts) // 2
    with c.websocket_connect(url(mb, "b")) as ws:
        ws.receive_json()
        send_all(ws, names, data, cuts[: half + 1], 0)
        ws.send_json({"type": "chunk", "seq": half, "columns": names,
                      "rows": data[cuts[half]:cuts[half + 1]].tolist()})
        # dropped here: no ack read
    with c.websocket_connect(url(mb, "b")) as ws:
        hello = ws.receive_json()
        last = hello["last_seq"]
        assert last in (half - 1, half)
        # a collector unsure what arrived resends the last two chunks: duplicates are ignored
        ws.send_json({"type": "chunk", "seq": last, "columns": names,
                      "rows": data[cuts[last]:cuts[last + 1]].tolist()})
        dup = ws.receive_json()
        # the dropped connection's chunk may still be committed after the hello (its
        # coroutine awaits the group commit): last_seq is then `half`, never anything else
        assert dup["status"] == "duplicate" and dup["last_seq"] in (last, half)
        gap = {"type": "chunk", "seq": half + 5, "columns": names,
               "rows": data[cuts[half + 5]:cuts[half + 6]].tolist()}
        ws.send_json(gap)
        err = ws.receive_json()
        assert err["status"] == "gap" and err["last_seq"] in (last, half)
        assert err["errors"][0]["fix"] == f"resend from seq {err['last_seq'] + 1}"
        send_all(ws, names, data, cuts[last + 1:], last + 1)
        ws.send_json({"type": "end"})
        assert ws.receive_json()["type"] == "ended"
    wait_idle(svc)
    da, db = damage(svc, ma), damage(svc, mb)
    ref = local["res"].damage_total
    assert set(da) == set(db) == set(ref)
    for b in ref:
        assert db[b] == pytest.approx(da[b], rel=1e-12, abs=0)
        # segments of 10 s with 5 s warm-up vs one whole-trace run: float rounding only
        assert da[b] == pytest.approx(ref[b], rel=1e-9)
    with svc.state.db.session() as s:
        from sqlalchemy import func, select

        from spindlewatch.store.models import DamageLedger, TraceRow
        from spindlewatch.traces.io import read_trace

        for mid in (ma, mb):
            rows = s.scalars(select(TraceRow).where(
                TraceRow.machine_id == mid, TraceRow.source == "stream")).all()
            assert sorted(r.segment_index for r in rows) == [0, 1, 2]
            # every sample once, besides the overlaps: the warm-up before, the look-ahead after
            ahead = [int(read_trace(svc.state.blobs.local_path(r.blob_key)).meta
                         ["lookahead_samples"]) for r in rows]
            kept = sum(r.n_samples - r.warmup_samples for r in rows) - sum(ahead)
            assert kept == n
            assert s.scalar(select(func.count()).select_from(DamageLedger).where(
                DamageLedger.machine_id == mid)) == 3 * len(ref)
    # per-bearing 1 s histories identical between the two streams
    name = next(iter(ref))
    ha = c.get(f"/api/v1/machines/{ma}/bearings/{name}/history", params={"quantity": "p"}).json()
    hb = c.get(f"/api/v1/machines/{mb}/bearings/{name}/history", params={"quantity": "p"}).json()
    assert ha["series"]["t"] == hb["series"]["t"]
    assert np.allclose(ha["series"]["mean"], hb["series"]["mean"], rtol=1e-12, atol=0)


def test_invalid_chunk_is_refused_and_not_stored(svc: RunningService,
                                                 sim_files: dict[str, Path],
                                                 local: dict[str, Any]) -> None:
    names, data = rows_of(local["trace"])
    mid = machine_with_model(svc, "stream-bad", sim_files, local)
    with svc.client.websocket_connect(url(mid, "bad")) as ws:
        ws.receive_json()
        bad = data[:50].copy()
        bad[10, 1] = np.nan
        # Python's json writes NaN (a JavaScript collector would too, or null)
        ws.send_text(json.dumps({"type": "chunk", "seq": 0, "columns": names,
                                 "rows": bad.tolist()}))
        r = ws.receive_json()
        assert r["status"] == "invalid" and r["last_seq"] == -1
        assert any(e["field"].startswith("rows[10]") for e in r["errors"]), r
        ws.send_json({"type": "chunk", "seq": 0, "columns": names[::-1],
                      "rows": data[:50].tolist()})
        assert ws.receive_json()["status"] == "invalid"
        send_all(ws, names, data, [0, 50], 0)
        back = data[50:60].copy()
        back[:, 0] -= 1.0  # time going backwards across the chunk boundary
        ws.send_json({"type": "chunk", "seq": 1, "columns": names, "rows": back.tolist()})
        r = ws.receive_json()
        assert r["status"] == "invalid" and r["errors"][0]["field"] == "rows[0].time_s"
    with svc.state.db.session() as s:
        from spindlewatch.store.models import StreamRow

        assert s.get_one(StreamRow, "bad").last_seq == 0


def binary_chunk(seq: int, names: list[str], rows: np.ndarray) -> bytes:
    head = json.dumps({"seq": seq, "columns": names}).encode()
    return len(head).to_bytes(4, "little") + head + np.ascontiguousarray(
        rows, dtype="<f8").tobytes()


def test_binary_frames_give_the_same_results(svc: RunningService, sim_files: dict[str, Path],
                                             local: dict[str, Any]) -> None:
    names, data = rows_of(local["trace"])
    n = data.shape[0]
    mid = machine_with_model(svc, "stream-bin", sim_files, local)
    cuts = [*range(0, n, 300), n]
    with svc.client.websocket_connect(url(mid, "bin")) as ws:
        ws.receive_json()
        ws.send_bytes(b"\x01\x00")
        assert ws.receive_json()["status"] == "invalid"
        for k in range(len(cuts) - 1):
            ws.send_bytes(binary_chunk(k, names, data[cuts[k]:cuts[k + 1]]))
            ack = ws.receive_json()
            assert ack["type"] == "ack" and ack["seq"] == k, ack
        ws.send_json({"type": "end"})
        assert ws.receive_json()["type"] == "ended"
    wait_idle(svc)
    got = damage(svc, mid)
    for b, ref in local["res"].damage_total.items():
        assert got[b] == pytest.approx(ref, rel=1e-9)


def test_recut_adds_nothing_and_background_runs_below_the_api_priority(
        svc: RunningService, sim_files: dict[str, Path], local: dict[str, Any]) -> None:
    """Segments are cut in the cutting process; a second cut of the same stream (a restart's
    ``recover``, or a second cutter) stores no trace twice, and the end cuts only the rest."""
    import os

    from sqlalchemy import func, select

    from spindlewatch.api.services.streams import cut_stream
    from spindlewatch.drive.estimate import WARMUP_SAMPLES
    from spindlewatch.jobs.runner import BACKGROUND_NICE
    from spindlewatch.store.db import sqlite_synchronous
    from spindlewatch.store.models import StreamChunk, TraceRow

    names, data = rows_of(local["trace"])
    n = data.shape[0]
    fs = 250.0
    mid = machine_with_model(svc, "stream-recut", sim_files, local)
    n_two = int(21 * fs)  # past the end of segment 1 (segments of 10 s from t = 0)
    assert n > n_two + 10
    with svc.client.websocket_connect(url(mid, "recut")) as ws:
        ws.receive_json()
        send_all(ws, names, data, [*range(0, n_two, 500), n_two], 0)
        streams = svc.client.app.state.streams  # type: ignore[attr-defined]
        streams.flush()
        with svc.state.db.session() as s:
            segs = sorted(s.scalars(select(TraceRow.segment_index).where(
                TraceRow.stream_id == "recut")).all())
            left = s.scalar(select(func.min(StreamChunk.t_first)).where(
                StreamChunk.stream_id == "recut"))
        assert segs == [0, 1]
        # chunks wholly before segment 2's warm-up are gone, those holding its warm-up rows kept
        # (bound of the cut: warm-up + 2 samples, 1 % margin); chunks of 500 rows
        bound = 20.0 + float(data[0, 0]) - (WARMUP_SAMPLES(fs) + 2) / fs * 1.01
        kept = [float(data[i, 0]) for i in range(0, n_two, 500)
                if data[min(i + 500, n_two) - 1, 0] >= bound]
        assert left == kept[0]
        again = cut_stream(svc.state.db.url, str(svc.state.blobs.root), "recut",
                           streams.segment_s, 3, False)
        assert again["segments"] == [] and again["jobs"] == []
        # the cutting process runs at the background niceness, not at the API's
        pid = next(iter(streams._cut_pool()._processes))
        assert os.getpriority(os.PRIO_PROCESS, pid) == BACKGROUND_NICE
        if svc.state.db.url.startswith("sqlite"):  # and commits without fsync: NORMAL (1);
            # the API, whose commits acknowledge chunks and uploads, stays FULL (2)
            assert streams._cut_pool().submit(sqlite_synchronous, svc.state.db.url
                                              ).result() == 1
            assert sqlite_synchronous(svc.state.db.url) == 2
        send_all(ws, names, data, [*range(n_two, n, 500), n], len(range(0, n_two, 500)))
        ws.send_json({"type": "end"})
        ended = ws.receive_json()
        assert ended["type"] == "ended" and ended["segments"] == [2], ended
    wait_idle(svc)
    with svc.state.db.session() as s:
        segs = sorted(s.scalars(select(TraceRow.segment_index).where(
            TraceRow.stream_id == "recut")).all())
    assert segs == [0, 1, 2]
    got = damage(svc, mid)
    for b, ref in local["res"].damage_total.items():  # same tolerance reason as above
        assert got[b] == pytest.approx(ref, rel=1e-9)


def test_fractional_start_time_is_kept_exactly(svc: RunningService, sim_files: dict[str, Path],
                                               local: dict[str, Any]) -> None:
    """A start time with a fraction of a second is stored exactly (it was rounded to the
    second, shifting every sample by up to 0.5 s): the 1 s histories are the whole-trace
    pipeline bucketed at floor(T0 + 0.37 + t), and segments are cut at whole epoch seconds, so
    no bucket holds rows of two segments."""
    from sqlalchemy import func, select

    from spindlewatch.pipeline import bucket_aggregates
    from spindlewatch.store.models import BearingAgg, TraceRow

    names, data = rows_of(local["trace"])
    n = data.shape[0]
    t0 = T0 + 0.37
    mid = machine_with_model(svc, "stream-frac", sim_files, local)
    with svc.client.websocket_connect(
            f"/api/v1/machines/{mid}/stream?stream_id=frac&start_time={t0!r}") as ws:
        ws.receive_json()
        send_all(ws, names, data, [*range(0, n, 97), n], 0)
        ws.send_json({"type": "end"})
        assert ws.receive_json()["type"] == "ended"
    wait_idle(svc)
    with svc.state.db.session() as s:
        starts = set(s.scalars(select(TraceRow.t_start).where(TraceRow.stream_id == "frac")))
        shared = s.scalar(select(func.count()).select_from(
            select(BearingAgg.bucket_t).where(BearingAgg.machine_id == mid,
                                              BearingAgg.level_s == 1)
            .group_by(BearingAgg.bearing, BearingAgg.bucket_t)
            .having(func.count(func.distinct(BearingAgg.trace_id)) > 1).subquery()))
    assert starts == {t0}  # exactly as given (the float of the query parameter)
    assert shared == 0
    res = local["res"]
    whole = np.floor(t0)
    b = bucket_aggregates(res.time_s + (t0 - whole), {"fr": res.fr_n, "fa": res.fa_n,
                                                      "p": res.p_n}, res.revs, res.damage)
    for i, name in enumerate(res.bearing_names):
        h = svc.client.get(f"/api/v1/machines/{mid}/bearings/{name}/history",
                           params={"quantity": "p", "max_points": 1000}).json()
        assert h["level_s"] == 1
        s_ = h["series"]
        assert np.array_equal(np.asarray(s_["t"]), whole + b.bucket_s)
        # segments with warm-up vs one whole-trace run: float rounding only (as above)
        ref = b.stats["p_sum"][:, i] / b.n
        assert np.allclose(s_["mean"], ref, rtol=1e-9, atol=1e-9 * float(np.abs(ref).max()))
        assert np.array_equal(np.asarray(s_["n"]), b.n)
    got = damage(svc, mid)
    for bname, dref in res.damage_total.items():
        assert got[bname] == pytest.approx(dref, rel=1e-9)


def test_chunks_waiting_for_a_commit_hold_no_server_thread(
        svc: RunningService, sim_files: dict[str, Path], local: dict[str, Any]) -> None:
    """With the database write lock held elsewhere (a slow commit), 48 collectors' chunks wait
    for the group commit: the server still answers a request that needs its thread pool
    (/health runs there; 40 threads), and every chunk is acknowledged once the lock is free.
    Before, each waiting chunk blocked a pool thread, so the pool ran dry and acks (and every
    other request) queued for threads: the p99 tail of the 200-collector benchmark."""
    import asyncio
    import socket
    import sqlite3
    import time

    import httpx
    import websockets
    from sqlalchemy import text

    from spindlewatch.api.cli import _server

    names, data = rows_of(local["trace"])
    mid = machine_with_model(svc, "stream-threads", sim_files, local)
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    server, thread = _server(svc.state, "127.0.0.1", port)
    n_col = 48
    hdr = {"Authorization": f"Bearer {svc.admin_key}"}
    url_ = f"ws://127.0.0.1:{port}/api/v1/machines/{mid}/stream?start_time={T0}&stream_id="
    db_url = svc.state.db.url

    def hold_lock() -> Any:  # another writer in the middle of a transaction
        if db_url.startswith("sqlite"):
            con = sqlite3.connect(db_url.split("///", 1)[1], timeout=30, isolation_level=None)
            con.execute("BEGIN IMMEDIATE")
            return con
        conn = svc.state.db.engine.connect()
        conn.execute(text("SELECT id FROM streams WHERE id LIKE 'th-%' FOR UPDATE"))
        return conn

    async def run() -> tuple[float, list[dict[str, Any]]]:
        wss = [await websockets.connect(url_ + f"th-{i}", additional_headers=hdr)
               for i in range(n_col)]
        for ws in wss:
            assert json.loads(await ws.recv())["type"] == "hello"
        lock = hold_lock()
        try:
            for ws in wss:
                await ws.send(binary_chunk(0, names, data[:250]))
            await asyncio.sleep(1.0)  # every chunk is at the server, waiting for the commit
            async with httpx.AsyncClient(timeout=20.0) as hc:
                q0 = time.perf_counter()
                r = await hc.get(f"http://127.0.0.1:{port}/api/v1/health")
                health_s = time.perf_counter() - q0
            assert r.status_code == 200
        finally:
            lock.rollback()
            lock.close()
        acks = [json.loads(await asyncio.wait_for(ws.recv(), 30)) for ws in wss]
        for ws in wss:
            await ws.close()
        return health_s, acks

    try:
        # a loop of its own in a fresh thread: the session's Playwright fixture keeps an event
        # loop running in the main thread once the browser tests have run
        with concurrent.futures.ThreadPoolExecutor(1) as pool:
            health_s, acks = pool.submit(asyncio.run, run()).result()
    finally:
        server.should_exit = True
        thread.join(timeout=10)
    # the lock is released only after /health answered: 20 s (its timeout) if threads ran out;
    # 5 s leaves room for a loaded machine
    assert health_s < 5.0, health_s
    assert [a["status"] for a in acks] == ["ack"] * n_col


def test_segment_waits_for_the_lookahead_samples(svc: RunningService, sim_files: dict[str, Path],
                                                 local: dict[str, Any]) -> None:
    """The estimate at a segment's last samples reads l = model_lookahead_samples later ones
    (time-aligned differences): the segment is cut only when they have arrived, stores them
    after its end (dropped by the pipeline) and the warm-up of ITS model before its start."""
    from sqlalchemy import select

    from spindlewatch.drive.estimate import model_lookahead_samples, model_warmup_samples
    from spindlewatch.store.models import TraceRow
    from spindlewatch.traces.io import read_trace

    names, data = rows_of(local["trace"])
    n = data.shape[0]
    look = model_lookahead_samples(local["model"])
    warm = model_warmup_samples(local["model"], local["fs"])
    assert look >= 1  # the example model reads ahead (transfer stage), else nothing to test
    i_b = int(np.searchsorted(data[:, 0], 10.0))  # first sample of segment 1
    mid = machine_with_model(svc, "stream-ahead", sim_files, local)
    streams = svc.client.app.state.streams  # type: ignore[attr-defined]

    def segments() -> list[TraceRow]:
        streams.flush()
        with svc.state.db.session() as s:
            return list(s.scalars(select(TraceRow).where(TraceRow.stream_id == "ahead")
                                  .order_by(TraceRow.segment_index)))

    with svc.client.websocket_connect(url(mid, "ahead")) as ws:
        ws.receive_json()
        send_all(ws, names, data, [0, 1000, 2000, i_b + look - 1], 0)
        assert segments() == []  # one look-ahead sample short
        send_all(ws, names, data, [i_b + look - 1, i_b + look, 2 * i_b + look - 1], 3)
        got = segments()
        assert [r.segment_index for r in got] == [0]
        seg0 = read_trace(svc.state.blobs.local_path(got[0].blob_key))
        assert got[0].warmup_samples == 0 and seg0.meta["lookahead_samples"] == look
        assert np.array_equal(seg0.time_s, data[:i_b + look, 0])
        send_all(ws, names, data, [2 * i_b + look - 1, n], 5)
        ws.send_json({"type": "end"})
        assert ws.receive_json()["type"] == "ended"
    wait_idle(svc)
    got = segments()
    seg1 = read_trace(svc.state.blobs.local_path(got[1].blob_key))
    assert got[1].warmup_samples == min(warm, i_b)  # the model's, not the 60 s bound
    assert seg1.meta["lookahead_samples"] == look
    last = read_trace(svc.state.blobs.local_path(got[-1].blob_key))
    assert last.meta["lookahead_samples"] == 0  # the stream's end is the whole trace's end
    for b, ref in damage(svc, mid).items():  # same tolerance reason as above
        assert ref == pytest.approx(local["res"].damage_total[b], rel=1e-9)
