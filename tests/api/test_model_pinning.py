"""Which drive model a process trace is estimated with (issue 5: "the model version current at
its upload, recorded on the result"), on SQLite and PostgreSQL with the real Dask runner:

- a model exists and a newer identification is pending: the trace is pinned to the current
  version at upload, does not wait, and its results are those of ``run_pipeline`` with THAT
  model even though the newer version exists when the job runs;
- no model yet, the first identification pending: the job waits for it, says so in its status
  (``detail``: "waiting for identification job N (queued, attempt 0 of 3)"), and is estimated
  with the version it produces;
- that first identification fails on every attempt: after its retries (max_attempts) the
  waiting job fails with an error naming the identification job and the fix.
"""

from __future__ import annotations

import io
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from spindlewatch.api.testing import RunningService, synthetic_trace
from spindlewatch.traces.io import read_trace, write_trace
from spindlewatch.traces.trace import AxisTrace, Trace

BASE = {"torque_signal": "actual", "position_side": "load"}
PARQUET = {"content-type": "application/vnd.apache.parquet"}
GZIP = {"content-type": "application/gzip"}




def _job(c: Any, jid: int) -> dict[str, Any]:
    j: dict[str, Any] = c.get(f"/api/v1/jobs/{jid}").json()
    return j


def _wait(c: Any, jid: int, timeout: float = 120.0) -> dict[str, Any]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        j = _job(c, jid)
        if j["status"] in ("done", "failed"):
            return j
        time.sleep(0.05)
    raise AssertionError(f"job {jid} unfinished after {timeout} s: {_job(c, jid)}")


def _machine(c: Any, sim: dict[str, Path], name: str) -> int:
    desc = tomllib.loads(sim["machine"].read_text())
    r = c.post("/api/v1/machines", json={"name": name, "description": desc})
    assert r.status_code == 201, r.text
    mid: int = r.json()["id"]
    return mid


def _upload(c: Any, mid: int, kind: str, body: bytes, headers: dict[str, str],
            **extra: Any) -> dict[str, Any]:
    r = c.post(f"/api/v1/machines/{mid}/traces", params={**BASE, "kind": kind, **extra},
               content=body, headers=headers)
    assert r.status_code == 202, r.text[:500]
    a: dict[str, Any] = r.json()
    return a


def _standing_still() -> bytes:
    """A valid air-cut file in which no axis moves: identification fails on every attempt."""
    t = synthetic_trace(4.0)
    axes = {a: AxisTrace(ax.torque_nm, np.full(t.n, 10.0), np.full(t.n, 10.0))
            for a, ax in t.axes.items()}
    buf = io.BytesIO()
    write_trace(Trace(t.time_s, axes, t.spindle_rpm, None), buf, fmt="parquet")
    return buf.getvalue()


def _scaled_torque(path: Path, k: float) -> bytes:
    """The identification air cut with every torque x k: identifies a clearly different model."""
    t = read_trace(path)
    axes = {a: AxisTrace(ax.torque_nm * k, ax.pos_mm, ax.pos_set_mm) for a, ax in t.axes.items()}
    buf = io.BytesIO()
    write_trace(Trace(t.time_s, axes, t.spindle_rpm, t.tool_length_mm, t.ref_force_n), buf,
                fmt="parquet")
    return buf.getvalue()


def _ledger_damage(rs: RunningService, trace_id: int) -> tuple[dict[str, float], set[int]]:
    from sqlalchemy import select

    from spindlewatch.store.models import DamageLedger

    with rs.state.db.session() as s:
        rows = s.scalars(select(DamageLedger).where(DamageLedger.trace_id == trace_id)).all()
        return {r.bearing: r.damage for r in rows}, {r.model_version for r in rows}


def _pipeline_damage(sim: dict[str, Path], model_json: str) -> dict[str, float]:
    from spindlewatch.drive.model import DriveModel
    from spindlewatch.machine import MachineDescription
    from spindlewatch.pipeline import run_pipeline

    res = run_pipeline(read_trace(sim["process"]), MachineDescription.load(sim["machine"]),
                       DriveModel.from_json(model_json))
    tot = res.damage.sum(axis=0)
    return {b: float(tot[i]) for i, b in enumerate(res.bearing_names)}


def test_waits_for_first_model_or_pins_the_current_one(paused: RunningService,
                                                       sim_files: dict[str, Path]) -> None:
    from spindlewatch.jobs.runner import JobRunner
    from spindlewatch.jobs.tasks import execute_job
    from spindlewatch.store import repos

    rs, c = paused, paused.client
    proc_body = sim_files["process"].read_bytes()
    # --- no model yet: the process job waits for the first identification and says so
    mid = _machine(c, sim_files, "pin-a")
    ident = _upload(c, mid, "identification", sim_files["identification"].read_bytes(), PARQUET)
    first = _upload(c, mid, "process", proc_body, GZIP, start_time=1.8e9)
    assert first["waits_for_job"] == ident["job_id"] and first["model_version"] is None
    j = _job(c, first["job_id"])
    assert (j["status"], j["depends_on"], j["progress"]) == ("queued", ident["job_id"], 0.0)
    assert f"waiting for identification job {ident['job_id']} (queued, attempt 0 of 3)" \
        in j["detail"], j["detail"]
    # --- no model, and the identification it waits for fails every attempt
    bad = _machine(c, sim_files, "pin-bad")
    bad_ident = _upload(c, bad, "identification", _standing_still(), PARQUET)
    bad_proc = _upload(c, bad, "process", proc_body, GZIP)
    assert bad_proc["waits_for_job"] == bad_ident["job_id"]
    rs.state.runner.start()
    j = _wait(c, first["job_id"])
    assert j["status"] == "done", j["error"]
    assert j["model_version"] == 1 and j["detail"] == "done with drive model v1 after 1 attempt(s)"
    assert c.get(f"/api/v1/traces/{first['trace_id']}").json()["model_version"] == 1
    ji = _wait(c, bad_ident["job_id"])
    assert ji["status"] == "failed" and ji["attempts"] == 3, ji  # its retry policy, then failed
    assert "no axis of the trace moves" in ji["error"]
    jp = _wait(c, bad_proc["job_id"])
    assert jp["status"] == "failed" and jp["attempts"] == 0, jp  # never ran: nothing to run with
    assert f"identification job {bad_ident['job_id']} it waits for failed" in jp["error"]
    assert "upload a new identification trace" in jp["error"] and jp["detail"].startswith(
        "failed after 0 attempt(s): the identification job")
    assert _ledger_damage(rs, bad_proc["trace_id"])[0] == {}
    # --- a model exists (v1) and a newer identification is pending: pinned to v1, no wait
    rs.state.runner.close()
    rs.state.runner = JobRunner(rs.state.settings, rs.state.db)  # not started: jobs queue
    ident2 = _upload(c, mid, "identification", _scaled_torque(sim_files["identification"], 1.3),
                     PARQUET)
    second = _upload(c, mid, "process", proc_body, GZIP, start_time=1.8e9 + 3600)
    assert (second["waits_for_job"], second["model_version"]) == (None, 1)
    j = _job(c, second["job_id"])
    assert j["depends_on"] is None and j["model_version"] == 1
    assert j["detail"] == "queued, waiting for a worker"
    assert c.get(f"/api/v1/traces/{second['trace_id']}").json()["model_version"] == 1
    # the newer identification completes BEFORE the pinned job runs (the real task function,
    # in this process, in that order)
    url, root = rs.state.db.url, str(rs.state.settings.blob_dir.resolve())
    assert execute_job(ident2["job_id"], url, root) == "done"
    assert execute_job(second["job_id"], url, root) == "done"
    with rs.state.db.session() as s:
        m1 = repos.model_version(s, mid, 1)
        m2 = repos.model_version(s, mid, 2)
        assert m1 is not None and m2 is not None and m1.model_json != m2.model_json
        v1_json, v2_json = m1.model_json, m2.model_json
    assert _job(c, second["job_id"])["model_version"] == 1
    got, versions = _ledger_damage(rs, second["trace_id"])
    assert versions == {1}
    want_v1, want_v2 = _pipeline_damage(sim_files, v1_json), _pipeline_damage(sim_files, v2_json)
    # equal to the pipeline with v1 (1e-9: the same float64 chain; segment sums add
    # in another order), and clearly not with v2 (a model fitted to 1.3 x the torque)
    for b, d in want_v1.items():
        assert got[b] == pytest.approx(d, rel=1e-9), b
    assert any(abs(want_v2[b] / want_v1[b] - 1.0) > 1e-3 for b in want_v1)
    # the first trace was estimated with v1 too (the version its identification produced)
    got_first, versions_first = _ledger_damage(rs, first["trace_id"])
    assert versions_first == {1}
    for b, d in want_v1.items():
        assert got_first[b] == pytest.approx(d, rel=1e-9), b
