"""GET /fleet: a constant number of SQL statements whatever the fleet size, and every row equal
to what the per-machine resources say (GET /machines/{id}/damage, /jobs, /machines/{id}).

The fleet's result rows are written straight into the real database (segments, their damage
ledger and 1 s buckets, maintenance events, jobs, model versions): the pipeline is not what is
under test, and 20 machines of real jobs would take minutes. The expected values come from the
per-bearing path of GET /machines/{id}/damage (repos.replacement_time / damage_since / ledger,
one bearing at a time), an independent implementation of the same rule.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

from spindlewatch.api.testing import TEST_MACHINE, RunningService
from spindlewatch.store.models import (
    BearingAgg,
    DamageLedger,
    Job,
    MaintenanceEvent,
    TraceResult,
    TraceRow,
)

FS = 250.0
T0 = 1_800_000_000
SEG_S = 40  # segment length [s]: 40 one-second buckets each
BEARINGS = ("front_a", "front_b", "rear")
REL = 1e-12
"""Relative tolerance between /fleet and /damage: the same sums, added by SQL in one grouped
pass instead of per bearing in Python (summation order only; ~1e-16 per term)."""


def _seed(svc: RunningService, mid: int, k: int) -> float:
    """Segments, ledger, 1 s buckets, events, jobs and models of machine ``mid`` (variant k);
    returns the end of its newest result [epoch s] (0.0 if none)."""
    from spindlewatch.store import repos

    rng = np.random.default_rng(k)
    n_seg = 0 if k % 7 == 6 else 2 + k % 3  # every 7th machine has no data at all
    last = 0.0
    with svc.state.db.session() as s:
        for _ in range(k % 3):  # 0, 1 or 2 model versions
            repos.add_model(s, mid, "{}", None, {})  # type: ignore[arg-type]
        for i in range(n_seg):
            t_start = float(T0 + 1000 * k + 100 * i)
            t_end = t_start + SEG_S - 1.0 / FS
            tr = TraceRow(machine_id=mid, kind="process", source="upload", blob_key=f"-{k}-{i}",
                          sha256="-", n_samples=int(SEG_S * FS), fs_hz=FS, t_start=t_start,
                          duration_s=SEG_S, torque_signal="actual", position_side="load")
            s.add(tr)
            s.flush()
            job = Job(machine_id=mid, kind="process", trace_id=tr.id, status="done",
                      model_version=1)
            s.add(job)
            s.flush()
            s.add(TraceResult(trace_id=tr.id, machine_id=mid, blob_key="-", t_start=t_start,
                              t_end=t_end, model_version=1, job_id=job.id))
            for j, b in enumerate(BEARINGS[: 1 + (k + i) % 3 if i == 0 else 3]):
                d = rng.uniform(1e-7, 1e-6, SEG_S) * (1 + j)
                revs = rng.uniform(100.0, 140.0, SEG_S)
                n = np.full(SEG_S, int(FS))
                s.add(DamageLedger(machine_id=mid, trace_id=tr.id, bearing=b, t_start=t_start,
                                   t_end=t_end, running_s=n.sum() / FS, revs=float(revs.sum()),
                                   damage=float(d.sum()), p_max_n=1.0, model_version=1,
                                   job_id=job.id))
                s.add_all([BearingAgg(machine_id=mid, bearing=b, level_s=1,
                                      bucket_t=int(t_start) + q, trace_id=tr.id, n=int(n[q]),
                                      fr_sum=0.0, fr_sumsq=0.0, fr_min=0.0, fr_max=0.0,
                                      fa_sum=0.0, fa_sumsq=0.0, fa_min=0.0, fa_max=0.0,
                                      p_sum=0.0, p_sumsq=0.0, p_min=0.0, p_max=0.0,
                                      revs=float(revs[q]), damage=float(d[q]))
                           for q in range(SEG_S)])
            last = max(last, t_end)
        if n_seg >= 2 and k % 2 == 0:  # a replacement inside segment 1 (it straddles it)
            s.add(MaintenanceEvent(machine_id=mid, kind="bearing_replaced", bearing="front_a",
                                   at=float(T0 + 1000 * k + 100 + 12)))
        if n_seg >= 3 and k % 4 == 0:  # and the whole spindle, between segments 1 and 2
            s.add(MaintenanceEvent(machine_id=mid, kind="spindle_replaced", bearing=None,
                                   at=float(T0 + 1000 * k + 150)))
        if k % 5 == 1:  # events that reset nothing
            s.add(MaintenanceEvent(machine_id=mid, kind="re_preloaded", bearing="rear",
                                   at=float(T0 + 1000 * k + 20)))
        first_trace = s.query(TraceRow.id).filter(TraceRow.machine_id == mid).first()
        if first_trace is not None:
            for st in ("queued", "running", "failed", "failed")[: k % 5]:
                s.add(Job(machine_id=mid, kind="process", trace_id=first_trace[0], status=st))
    return last


BACKGROUND_THREADS = ("sw-", "Dask", "asyncio")
"""Name prefixes of the threads that touch the database besides the request's own (starlette's
"AnyIO worker thread"s): the job supervisor and stream threads (jobs/runner.py,
api/services/streams.py), in-process Dask's workers, and the alert worker's passes
(alerts/worker.py: asyncio.to_thread on the loop's default executor, "asyncio_N")."""


def _fleet_counted(svc: RunningService) -> tuple[int, dict[int, dict[str, Any]]]:
    from sqlalchemy import event

    statements: list[str] = []

    def count(*a: object) -> None:
        # the service's background threads (job supervisor, alert deliveries, stream writers,
        # Dask workers) share the engine; a statement of theirs landing inside the request made
        # this count flaky (9 vs 10): only the request's own statements count
        if not threading.current_thread().name.startswith(BACKGROUND_THREADS):
            statements.append(str(a[2]))

    event.listen(svc.state.db.engine, "before_cursor_execute", count)
    try:
        r = svc.client.get("/api/v1/fleet")
    finally:
        event.remove(svc.state.db.engine, "before_cursor_execute", count)
    assert r.status_code == 200, r.text[:500]
    return len(statements), {m["id"]: m for m in r.json()["machines"]}


def _expected(svc: RunningService, mid: int, last: float) -> dict[str, Any]:
    c = svc.client
    dmg = c.get(f"/api/v1/machines/{mid}/damage").json()
    worst = None
    for bd in dmg["bearings"]:  # the first bearing with the largest damage
        if worst is None or bd["damage"] > worst["damage"]:
            worst = bd
    jobs = c.get(f"/api/v1/machines/{mid}/jobs", params={"limit": 1000}).json()
    st = [j["status"] for j in jobs]
    return {"model_version": c.get(f"/api/v1/machines/{mid}").json()["model_version"],
            "worst_bearing": worst["bearing"] if worst else None,
            "worst_damage": worst["damage"] if worst else None,
            "worst_residual_life_hours": worst["residual_life_hours"] if worst else None,
            "worst_survival_probability": worst["survival_probability"] if worst else None,
            "last_data_at": last or None,
            "jobs_unfinished": st.count("queued") + st.count("running"),
            "jobs_failed": st.count("failed")}


def _assert_rows(svc: RunningService, got: dict[int, dict[str, Any]],
                 lasts: dict[int, float]) -> None:
    for mid, last in lasts.items():
        want = _expected(svc, mid, last)
        row = got[mid]
        for key, v in want.items():
            if isinstance(v, float):
                assert row[key] == pytest.approx(v, rel=REL, abs=0.0), (mid, key, row, want)
            else:
                assert row[key] == v, (mid, key, row, want)


def test_fleet_statement_count_is_constant_and_rows_match_damage(svc: RunningService) -> None:
    c = svc.client
    lasts: dict[int, float] = {}

    def add(n: int) -> None:
        for _ in range(n):
            k = len(lasts)
            mid = c.post("/api/v1/machines", json={"name": f"fleet-{k}",
                                                    "description": TEST_MACHINE}).json()["id"]
            lasts[mid] = _seed(svc, mid, k)

    add(3)  # machine 0: two resets (one straddling a segment), 1: none, 2: a straddling reset
    n_small, got = _fleet_counted(svc)
    _assert_rows(svc, got, lasts)
    assert got[next(iter(lasts))]["worst_bearing"] is not None
    add(17)  # 20 machines: replacements, no-data machines, every job state
    n_large, got = _fleet_counted(svc)
    assert len(got) == 20
    _assert_rows(svc, got, lasts)
    assert n_small == n_large, (n_small, n_large)
    assert n_small >= 5, n_small  # the filter keeps the request's statements
    assert n_large <= 12, n_large  # auth + machines + 3 grouped + <= 4 damage statements
    # the data exercise every branch: a straddled replacement lowers the worst damage below
    # the whole history, and machines without data have no worst bearing
    dmg0 = c.get(f"/api/v1/machines/{next(iter(lasts))}/damage").json()["bearings"]
    assert any(b["since"] is not None and b["damage"] < b["damage_total_history"]
               for b in dmg0)
    assert any(r["worst_bearing"] is None for r in got.values())
