"""Service figures on this machine (SQLite in WAL/FULL, in-process Dask, real uvicorn on loopback).

1. Upload -> results for a 1-hour 3-axis 250 Hz process trace (900 000 rows): Parquet and CSV.
   The trace is 60 s of the simulator's test workpiece tiled to 1 h (throughput, not physics).
   Timed from the first byte of the POST to the job being done (results queryable).
2. Live streaming: N collectors (a separate process) on loopback WebSockets, each sending 1 s
   chunks (250 rows) in real time for T seconds at its own phase within the second;
   acknowledgement latency (send -> ack, i.e. durable write) p50/p95/p99/max, lost and
   duplicated chunks, the 1-min load average before/after (binary frames;
   SPINDLEWATCH_BENCH_FRAMES=json for JSON rows). Defaults N=200, T=60 s (the issue's bar);
   SPINDLEWATCH_BENCH_COLLECTORS=50,100,200 measures the curve, one run per count;
   SPINDLEWATCH_BENCH_STREAM_S changes T. The service runs its jobs in worker processes (as
   `serve` with SPINDLEWATCH_DASK_PROCESSES=true; SPINDLEWATCH_BENCH_THREADS=1 for threads).
3. History query p95 (GET .../bearings/{b}/history, 2000 points) over a year of one bearing:
   60 s and 3600 s rollups for 365 days and 1 s rows for the last 30 days (2.6 M rows; the 1 s
   level is only read for ranges under 4.4 h), random ranges from 10 min to a year.

Run: ``.venv/bin/python -m benchmarks service`` (SPINDLEWATCH_BENCH_PARTS=upload,stream,history
selects parts).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import socket
import tempfile
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
FS = 250.0
BINARY = os.environ.get("SPINDLEWATCH_BENCH_FRAMES", "binary") == "binary"


@contextlib.contextmanager
def running_service(tmp: Path) -> Iterator[tuple[Any, Any, int, str]]:
    """The service of :func:`_service` on a free loopback port: (state, server, port, admin
    key); the server, its job runner and the database are shut down on exit."""
    with socket.socket() as sock:  # a free loopback port
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    state, server, thread, key = _service(tmp, port)
    try:
        yield state, server, port, key
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        state.runner.close()
        state.db.dispose()


def _service(tmp: Path, port: int) -> tuple[Any, Any, Any, str]:
    from spindlewatch.api.app import build_state
    from spindlewatch.api.cli import _server
    from spindlewatch.api.security import create_key
    from spindlewatch.settings import Settings

    # as `serve` is run for many collectors: job workers in their own (lower-priority) processes
    # (SPINDLEWATCH_DASK_PROCESSES=true); SPINDLEWATCH_BENCH_THREADS=1 for the in-process threads
    procs = os.environ.get("SPINDLEWATCH_BENCH_THREADS", "0") != "1"
    settings = Settings(data_dir=tmp / "data", frontend_dir=tmp / "none", port=port,
                        dask_processes=procs,
                        dask_workers=int(os.environ.get("SPINDLEWATCH_BENCH_WORKERS", "1")))
    state = build_state(settings)
    with state.db.session() as s:
        _, key = create_key(s, "bench", "admin", created_by="bench")
    state.runner.start()
    server, thread = _server(state, "127.0.0.1", port)
    return state, server, thread, key


def _machine_with_model(c: Any, name: str) -> tuple[int, Any, Any]:
    from spindlewatch.drive.identify import identify
    from spindlewatch.machine import MachineDescription
    from spindlewatch.simulate.plant_config import load_plant
    from spindlewatch.simulate.scenarios import run_scenario

    desc = tomllib.loads((REPO / "examples" / "dmc850v.toml").read_text())
    mid = c.post("/api/v1/machines", json={"name": name, "description": desc}).json()["id"]
    m = MachineDescription.load(REPO / "examples" / "dmc850v.toml")
    plant = load_plant(REPO / "examples" / "dmc850v.plant.toml")
    model = identify(run_scenario("identification", m, plant, seed=1), m).model
    proc = run_scenario("test-workpiece", m, plant, seed=2, duration_s=60.0)
    return mid, model, proc


def _add_model(state: Any, mid: int, model: Any) -> None:
    from spindlewatch.store import repos

    with state.db.session() as s:
        repos.add_model(s, mid, model.to_json(), None, {})


def _tiled(proc: Any, seconds: float) -> Any:
    from spindlewatch.traces.trace import AxisTrace, Trace

    n = int(seconds * FS)
    reps = -(-n // proc.n)

    def tile(x: np.ndarray) -> np.ndarray:
        return np.tile(x, reps)[:n].copy()

    axes = {a: AxisTrace(tile(ax.torque_nm), tile(ax.pos_mm), tile(ax.pos_set_mm))
            for a, ax in proc.axes.items()}
    tool = None if proc.tool_length_mm is None else tile(proc.tool_length_mm)
    return Trace(np.arange(n) / FS, axes, tile(proc.spindle_rpm), tool)


def bench_upload(c: Any, state: Any, mid: int, trace: Any, tmp: Path) -> None:
    """Upload -> results of the 1 h trace: raw body (Parquet, CSV), then the same files as a
    multipart/form-data form (``curl -F file=@...``); the 1-min load average with each row."""
    from spindlewatch.traces.io import write_trace

    params = {"kind": "process", "torque_signal": "actual", "position_side": "load"}
    for body, fmt, ctype in (("raw", "parquet", "application/vnd.apache.parquet"),
                             ("raw", "csv", "text/csv"),
                             ("form", "parquet", "application/vnd.apache.parquet"),
                             ("form", "csv", "text/csv")):
        path = tmp / f"hour.{fmt}"
        if not path.exists():
            write_trace(trace, path)
        size = path.stat().st_size
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        with open(path, "rb") as f:
            if body == "raw":
                r = c.post(f"/api/v1/machines/{mid}/traces", content=f, params=params,
                           headers={"content-type": ctype})
            else:  # httpx streams the file object into the multipart body
                r = c.post(f"/api/v1/machines/{mid}/traces", data=params,
                           files={"file": (path.name, f, ctype)})
        r.raise_for_status()
        t_upload = time.perf_counter() - t0
        jid = r.json()["job_id"]
        while c.get(f"/api/v1/jobs/{jid}").json()["status"] in ("queued", "running"):
            time.sleep(0.02)
        t_done = time.perf_counter() - t0
        j = c.get(f"/api/v1/jobs/{jid}").json()
        print(f"upload->results 1 h 3-axis 250 Hz ({trace.n} rows) {fmt:7s} {body:4s} "
              f"{size / 1e6:6.1f} MB: {t_done:5.2f} s (202 after {t_upload:5.2f} s, job "
              f"{j['run_seconds']:.2f} s, {j['status']}); load average {load0:.1f} -> "
              f"{os.getloadavg()[0]:.1f}", flush=True)


async def _collector(port: int, key: str, mid: int, sid: str, names: list[str],
                     data: np.ndarray, seconds: int, lat: list[float]) -> tuple[int, int]:
    import websockets

    url = f"ws://127.0.0.1:{port}/api/v1/machines/{mid}/stream?stream_id={sid}&start_time=1.8e9"
    async with websockets.connect(url, additional_headers={"Authorization": f"Bearer {key}"},
                                  max_size=2**24) as ws:
        hello = json.loads(await ws.recv())
        assert hello["type"] == "hello", hello
        # collectors are not phase-locked: each starts at its own offset within the second
        start = time.perf_counter() + (int(sid.rsplit("-", 1)[1]) * 0.618034) % 1.0
        acked = 0
        for k in range(seconds):
            await asyncio.sleep(max(0.0, start + k + 1 - time.perf_counter()))
            rows = data[k * 250:(k + 1) * 250]
            t0 = time.perf_counter()
            if BINARY:
                head = json.dumps({"seq": k, "columns": names}).encode()
                await ws.send(len(head).to_bytes(4, "little") + head
                              + np.ascontiguousarray(rows, dtype="<f8").tobytes())
            else:
                await ws.send(json.dumps({"type": "chunk", "seq": k, "columns": names,
                                          "rows": rows.tolist()}))
            ack = json.loads(await ws.recv())
            lat.append(time.perf_counter() - t0)
            if ack.get("type") == "ack" and ack["seq"] == k:
                acked += 1
        await ws.send(json.dumps({"type": "end"}))
        await ws.recv()
        return acked, hello["last_seq"]


def _collectors_proc(port: int, key: str, mid: int, n_col: int, secs: int, names: list[str],
                     data_path: str, out: Any, prefix: str) -> None:
    """The collectors, in their own process (the server's GIL is not shared with them)."""
    data = np.load(data_path)
    lat: list[float] = []

    async def main() -> list[tuple[int, int]]:
        return await asyncio.gather(*[_collector(port, key, mid, f"{prefix}-{i}", names, data,
                                                 secs, lat) for i in range(n_col)])

    res = asyncio.run(main())
    out.put((res, lat))


def bench_stream(state: Any, port: int, key: str, mid: int, trace: Any, tmp: Path,
                 n_col: int) -> None:
    import multiprocessing as mp

    from sqlalchemy import func, select

    from spindlewatch.store.models import StreamRow

    secs = int(os.environ.get("SPINDLEWATCH_BENCH_STREAM_S", "60"))
    load0 = os.getloadavg()
    cols = trace.columns()
    names = list(cols)
    data = np.column_stack([cols[c] for c in names])[: secs * 250]
    np.save(tmp / "stream.npy", data)
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    t0 = time.perf_counter()
    p = ctx.Process(target=_collectors_proc, args=(port, key, mid, n_col, secs, names,
                                                   str(tmp / "stream.npy"), out, f"b{mid}"))
    p.start()
    res, lat = out.get(timeout=secs + 600)
    p.join(30)
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()
    with state.db.session() as s:
        seqs = s.scalars(select(StreamRow.last_seq).where(StreamRow.machine_id == mid)).all()
        samples = s.scalar(select(func.sum(StreamRow.samples)).where(StreamRow.machine_id == mid))
    lost = sum(secs - a for a, _ in res)
    ok_seq = sum(1 for q in seqs if q == secs - 1)
    arr = np.array(lat) * 1e3
    print(f"streaming {n_col} collectors x {secs} s at 250 Hz (1 s chunks, "
          f"{'binary' if BINARY else 'JSON'} frames) on loopback: "
          f"ack latency p50 {np.percentile(arr, 50):.0f} ms, p95 {np.percentile(arr, 95):.0f} ms,"
          f" p99 {np.percentile(arr, 99):.0f} ms, max {arr.max():.0f} ms; {lost} chunks "
          f"unacknowledged, {ok_seq}/{n_col} streams complete, {samples} samples stored "
          f"(expected {n_col * secs * 250}); wall {wall:.1f} s; load average 1 min "
          f"{load0[0]:.1f} before, {load1[0]:.1f} after", flush=True)
    t_idle = time.perf_counter()
    state.runner.wait_idle(900)
    print(f"  segment jobs of that run all done {time.perf_counter() - t_idle:.1f} s after the "
          "last ack", flush=True)


def bench_history(c: Any, state: Any, mid: int) -> None:
    from spindlewatch.store.models import TraceRow

    rng = np.random.default_rng(0)
    end = 1_800_000_000 - 1_800_000_000 % 3600
    start = end - 365 * 86400
    with state.db.session() as s:
        tr = TraceRow(machine_id=mid, kind="process", blob_key="-", sha256="-", n_samples=0,
                      fs_hz=FS, t_start=float(start), duration_s=0.0, torque_signal="actual",
                      position_side="load")
        s.add(tr)
        s.flush()
        tid = tr.id
    t_ins = time.perf_counter()
    total = 0
    cols = ["machine_id", "bearing", "level_s", "bucket_t", "trace_id", "n",
            *(f"{q}_{x}" for q in ("fr", "fa", "p") for x in ("sum", "sumsq", "min", "max")),
            "revs", "damage"]
    sql = (f"INSERT INTO bearing_agg ({', '.join(cols)}) "
           f"VALUES ({', '.join('?' * len(cols))})")  # bulk load through the driver (SQLite)
    for level, t_from in ((3600, start), (60, start), (1, end - 30 * 86400)):
        keys = np.arange(t_from, end, level, dtype=np.int64)
        for lo in range(0, keys.size, 200_000):
            k = keys[lo:lo + 200_000]
            nn = int(level * FS)
            b = rng.gamma(2.0, 400.0, k.size)
            stats = np.column_stack([b * nn, b * b * nn, 0.5 * b, 1.5 * b,
                                     0.3 * b * nn, 0.09 * b * b * nn, 0 * b, b,
                                     1.1 * b * nn, 1.21 * b * b * nn, 0.5 * b, 1.7 * b,
                                     np.full(k.size, 100.0 * level),
                                     np.full(k.size, 1e-9 * level)]).tolist()
            rows = [(mid, "B1", level, int(t), tid, nn, *st)
                    for t, st in zip(k.tolist(), stats, strict=True)]
            with state.db.engine.begin() as conn:
                conn.exec_driver_sql(sql, rows)
            total += k.size
    print(f"history: inserted {total} aggregate rows in {time.perf_counter() - t_ins:.0f} s",
          flush=True)
    spans = [600, 3600, 86400, 7 * 86400, 30 * 86400, 365 * 86400]
    times: dict[int, list[float]] = {sp: [] for sp in spans}
    load0 = os.getloadavg()[0]
    for i in range(240):
        sp = spans[i % len(spans)]
        t0q = float(rng.uniform(start, end - sp)) if sp < 365 * 86400 else float(start)
        if sp <= 16000:  # fine zooms land where the 1 s level exists
            t0q = float(rng.uniform(end - 30 * 86400, end - sp))
        q0 = time.perf_counter()
        r = c.get(f"/api/v1/machines/{mid}/bearings/B1/history",
                  params={"quantity": "p", "start": t0q, "end": t0q + sp, "max_points": 2000})
        times[sp].append(time.perf_counter() - q0)
        assert r.status_code == 200 and len(r.json()["series"]["t"]) <= 2000, r.text[:300]
    allt = np.concatenate([np.array(v) for v in times.values()]) * 1e3
    per = ", ".join(f"{sp // 60 if sp < 86400 else sp // 86400}{'min' if sp < 86400 else 'd'}"
                    f" {np.percentile(np.array(v) * 1e3, 95):.0f}" for sp, v in times.items())
    print(f"history query (HTTP, <= 2000 points) p95 {np.percentile(allt, 95):.0f} ms, "
          f"p50 {np.percentile(allt, 50):.0f} ms over {allt.size} queries; p95 by span [ms]: "
          f"{per}; load average {load0:.1f} -> {os.getloadavg()[0]:.1f}", flush=True)


def main() -> None:
    import httpx

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        with (running_service(tmp) as (state, _, port, key),
              httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=600.0,
                           headers={"Authorization": f"Bearer {key}"}) as c):
            parts = os.environ.get("SPINDLEWATCH_BENCH_PARTS", "upload,stream,history")
            mid, model, proc = _machine_with_model(c, "bench-upload")
            _add_model(state, mid, model)
            if "upload" in parts:
                bench_upload(c, state, mid, _tiled(proc, 3600.0), tmp)
            # "50,100,200" measures the curve collectors -> ack latency, one run each
            counts = os.environ.get("SPINDLEWATCH_BENCH_COLLECTORS", "200")
            for n_col in ([int(x) for x in counts.split(",")] if "stream" in parts else []):
                sid = c.post("/api/v1/machines", json={
                    "name": f"bench-stream-{n_col}",
                    "description": tomllib.loads((REPO / "examples" / "dmc850v.toml")
                                                 .read_text())}).json()["id"]
                _add_model(state, sid, model)
                bench_stream(state, port, key, sid, _tiled(proc, 120.0), tmp, n_col)
            hid = c.post("/api/v1/machines", json={
                "name": "bench-history",
                "description": tomllib.loads((REPO / "examples" / "dmc850v.toml")
                                             .read_text())}).json()["id"]
            if "history" in parts:
                bench_history(c, state, hid)


if __name__ == "__main__":
    main()
