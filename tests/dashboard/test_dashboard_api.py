"""The dashboard's own API (/api/v1/dashboard/*, /vendor/plotly.min.js, path links) against the
real service with simulator data; every figure is checked against an independent computation
(the job pipeline's stored results, numpy on the raw samples, the ISO 76 formula, /damage).
"""

from __future__ import annotations

import math
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from spindlewatch.api.testing import RunningService, running_service, simulated_files
from spindlewatch.settings import Settings

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def svc(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[RunningService, int, int]]:
    """A service with machine dmc850v: an identification air cut and 12 s of the test workpiece
    (simulator seeds 11/12), both processed. Yields (service, machine id, process trace id)."""
    tmp = tmp_path_factory.mktemp("dash")
    files = simulated_files(tmp, REPO, process_s=12.0)
    settings = Settings(data_dir=tmp / "data", frontend_dir=tmp / "nofrontend",
                        alert_worker=False, job_backoff_s=0.05)
    with running_service(settings) as rs:
        c = rs.client
        desc = tomllib.loads(files["machine"].read_text(encoding="utf-8"))
        mid = c.post("/api/v1/machines", json={"name": "dash", "description": desc}).json()["id"]
        p = {"torque_signal": "actual", "position_side": "load"}
        r = c.post(f"/api/v1/machines/{mid}/traces", content=files["identification"].read_bytes(),
                   params={**p, "kind": "identification"},
                   headers={"content-type": "application/vnd.apache.parquet"})
        assert r.status_code == 202, r.text
        r = c.post(f"/api/v1/machines/{mid}/traces", content=files["process"].read_bytes(),
                   params={**p, "kind": "process"}, headers={"content-type": "application/gzip"})
        assert r.status_code == 202, r.text
        tid = r.json()["trace_id"]
        t_end = time.monotonic() + 120
        while any(j["status"] in ("queued", "running")
                  for j in c.get(f"/api/v1/machines/{mid}/jobs").json()):
            assert time.monotonic() < t_end
            time.sleep(0.2)
        assert all(j["status"] == "done" for j in c.get(f"/api/v1/machines/{mid}/jobs").json())
        yield rs, mid, tid


def results_table(rs: RunningService, tid: int) -> Any:
    from spindlewatch.store.models import TraceResult

    with rs.state.db.session() as s:
        from sqlalchemy import select

        key = s.scalars(select(TraceResult.blob_key).where(TraceResult.trace_id == tid)).one()
    return pq.read_table(rs.state.blobs.local_path(key))


def test_trace_force_equals_the_job_pipeline(svc: tuple[RunningService, int, int]) -> None:
    """The trace page re-estimates on demand with components; at full resolution its force must
    equal what the job pipeline stored (same model version, no warm-up on an upload): 1e-9 N."""
    rs, _, tid = svc
    d = rs.client.get(f"/api/v1/dashboard/traces/{tid}", params={"max_points": 20000}).json()
    table = results_table(rs, tid)
    for a in ("x", "y", "z"):
        stored = table.column(f"f{a}_n").to_numpy()
        got = np.asarray(d["axes"][a]["force"]["mean"])
        assert got.shape == stored.shape
        np.testing.assert_allclose(got, stored, rtol=0, atol=1e-9)
        # measured = sum of module torques + process torque (drive.estimate.run_chain), exact
        comps = d["axes"][a]["components"]
        total = np.sum([np.asarray(v["mean"]) for v in comps.values()], axis=0)
        np.testing.assert_allclose(total, d["axes"][a]["model_torque"]["mean"], atol=1e-9)
        assert {"friction", "inertia"} <= set(comps)
    assert d["units"] == {"time": "s", "torque": "N*m", "force": "N", "bearing": "N"}


def test_trace_metrics_are_seed000_score(svc: tuple[RunningService, int, int]) -> None:
    """Metrics = drive.metrics.score of the simulator's true force vs the estimate (recomputed
    here from the trace file and the stored results), to 1e-12."""
    from spindlewatch.drive.estimate import direct_motor_force
    from spindlewatch.drive.metrics import score
    from spindlewatch.jobs.tasks import load_trace
    from spindlewatch.machine import MachineDescription
    from spindlewatch.store.models import TraceRow

    rs, _, tid = svc
    d = rs.client.get(f"/api/v1/dashboard/traces/{tid}").json()
    with rs.state.db.session() as s:
        trace = load_trace(rs.state.blobs, s.get_one(TraceRow, tid))
    machine = MachineDescription.load(REPO / "examples" / "dmc850v.toml")
    table = results_table(rs, tid)
    est = {a: table.column(f"f{a}_n").to_numpy() for a in ("x", "y", "z")}
    assert trace.ref_force_n is not None
    want = score(trace.ref_force_n, est, float(trace.fs), direct=direct_motor_force(trace, machine))
    for a in ("x", "y", "z"):
        for k in ("raw", "filtered"):
            for m in ("max_dev", "mean_dev", "corr"):
                w = want[a][k][m]  # type: ignore[index]
                assert d["metrics"][a][k][m] == pytest.approx(w, rel=1e-12, abs=1e-12)
    # the simulator truth is followed closely once filtered (seed 000 reports corr > 0.99)
    assert d["metrics"]["x"]["filtered"]["corr"] > 0.99


def test_trace_minmax_downsampling_and_range(svc: tuple[RunningService, int, int]) -> None:
    """100 bins over [2, 7) s: each bin's min/max/mean are those of the raw samples in the bin
    (numpy on the trace file), and no bin reaches outside the range."""
    from spindlewatch.jobs.tasks import load_trace
    from spindlewatch.store.models import TraceRow

    rs, _, tid = svc
    d = rs.client.get(f"/api/v1/dashboard/traces/{tid}",
                      params={"start": 2.0, "end": 7.0, "max_points": 100}).json()
    with rs.state.db.session() as s:
        trace = load_trace(rs.state.blobs, s.get_one(TraceRow, tid))
    t = trace.time_s
    tau = trace.axes["x"].torque_nm
    ser = d["axes"]["x"]["torque"]
    assert len(ser["t"]) == 100
    width = 5.0 / 100
    inside = (t >= 2.0) & (t < 7.0)
    k_sample = (t - 2.0) // width  # the bin rule of store.aggregates.downsample_minmax
    for i, t0 in enumerate(ser["t"]):
        m = inside & (k_sample == round((t0 - 2.0) / width))  # equal bins of [2, 7)
        assert ser["min"][i] == tau[m].min() and ser["max"][i] == tau[m].max()
        assert ser["mean"][i] == pytest.approx(tau[m].mean(), rel=1e-12)
    assert ser["t"][0] >= 2.0 and ser["t"][-1] < 7.0
    r = rs.client.get(f"/api/v1/dashboard/traces/{tid}", params={"start": 5, "end": 5})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "query.end"
    assert rs.client.get("/api/v1/dashboard/traces/99999").status_code == 404


def test_s0_is_iso76_lower_bound_per_bucket(svc: tuple[RunningService, int, int]) -> None:
    """1 s buckets: s0 = C0 / P0(max Fr, max Fa of the bucket) with ISO 76 single-row factors,
    recomputed from the full-rate bearing loads; never above the bucket's true minimum s0."""
    from spindlewatch.life.bearings import bearing_ratings_for
    from spindlewatch.life.static import static_safety
    from spindlewatch.machine import MachineDescription

    rs, mid, tid = svc
    d = rs.client.get(f"/api/v1/dashboard/machines/{mid}/bearings/B1/s0").json()
    assert d["level_s"] == 1 and d["unit"] == "-"
    table = results_table(rs, tid)
    with rs.state.db.session() as s:
        from spindlewatch.store.models import TraceRow

        t_start = s.get_one(TraceRow, tid).t_start
    t = t_start + table.column("time_s").to_numpy()
    fr, fa = table.column("B1_fr_n").to_numpy(), table.column("B1_fa_n").to_numpy()
    rating = bearing_ratings_for(MachineDescription.load(REPO / "examples" / "dmc850v.toml"))[0]
    assert d["c0_n"] == rating.C0_n
    ser = d["series"]
    checked = 0
    for i, b in enumerate(ser["t"]):
        m = (t >= b) & (t < b + 1)
        if not m.any():
            continue
        want = float(static_safety(np.array([fr[m].max()]), np.array([fa[m].max()]), rating)[0])
        assert ser["min"][i] == pytest.approx(want, rel=1e-12)
        assert ser["min"][i] <= static_safety(fr[m], fa[m], rating).min() * (1 + 1e-12)
        checked += 1
    assert checked >= 10
    r = rs.client.get(f"/api/v1/dashboard/machines/{mid}/bearings/nope/s0")
    assert r.status_code == 404 and "B1" in r.json()["errors"][0]["fix"]


def test_fleet_matches_damage_and_status(svc: tuple[RunningService, int, int]) -> None:
    """The fleet row's worst bearing is the one with the largest damage in /damage, with the
    same residual life and survival; an active alert makes the machine critical; a viewer
    scoped to another machine sees only that one."""
    from spindlewatch.api import security
    from spindlewatch.store.models_alerts import Alert, AlertRule

    rs, mid, _ = svc
    c = rs.client
    dmg = c.get(f"/api/v1/machines/{mid}/damage").json()["bearings"]
    worst = max(dmg, key=lambda b: b["damage"])
    row = next(m for m in c.get("/api/v1/dashboard/fleet").json()["machines"] if m["id"] == mid)
    assert row["worst_bearing"] == worst["bearing"]
    for k in ("damage", "residual_life_hours", "residual_life_days", "survival_probability",
              "residual_life_low_hours", "residual_life_high_hours"):
        assert row[k] == pytest.approx(worst[k], rel=1e-12), k  # SQL vs Python summation
    assert row["status"] == "ok" and row["active_alerts"] == 0  # D ~ 1e-7 after 12 s
    assert row["last_data_at"] == pytest.approx(
        c.get("/api/v1/fleet").json()["machines"][0]["last_data_at"])
    desc = tomllib.loads((REPO / "examples" / "dmc850v.toml").read_text(encoding="utf-8"))
    other = c.post("/api/v1/machines", json={"name": "empty", "description": {
        **desc, "timezone": "America/Chicago"}}).json()["id"]
    with rs.state.db.session() as s:
        rule = AlertRule(name="t", machine_id=mid, kind="no_data", params={"after_s": 60.0})
        s.add(rule)
        s.flush()
        s.add(Alert(rule_id=rule.id, machine_id=mid, bearing="", kind="no_data", status="open",
                    value=100.0, threshold=60.0, message="m", evidence={}))
        _, token = security.create_key(s, "v", "viewer", [other])
    rows = {m["id"]: m for m in c.get("/api/v1/dashboard/fleet").json()["machines"]}
    assert rows[mid]["status"] == "critical" and rows[mid]["active_alerts"] == 1
    assert rows[other]["status"] == "no-data" and rows[other]["damage"] is None
    assert rows[other]["timezone"] == "America/Chicago" and rows[mid]["timezone"] is None
    scoped = c.get("/api/v1/dashboard/fleet", headers={"Authorization": f"Bearer {token}"})
    assert [m["id"] for m in scoped.json()["machines"]] == [other]
    # replacing the worst bearing restarts its damage: another bearing becomes the worst
    r = c.post(f"/api/v1/machines/{mid}/maintenance",
               json={"kind": "bearing_replaced", "bearing": worst["bearing"],
                     "at": row["last_data_at"] + 1.0})  # after all data: its damage is 0
    assert r.status_code == 201, r.text
    dmg = c.get(f"/api/v1/machines/{mid}/damage").json()["bearings"]
    worst2 = max(dmg, key=lambda b: b["damage"])
    assert worst2["bearing"] != worst["bearing"]
    row = next(m for m in c.get("/api/v1/dashboard/fleet").json()["machines"] if m["id"] == mid)
    assert row["worst_bearing"] == worst2["bearing"]
    assert row["residual_life_hours"] == pytest.approx(worst2["residual_life_hours"], rel=1e-12)


def test_status_rule() -> None:
    from spindlewatch.api.services.dashboard import status_of

    assert status_of(None, None, None, 0) == "no-data"
    assert status_of(0.1, 0.99, 400.0, 0) == "ok"
    assert status_of(0.6, 0.95, 400.0, 0) == "warning"      # damage > 50 %
    assert status_of(0.1, 0.99, 100.0, 0) == "warning"      # < 180 days
    assert status_of(0.1, 0.99, 20.0, 0) == "critical"      # < 30 days
    assert status_of(1.1, 0.89, 400.0, 0) == "critical"     # survival < 90 % (past L10)
    assert status_of(0.1, 0.99, 400.0, 2) == "critical"     # active alerts
    assert math.isclose(math.exp(math.log(0.9) * 1.0 ** 1.5), 0.9)  # S(D=1) is the L10 point


def test_plotly_served_locally_and_path_links(svc: tuple[RunningService, int, int]) -> None:
    import plotly

    rs, mid, _ = svc
    c = rs.client
    r = c.get("/vendor/plotly.min.js", headers={"Authorization": ""})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/javascript")
    assert r.content == (Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
                         ).read_bytes()
    r = c.get(f"/machines/{mid}?from=10&to=20&bearing=B1", follow_redirects=False)
    assert r.status_code == 307
    assert r.headers["location"] == f"/#/machines/{mid}?from=10&to=20&bearing=B1"


def test_stalled_windows_from_a_mask() -> None:
    """Runs of flagged samples become [first, last + 1/fs) intervals, clipped to the view."""
    from spindlewatch.api.services.dashboard import stalled_windows

    t = np.arange(20) * 0.1
    mask = np.zeros(20, bool)
    mask[2:5] = True
    mask[10:20] = True
    np.testing.assert_allclose(stalled_windows(t, mask, 10.0, 0.0, 2.0), [[0.2, 0.5], [1.0, 2.0]],
                               atol=1e-12)
    np.testing.assert_allclose(stalled_windows(t, mask, 10.0, 0.3, 1.5), [[0.3, 0.5], [1.0, 1.5]],
                               atol=1e-12)
    assert stalled_windows(t, np.zeros(20, bool), 10.0, 0.0, 2.0) == []


def test_trace_shows_where_an_axis_is_stalled(svc: tuple[RunningService, int, int]) -> None:
    """The 12 s test-workpiece trace cuts along X with Y standing (step 1): the trace page lists
    the estimator's stalled-axis windows for Y, exactly its ``ForceEstimate.crossref`` runs, and
    inside every window the recorded Y setpoint stands still while X moves (the stage's rule,
    checked against the raw positions)."""
    from spindlewatch.drive.estimate import estimate
    from spindlewatch.drive.model import DriveModel
    from spindlewatch.jobs.tasks import load_trace
    from spindlewatch.machine import MachineDescription
    from spindlewatch.store import repos
    from spindlewatch.store.models import Machine, TraceRow

    rs, mid, tid = svc
    d = rs.client.get(f"/api/v1/dashboard/traces/{tid}", params={"max_points": 500}).json()
    win = d["axes"]["y"]["stalled"]
    assert win, "no stalled window on the Y axis"
    assert d["axes"]["x"]["stalled"] == []
    with rs.state.db.session() as s:
        row = s.get_one(TraceRow, tid)
        trace = load_trace(rs.state.blobs, row)
        machine = MachineDescription.from_dict(s.get_one(Machine, mid).description)
        mrow = repos.model_version(s, mid, row.model_version)
        assert mrow is not None
        model = DriveModel.from_json(mrow.model_json)
    flags = estimate(trace, machine, model).crossref["y"]
    t = np.asarray(trace.time_s)
    inside = np.zeros(t.shape, bool)
    for a, b in win:
        inside |= (t >= a - 1e-9) & (t < b - 1e-9)
        k = (t >= a) & (t < b)
        y_set = np.asarray(trace.axes["y"].pos_set_mm)[k]
        x_set = np.asarray(trace.axes["x"].pos_set_mm)[k]
        assert float(np.ptp(y_set)) < 1e-6 and float(np.ptp(x_set)) > 0.1
    np.testing.assert_array_equal(inside, flags)
    # a zoomed view clips the windows to it
    a0, b0 = win[0]
    mid_t = 0.5 * (a0 + b0)
    dz = rs.client.get(f"/api/v1/dashboard/traces/{tid}",
                       params={"start": mid_t, "end": b0, "max_points": 500}).json()
    assert dz["axes"]["y"]["stalled"][0] == pytest.approx([mid_t, b0])
