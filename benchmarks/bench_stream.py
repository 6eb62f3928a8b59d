"""Live streaming, where the acknowledgement time goes (issue 5 bar: 200 collectors x 60 s at
250 Hz on loopback, zero loss, ack p99 <= 250 ms).

The service of ``bench_service`` (SQLite WAL, FULL commits for acks, real uvicorn on 127.0.0.1,
job workers as niced processes, as ``serve`` runs them on a multi-core machine); N collectors
in their own process send 1 s binary chunks (250 rows) in real time, each at its own phase
within the second. Per chunk, from clocks shared by both processes (``time.perf_counter`` is
CLOCK_MONOTONIC):

- ``pre``:   client send -> chunk handed to the group-commit writer (loopback, event loop, parse);
- ``queue``: -> the writer starts the batch holding it (the writer was busy with the previous one);
- ``exec``:  the batch's statements (validation, SELECT/INSERT/UPDATE, incl. any wait for the
  SQLite write lock held by a job or the cutter);
- ``commit``: COMMIT = the fsync (and the WAL checkpoint when one is due);
- ``wake``:  -> the ack written to the socket by the server (wake-up of the coroutine, send);
- ``post``:  -> the ack read by the client (loopback, the collectors' own event loop).

Printed: ack p50/p95/p99/max over all chunks (as the collectors see it; and as the server
does: WebSocket frame received -> ack written) and separately for the first 2 s, the middle and
the last 2 s (streams opening/ending), the mean of each part over all chunks and over the
slowest 1 %, batch sizes, the event-loop lag (a 10 ms sleep's overshoot on the server loop), the
1-min load average before/after, and when the segment-job backlog was done.

Run: ``.venv/bin/python -m benchmarks stream`` (SPINDLEWATCH_BENCH_COLLECTORS, default 200;
SPINDLEWATCH_BENCH_STREAM_S, default 60).
"""

from __future__ import annotations

import asyncio
import json
import os
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.bench_service import (
    REPO,
    _add_model,
    _machine_with_model,
    _tiled,
    running_service,
)

Record = tuple[str, int, float, float]  # stream id, seq (-1: the end), t sent, latency [s]


async def _collector(port: int, key: str, mid: int, sid: str, names: list[str],
                     data: np.ndarray, seconds: int, rec: list[Record]) -> None:
    import websockets

    url = f"ws://127.0.0.1:{port}/api/v1/machines/{mid}/stream?stream_id={sid}&start_time=1.8e9"
    async with websockets.connect(url, additional_headers={"Authorization": f"Bearer {key}"},
                                  max_size=2**24) as ws:
        assert json.loads(await ws.recv())["type"] == "hello"
        start = time.perf_counter() + (int(sid.rsplit("-", 1)[1]) * 0.618034) % 1.0
        for k in range(seconds):
            await asyncio.sleep(max(0.0, start + k + 1 - time.perf_counter()))
            head = json.dumps({"seq": k, "columns": names}).encode()
            frame = len(head).to_bytes(4, "little") + head + np.ascontiguousarray(
                data[k * 250:(k + 1) * 250], dtype="<f8").tobytes()
            t0 = time.perf_counter()
            await ws.send(frame)
            ack = json.loads(await ws.recv())
            if ack.get("type") == "ack" and ack["seq"] == k:
                rec.append((sid, k, t0, time.perf_counter() - t0))
        t0 = time.perf_counter()
        await ws.send(json.dumps({"type": "end"}))
        await ws.recv()
        rec.append((sid, -1, t0, time.perf_counter() - t0))


def _collectors_proc(port: int, key: str, mid: int, n_col: int, secs: int, names: list[str],
                     data_path: str, out: Any) -> None:
    data = np.load(data_path)
    rec: list[Record] = []

    async def main() -> None:
        await asyncio.gather(*[_collector(port, key, mid, f"c-{i}", names, data, secs, rec)
                               for i in range(n_col)])

    asyncio.run(main())
    out.put((rec, time.process_time()))


def _pct(a: np.ndarray) -> str:
    if a.size == 0:
        return "-"
    p50, p95, p99 = np.percentile(a, [50, 95, 99])
    return f"p50 {p50:.0f} p95 {p95:.0f} p99 {p99:.0f} max {a.max():.0f} ms"


def report(rec: list[Record], timings: list[tuple[str, int, float, float, float, float]],
           sent: list[tuple[str, int, float, float]], lag: list[float], secs: int) -> None:
    """Print the figures of one run (module doc)."""
    chunks = [r for r in rec if r[1] >= 0]
    lat = np.array([r[3] for r in chunks]) * 1e3
    k = np.array([r[1] for r in chunks])
    print(f"  ack all: {_pct(lat)}; first 2 s {_pct(lat[k < 2])}; middle "
          f"{_pct(lat[(k >= 2) & (k < secs - 2)])}; last 2 s {_pct(lat[k >= secs - 2])}")
    ends = np.array([r[3] for r in rec if r[1] < 0]) * 1e3
    print(f"  end (last segment cut): {_pct(ends)}")
    srv = {(t[0], t[1]): t[2:] for t in timings}
    out = {(t[0], t[1]): t[3] for t in sent}
    if sent:  # the server's own view: frame received -> ack written
        own = np.array([t[3] - t[2] for t in sent if t[1] >= 0]) * 1e3
        print(f"  server-side (frame received -> ack written): {_pct(own)}")
    parts = []
    for sid, seq, t0, dt in chunks:
        t_put, t_batch, t_exec, t_commit = srv[(sid, seq)]
        t_sent = out.get((sid, seq), t_commit)
        parts.append((t_put - t0, t_batch - t_put, t_exec - t_batch, t_commit - t_exec,
                      t_sent - t_commit, t0 + dt - t_sent))
    arr = np.array(parts) * 1e3
    worst = np.argsort(lat)[-max(lat.size // 100, 1):]
    names = ("pre", "queue", "exec", "commit", "wake", "post")
    print("  mean [ms] over all chunks: " + ", ".join(
        f"{n} {arr[:, i].mean():.1f}" for i, n in enumerate(names)))
    print("  mean [ms] over the slowest 1 %: " + ", ".join(
        f"{n} {arr[worst, i].mean():.1f}" for i, n in enumerate(names)))
    batches: dict[float, int] = {}
    for t in timings:
        batches[t[3]] = batches.get(t[3], 0) + 1
    sizes = np.array(list(batches.values()))
    lg = np.array(lag) * 1e3
    print(f"  {sizes.size} group commits, chunks per commit mean {sizes.mean():.1f} max "
          f"{sizes.max()}; event-loop lag p99 {np.percentile(lg, 99):.1f} ms, max "
          f"{lg.max():.0f} ms")


def main() -> None:
    import multiprocessing as mp

    import httpx

    n_col = int(os.environ.get("SPINDLEWATCH_BENCH_COLLECTORS", "200"))
    secs = int(os.environ.get("SPINDLEWATCH_BENCH_STREAM_S", "60"))
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        with running_service(tmp) as (state, server, port, key):
            svc = server.config.app.state.streams
            svc.timings = []
            svc.sent = []
            lag: list[float] = []

            async def monitor() -> None:
                while True:
                    t = time.perf_counter()
                    await asyncio.sleep(0.01)
                    lag.append(time.perf_counter() - t - 0.01)

            asyncio.run_coroutine_threadsafe(monitor(), server.servers[0].get_loop())
            with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=600.0,
                              headers={"Authorization": f"Bearer {key}"}) as c:
                _, model, proc = _machine_with_model(c, "bench-model")
                desc = tomllib.loads((REPO / "examples" / "dmc850v.toml").read_text())
                mid = c.post("/api/v1/machines", json={"name": "bench-stream",
                                                       "description": desc}).json()["id"]
                _add_model(state, mid, model)
                tr = _tiled(proc, float(secs))
                cols = tr.columns()
                names = list(cols)
                np.save(tmp / "stream.npy", np.column_stack([cols[n] for n in names]))
                ctx = mp.get_context("spawn")
                out = ctx.Queue()
                lag.clear()
                load0 = os.getloadavg()[0]
                t0 = time.perf_counter()
                p = ctx.Process(target=_collectors_proc, args=(
                    port, key, mid, n_col, secs, names, str(tmp / "stream.npy"), out))
                p.start()
                rec, client_cpu = out.get(timeout=secs + 900)
                p.join(30)
                wall = time.perf_counter() - t0
                load1 = os.getloadavg()[0]
                acked = sum(1 for r in rec if r[1] >= 0)
                print(f"streaming {n_col} collectors x {secs} s, 250 Hz, 1 s binary chunks, "
                      f"loopback: {n_col * secs - acked} of {n_col * secs} chunks "
                      f"unacknowledged; wall {wall:.1f} s; load average (1 min) {load0:.1f} "
                      f"before, {load1:.1f} after; the collectors' process used "
                      f"{client_cpu:.0f} s of CPU", flush=True)
                report(rec, list(svc.timings), list(svc.sent), list(lag), secs)
                t_idle = time.perf_counter()
                done = state.runner.wait_idle(600)
                print(f"  segment jobs {'all done' if done else 'NOT done'} "
                      f"{time.perf_counter() - t_idle:.0f} s after the last ack", flush=True)


if __name__ == "__main__":
    main()
