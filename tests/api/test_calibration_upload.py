"""Calibration in the service (``kind=calibration`` -> a ``calibrate`` job -> a new drive-model
version), on SQLite and PostgreSQL with the real Dask runner:

- before any model (none identified, none pending): 409 naming the fix (identify first);
- a calibration trace with no non-zero reference force: 422 naming fx_ref_n.., nothing stored;
- end to end: the calibration uploaded while the first identification is pending waits for it,
  then calibrates v1 into v2 (the exact model ``drive.calibrate`` gives on v1 and that trace,
  with X's antiresonance near the simulator plant's), the v2 report holds the calibration note,
  and a process trace uploaded afterwards is pinned to v2;
- a reference force that does not match the trace (sign flipped): the job fails with the
  CalibrationError's text after its attempts, and no model version is added.
"""

from __future__ import annotations

import io
import math
import time
import tomllib
from pathlib import Path
from typing import Any

import pytest

from spindlewatch.api.testing import RunningService, synthetic_trace
from spindlewatch.traces.io import read_trace, write_trace
from spindlewatch.traces.trace import Trace

BASE = {"torque_signal": "actual", "position_side": "load"}
PARQUET = {"content-type": "application/vnd.apache.parquet"}
JOB_MAX_ATTEMPTS = 2
"""Read by conftest's ``paused`` fixture."""


@pytest.fixture(scope="module")
def cal_trace(sim_files: dict[str, Path]) -> Trace:
    """Seed 001's benchmark cut on X (sim_files' machine and plant, at the machine's 250 Hz,
    the identification's rate): 3 kN level at 300 and 600 1/min, so the spindle and tooth
    (4 teeth) lines (5-40 Hz) are below the 0.168 fs = 42 Hz the calibration uses."""
    from spindlewatch.machine import MachineDescription
    from spindlewatch.simulate.plant_config import load_plant
    from spindlewatch.simulate.scenarios import run_scenario

    m = MachineDescription.load(sim_files["machine"])
    plant = load_plant(sim_files["machine"].with_name("dmc850v.plant.toml"))
    return run_scenario("dolen-benchmark", m, plant, 101, fs_out=float(m.sample_rate_hz),
                        rpms=[300.0, 600.0], levels_n=[3000.0])


def _parquet(t: Trace) -> bytes:
    buf = io.BytesIO()
    write_trace(t, buf, fmt="parquet")
    return buf.getvalue()


def _machine(c: Any, sim: dict[str, Path], name: str) -> int:
    r = c.post("/api/v1/machines", json={"name": name,
                                         "description": tomllib.loads(sim["machine"].read_text())})
    assert r.status_code == 201, r.text
    mid: int = r.json()["id"]
    return mid


def _post(c: Any, mid: int, kind: str, body: bytes, **extra: Any) -> Any:
    return c.post(f"/api/v1/machines/{mid}/traces", params={**BASE, "kind": kind, **extra},
                  content=body, headers=PARQUET)


def _wait(c: Any, jid: int, timeout: float = 120.0) -> dict[str, Any]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        j: dict[str, Any] = c.get(f"/api/v1/jobs/{jid}").json()
        if j["status"] in ("done", "failed"):
            return j
        time.sleep(0.05)
    raise AssertionError(f"job {jid} unfinished after {timeout} s")


def _running(rs: RunningService) -> None:
    """Start the paused service's job runner (once; a test run alone starts it itself)."""
    if rs.state.runner.client is None:
        rs.state.runner.start()


def _stored(rs: RunningService, mid: int) -> tuple[int, int, list[Path]]:
    """(trace rows, job rows, trace blobs) of the machine."""
    from sqlalchemy import func, select

    from spindlewatch.store.models import Job, TraceRow

    with rs.state.db.session() as s:
        n_t = s.scalar(select(func.count()).select_from(TraceRow)
                       .where(TraceRow.machine_id == mid))
        n_j = s.scalar(select(func.count()).select_from(Job).where(Job.machine_id == mid))
    blob_dir = rs.state.settings.blob_dir / "traces" / str(mid)
    return int(n_t or 0), int(n_j or 0), sorted(blob_dir.glob("*")) if blob_dir.exists() else []


def test_calibration_before_any_model_is_409(paused: RunningService, sim_files: dict[str, Path],
                                             cal_trace: Trace) -> None:
    c = paused.client
    mid = _machine(c, sim_files, "cal-nomodel")
    r = _post(c, mid, "calibration", _parquet(cal_trace))
    assert r.status_code == 409, r.text
    body = r.json()
    assert body["type"] == "urn:spindlewatch:problem:no-drive-model"
    assert "calibration trace cannot be calibrated" in body["detail"]
    assert body["errors"][0]["field"] == "query.kind"
    assert "upload an identification trace first" in body["errors"][0]["fix"]
    assert _stored(paused, mid) == (0, 0, [])


def test_calibration_without_reference_force_is_422(paused: RunningService,
                                                    sim_files: dict[str, Path]) -> None:
    c = paused.client
    mid = _machine(c, sim_files, "cal-noref")
    # the air cut carries fx/fy/fz_ref_n columns, all zero; the synthetic trace none at all
    zero = sim_files["identification"].read_bytes()
    assert read_trace(sim_files["identification"]).ref_force_n is not None
    absent = _parquet(synthetic_trace(4.0))
    for body, why in ((zero, "all zero"), (absent, "column missing")):
        r = _post(c, mid, "calibration", body)
        assert r.status_code == 422, r.text
        p = r.json()
        assert p["type"] == "urn:spindlewatch:problem:missing-reference-force"
        assert "fx_ref_n, fy_ref_n, fz_ref_n" in p["detail"] and "nothing was stored" in p["detail"]
        assert [(e["field"], e["message"]) for e in p["errors"]] == [
            (f"body.f{a}_ref_n", why) for a in ("x", "y", "z")]
    assert _stored(paused, mid) == (0, 0, [])
    assert list(paused.state.blobs.staging_dir().glob("*")) == []  # staging cleaned too


def test_calibration_end_to_end(paused: RunningService, sim_files: dict[str, Path],
                                cal_trace: Trace) -> None:
    from spindlewatch.drive.calibrate import calibrate
    from spindlewatch.drive.model import DriveModel
    from spindlewatch.machine import MachineDescription

    rs, c = paused, paused.client
    mid = _machine(c, sim_files, "cal-e2e")
    r = _post(c, mid, "identification", sim_files["identification"].read_bytes())
    assert r.status_code == 202, r.text
    ident = r.json()
    r = _post(c, mid, "calibration", _parquet(cal_trace))
    assert r.status_code == 202, r.text
    cal = r.json()  # no model yet: waits for the pending first identification
    assert (cal["waits_for_job"], cal["model_version"]) == (ident["job_id"], None)
    _running(rs)
    j = _wait(c, cal["job_id"])
    assert j["status"] == "done", j["error"]
    assert (j["kind"], j["attempts"], j["progress"]) == ("calibrate", 1, 1.0)
    assert j["result"] == {"model_version": 2, "base_model_version": 1,
                           "calibrated_axes": ["x"]}
    assert c.get(f"/api/v1/traces/{cal['trace_id']}").json()["model_version"] == 1
    v1 = c.get(f"/api/v1/machines/{mid}/models/1").json()
    v2 = c.get(f"/api/v1/machines/{mid}/models/2").json()
    # the stored v2 is exactly what the library gives on v1 and the stored calibration trace
    m = MachineDescription.load(sim_files["machine"])
    want = calibrate(DriveModel.from_json(v1["model_json"]), [cal_trace], m)
    assert v2["model_json"] == want.model.to_json()
    x1 = DriveModel.from_json(v1["model_json"]).axes["x"].effects["transfer"]
    x2 = DriveModel.from_json(v2["model_json"]).axes["x"].effects["transfer"]
    assert x1 != x2 and x1.antiresonance_hz == 0.0  # the air cut chose the rigid inverse
    # the simulator plant's X antiresonance sqrt(k / m_L) / 2 pi (examples/dmc850v.plant.toml);
    # 15 %: the calibrated f_z is an effective value (docs/drive.md: 800 Hz for a 921 Hz plant)
    mech = tomllib.loads(sim_files["machine"].with_name("dmc850v.plant.toml").read_text())[
        "axes"]["x"]["mechanics"]
    f_z = math.sqrt(mech["stiffness_n_per_um"] * 1e6 / mech["load_mass_kg"]) / (2 * math.pi)
    assert x2.antiresonance_hz == pytest.approx(f_z, rel=0.15)
    rep = v2["report"]
    assert rep["source"] == "calibration" and rep["base_model_version"] == 1
    assert rep["axes"]["x"]["note"] == want.axes["x"].note()
    assert rep["axes"]["x"]["note"].startswith("calibrated on ")
    assert rep["axes"]["x"]["misfit_two_mass"] < rep["axes"]["x"]["misfit_before"]
    assert rep["skipped"] == {}  # y, z: zero reference, not calibrated and not "skipped"
    # a process trace uploaded now is estimated with the calibrated version
    r = _post(c, mid, "process", _parquet(synthetic_trace(4.0)), tool_length_mm=120.0)
    assert r.status_code == 202, r.text
    proc = r.json()
    assert (proc["model_version"], proc["waits_for_job"]) == (2, None)
    jp = _wait(c, proc["job_id"])
    assert jp["status"] == "done" and jp["model_version"] == 2, jp["error"]


def test_mismatched_reference_force_fails_the_job(paused: RunningService,
                                                  sim_files: dict[str, Path],
                                                  cal_trace: Trace) -> None:
    rs, c = paused, paused.client
    mid = _machine(c, sim_files, "cal-flipped")
    _running(rs)
    r = _post(c, mid, "identification", sim_files["identification"].read_bytes())
    assert _wait(c, r.json()["job_id"])["status"] == "done"
    assert cal_trace.ref_force_n is not None
    flipped = Trace(cal_trace.time_s, cal_trace.axes, cal_trace.spindle_rpm,
                    cal_trace.tool_length_mm, {a: -f for a, f in cal_trace.ref_force_n.items()},
                    cal_trace.meta)
    r = _post(c, mid, "calibration", _parquet(flipped))
    assert r.status_code == 202 and r.json()["model_version"] == 1, r.text
    j = _wait(c, r.json()["job_id"])
    # deterministic, but retried like every failure (attempts = max_attempts = 2)
    assert (j["status"], j["attempts"]) == ("failed", 2), j
    assert j["error"].startswith("CalibrationError: no axis calibrated: X: neither a rigid")
    assert "sign, units, time offset?" in j["error"]
    assert [v["version"] for v in c.get(f"/api/v1/machines/{mid}/models").json()] == [1]
    assert rs.state.runner.wait_idle(30.0)


def test_calibration_at_another_rate_is_422(paused: RunningService, sim_files: dict[str, Path],
                                            cal_trace: Trace) -> None:
    """The calibration cut resampled in time (every time stamp doubled: 125 Hz against the
    model's 250 Hz): refused at upload with what to record instead, nothing stored (the job
    would only fail with the same CalibrationError after its attempts)."""
    rs, c = paused, paused.client
    mid = _machine(c, sim_files, "cal-rate")
    _running(rs)
    r = _post(c, mid, "identification", sim_files["identification"].read_bytes())
    assert _wait(c, r.json()["job_id"])["status"] == "done"
    before = _stored(paused, mid)
    slow = Trace(2.0 * cal_trace.time_s, cal_trace.axes, cal_trace.spindle_rpm,
                 cal_trace.tool_length_mm, cal_trace.ref_force_n, cal_trace.meta)
    r = _post(c, mid, "calibration", _parquet(slow))
    assert r.status_code == 422, r.text
    p = r.json()
    assert p["type"] == "urn:spindlewatch:problem:calibration-rate"
    assert "125 Hz" in p["detail"] and "250 Hz" in p["detail"] and "nothing was stored" in \
        p["detail"]
    assert p["errors"][0]["field"] == "body.time_s"
    assert _stored(paused, mid) == before
    assert rs.state.runner.wait_idle(30.0)
