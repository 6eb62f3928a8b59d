"""``spindlewatch serve | demo | mqtt-bridge``: the service from the command line.

- ``serve``: API + job runner (+ the dashboard in ``frontend/`` if present) with the settings
  from SPINDLEWATCH_* (see ``spindlewatch.settings``); local Dask workers as processes on a
  multi-core machine unless SPINDLEWATCH_DASK_PROCESSES says otherwise (:func:`serve_settings`).
- ``demo`` (what ``make run`` calls): SQLite under ./data, in-process Dask, a demo machine from
  examples/dmc850v.toml, an identification and a process trace simulated and uploaded through the
  API, served on http://127.0.0.1:8000.
- ``mqtt-bridge``: subscribes spindlewatch/{machine}/trace on the broker (see ``api.mqtt``).
"""

from __future__ import annotations

import argparse
import asyncio
import io
import os
import sys
import threading
import time
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from spindlewatch.settings import Settings

REPO = Path(__file__).resolve().parents[3]
DEMO_MACHINE = "dmc850v-demo"


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("serve", help="run the API, the job runner and the dashboard")
    p.add_argument("--host", default=None, help="listen address (default SPINDLEWATCH_HOST)")
    p.add_argument("--port", type=int, default=None, help="port (default SPINDLEWATCH_PORT)")
    p.set_defaults(func=run_serve)
    d = subparsers.add_parser("demo", help="embedded demo: SQLite, simulator data, serve :8000")
    d.add_argument("--port", type=int, default=None, help="port (default 8000)")
    d.add_argument("--process-s", type=float, default=60.0,
                   help="length of the simulated process trace [s] (default 60)")
    d.add_argument("--no-serve", action="store_true",
                   help="ingest the demo data, wait for the jobs, then exit")
    d.set_defaults(func=run_demo)
    m = subparsers.add_parser("mqtt-bridge", help="subscribe spindlewatch/{machine}/trace")
    m.set_defaults(func=run_mqtt_bridge)


def serve_settings(settings: Settings, environ: Mapping[str, str], cores: int) -> Settings:
    """``serve`` runs the local Dask workers as processes when the machine has more than one
    core and SPINDLEWATCH_DASK_PROCESSES is not set: segment jobs are CPU-heavy numpy/numba
    work, and as threads of the API process they share its GIL with the WebSocket loop and the
    group commit that acknowledge stream chunks (tests and ``demo`` keep threads: faster to
    start)."""
    if "SPINDLEWATCH_DASK_PROCESSES" in environ or settings.dask_scheduler or cores < 2:
        return settings
    return settings.model_copy(update={"dask_processes": True})


def run_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from spindlewatch.api.app import create_app

    settings = serve_settings(Settings(), os.environ, os.cpu_count() or 1)
    host = args.host or settings.host
    port = args.port or settings.port
    print(f"SpindleWatch API on http://{host}:{port} (docs /docs; data {settings.db_url})",
          flush=True)
    uvicorn.run(create_app(settings), host=host, port=port, log_level="warning")
    return 0


def _server(state: Any, host: str, port: int) -> tuple[Any, threading.Thread]:
    import uvicorn

    from spindlewatch.api.app import create_app

    config = uvicorn.Config(create_app(state=state), host=host, port=port, log_level="warning")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, name="uvicorn", daemon=True)
    thread.start()
    while not server.started:
        if not thread.is_alive():
            raise SystemExit(f"could not start the server on {host}:{port} (port in use?)")
        time.sleep(0.05)
    return server, thread


def run_demo(args: argparse.Namespace) -> int:
    """Demo machine + simulated data through the real upload path, then serve."""
    import httpx

    from spindlewatch.api import security
    from spindlewatch.api.app import build_state

    settings = Settings()
    host, port = settings.host, args.port or settings.port
    t_start = time.monotonic()
    print(f"SpindleWatch demo: data in {settings.data_dir.resolve()} ({settings.db_url})",
          flush=True)
    state = build_state(settings)
    # first start: user 'admin' with a random password printed once (issue 6); the loader
    # below uses a short-lived admin key, revoked as soon as the demo data is in
    security.bootstrap_admin(state.db, settings, url=f"http://{host}:{port}/")
    with state.db.session() as s:
        loader, token = security.create_key(s, "demo-loader", "admin", created_by="demo")
    state.runner.start()
    server, thread = _server(state, host, port)
    base = f"http://{host}:{port}"
    try:
        with httpx.Client(base_url=base, timeout=120.0,
                          headers={"Authorization": f"Bearer {token}"}) as c:
            mid = _demo_machine(c)
            if not c.get(f"/api/v1/machines/{mid}/traces").json():
                _demo_traces(c, mid, args.process_s)
            while any(j["status"] in ("queued", "running")
                      for j in c.get(f"/api/v1/machines/{mid}/jobs").json()):
                time.sleep(0.2)
            dmg = c.get(f"/api/v1/machines/{mid}/damage").json()
            c.delete(f"/api/v1/keys/{loader.id}")
        print(f"ready after {time.monotonic() - t_start:.0f} s: machine {DEMO_MACHINE} "
              f"(id {mid}), bearings "
              + ", ".join(f"{b['bearing']} D={b['damage']:.3g}" for b in dmg["bearings"]),
              flush=True)
        print(f"open {base}  (API docs {base}/docs, fleet {base}/api/v1/fleet)", flush=True)
        print("log in as 'admin' with the password printed at the first start "
              "(API clients: POST /api/v1/keys as admin)", flush=True)
        if args.no_serve:
            return 0
        thread.join()
    except KeyboardInterrupt:
        pass
    finally:
        server.should_exit = True
        thread.join(timeout=5)
        state.runner.close()
        state.db.dispose()
    return 0


def _demo_machine(c: Any) -> int:
    for m in c.get("/api/v1/machines").json():
        if m["name"] == DEMO_MACHINE:
            return int(m["id"])
    desc = tomllib.loads((REPO / "examples" / "dmc850v.toml").read_text(encoding="utf-8"))
    r = c.post("/api/v1/machines", json={"name": DEMO_MACHINE, "description": desc})
    r.raise_for_status()
    return int(r.json()["id"])


def _demo_traces(c: Any, mid: int, process_s: float) -> None:
    from spindlewatch.machine import MachineDescription
    from spindlewatch.simulate.plant_config import load_plant
    from spindlewatch.simulate.scenarios import run_scenario
    from spindlewatch.traces.io import write_trace

    machine = MachineDescription.load(REPO / "examples" / "dmc850v.toml")
    plant = load_plant(REPO / "examples" / "dmc850v.plant.toml")
    base = {"torque_signal": "actual", "position_side": "load"}
    runs: list[tuple[str, str, dict[str, Any]]] = [
        ("identification", "identification", {}),
        ("process", "test-workpiece", {"duration_s": process_s})]
    for kind, scenario, opts in runs:
        print(f"  simulating {scenario} ...", flush=True)
        trace = run_scenario(scenario, machine, plant, seed=1, **opts)
        buf = io.BytesIO()
        write_trace(trace, buf, fmt="parquet")
        start = time.time() - (trace.time_s[-1] - trace.time_s[0]) - 5.0
        r = c.post(f"/api/v1/machines/{mid}/traces", content=buf.getvalue(),
                   params={**base, "kind": kind, "start_time": start},
                   headers={"content-type": "application/vnd.apache.parquet"})
        r.raise_for_status()
        print(f"  uploaded {kind} trace: {trace.n} samples, job {r.json()['job_id']}", flush=True)


def run_mqtt_bridge(args: argparse.Namespace) -> int:
    from spindlewatch.api.app import build_state
    from spindlewatch.api.mqtt import run_bridge

    settings = Settings()
    state = build_state(settings)
    state.runner.start()
    print(f"MQTT bridge: spindlewatch/+/trace on {settings.mqtt_host}:{settings.mqtt_port}",
          flush=True)
    try:
        asyncio.run(run_bridge(state))
    except KeyboardInterrupt:
        pass
    finally:
        state.runner.close()
        state.db.dispose()
    return 0


if __name__ == "__main__":
    from spindlewatch.cli import main

    sys.exit(main(["demo"]))
