"""What the dashboard (issue 7) needs beyond the plain resources: fleet health in one call, the
static safety over time, and one trace taken apart (torque vs drive model, module contributions,
estimated vs reference force with the seed 000 metrics, bearing loads).

Health status of a machine (fleet page), from its worst bearing (largest Miner damage D since
the last replacement, i.e. the shortest residual life at a common duty) and its active alerts:

- ``critical``: survival probability S < 0.90 (the rated L10 reached: S = exp(ln 0.9 D^1.5)),
  or residual life < ``CRITICAL_DAYS`` calendar days, or an active alert;
- ``warning``: D > ``WARNING_DAMAGE`` or residual life < ``WARNING_DAYS`` calendar days;
- ``ok``: otherwise; ``no-data``: no processed results yet.

Static safety over time: per stored bucket s0 = C0 / P0 with P0 = max(X0 Fr_max + Y0 Fa_max, Fr_max)
(ISO 76:2006, single-row X0/Y0 as the pipeline and the alert rules rate each bearing). Fr_max and
Fa_max of a bucket need not be simultaneous, so the bucket's s0 is a LOWER bound of the true
minimum s0 in it (conservative; exact at 1 s buckets up to that coincidence).

Downsampling of full-rate trace series: equal time bins over [start, end), min / max / mean per
bin (``store.aggregates.downsample_minmax`` with n = 1 per sample), at most ``max_points`` bins,
so a chart draws the min-max envelope and never more than 2 x max_points values per series.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from spindlewatch.api.deps import ServiceState
from spindlewatch.api.problems import Problem, field_error, not_found
from spindlewatch.api.security import Principal
from spindlewatch.api.services import machines
from spindlewatch.api.services.results import _finite, residual_life
from spindlewatch.store import repos
from spindlewatch.store.aggregates import downsample_minmax, pick_level
from spindlewatch.store.models import (
    DriveModelRow,
    Job,
    Machine,
    TraceResult,
    TraceRow,
)
from spindlewatch.store.models_alerts import Alert

FloatArray = npt.NDArray[np.float64]

CRITICAL_DAYS = 30.0
WARNING_DAYS = 180.0
WARNING_DAMAGE = 0.5
SURVIVAL_CRITICAL = 0.90
TRACE_CACHE_SIZE = 8
"""Traces whose full-rate decomposition is kept in memory (zooming re-reads only the bins)."""


# --- fleet ----------------------------------------------------------------------------------
def status_of(damage: float | None, survival: float | None, residual_days: float | None,
              active_alerts: int) -> str:
    """Health status from the worst bearing and the active alerts (module docstring rule)."""
    if damage is None:
        return "no-data"
    if active_alerts > 0 or (survival is not None and survival < SURVIVAL_CRITICAL) or \
            (residual_days is not None and residual_days < CRITICAL_DAYS):
        return "critical"
    if damage > WARNING_DAMAGE or (residual_days is not None and residual_days < WARNING_DAYS):
        return "warning"
    return "ok"


@dataclass(frozen=True)
class BearingSummary:
    """The fleet row's figures of one bearing (as in GET /machines/{id}/damage)."""

    bearing: str
    damage: float
    residual_life_hours: float | None
    residual_life_days: float | None
    residual_life_low_hours: float | None
    residual_life_high_hours: float | None
    survival_probability: float | None

    @classmethod
    def of(cls, bd: Any) -> BearingSummary:
        return cls(bd.bearing, bd.damage, bd.residual_life_hours, bd.residual_life_days,
                   bd.residual_life_low_hours, bd.residual_life_high_hours,
                   bd.survival_probability)


def summary_from_totals(bt: repos.BearingTotals) -> BearingSummary:
    """The fleet row's figures of one bearing from its ledger totals since replacement: the
    rule of GET /machines/{id}/damage (``api.services.results.residual_life``; survival
    S = exp(ln 0.9 D^1.5)) without the chart forecast."""
    from spindlewatch.life.residual import survival_probability

    life = None
    if bt.t_first is not None and bt.t_last is not None:
        life = residual_life(bt.damage, bt.hours,
                             bt.since if bt.since is not None else bt.t_first, bt.t_last)
    band = life.band if life is not None else None
    return BearingSummary(
        bt.bearing, bt.damage,
        _finite(band.nominal.running_h) if band is not None else None,
        _finite(band.nominal.calendar_days) if band is not None else None,
        _finite(band.low.running_h) if band is not None else None,
        _finite(band.high.running_h) if band is not None else None,
        float(survival_probability(bt.damage)))


def fleet(s: Session, p: Principal) -> dict[str, Any]:
    """Every machine the principal may see with its worst bearing's health, status, active
    alerts, job counts and the time of its last data.

    Cost: a constant number of grouped queries whatever the fleet size (the bearing totals
    since replacement are ``repos.bearing_totals``, shared with GET /fleet).
    """
    q = select(Machine).order_by(Machine.id)
    if p.machine_ids is not None:
        q = q.where(Machine.id.in_(sorted(p.machine_ids)))
    ms = list(s.scalars(q))
    ids = [m.id for m in ms]
    totals = repos.bearing_totals(s, ids)
    last = {int(k): float(v) for k, v in s.execute(
        select(TraceResult.machine_id, func.max(TraceResult.t_end))
        .where(TraceResult.machine_id.in_(ids)).group_by(TraceResult.machine_id))}
    jobs: dict[int, dict[str, int]] = {}
    for mid, st, n in s.execute(select(Job.machine_id, Job.status, func.count())
                                .where(Job.machine_id.in_(ids))
                                .group_by(Job.machine_id, Job.status)):
        jobs.setdefault(int(mid), {})[str(st)] = int(n)
    alerts = {int(k): int(v) for k, v in s.execute(
        select(Alert.machine_id, func.count()).where(Alert.machine_id.in_(ids),
                                                     Alert.status.in_(("open", "acknowledged")))
        .group_by(Alert.machine_id))}
    models = {int(k): int(v) for k, v in s.execute(
        select(DriveModelRow.machine_id, func.max(DriveModelRow.version))
        .where(DriveModelRow.machine_id.in_(ids)).group_by(DriveModelRow.machine_id))}
    out = []
    for m in ms:
        worst: BearingSummary | None = None
        for bt in totals.get(m.id, []):  # largest damage since replacement, first on a tie
            if worst is None or bt.damage > worst.damage:
                worst = summary_from_totals(bt)
        n_alerts = int(alerts.get(m.id, 0))
        jc = jobs.get(m.id, {})
        tz = m.description.get("timezone") if isinstance(m.description, dict) else None
        out.append({
            "id": m.id, "name": m.name, "timezone": tz if isinstance(tz, str) else None,
            "model_version": models.get(m.id),
            "worst_bearing": worst.bearing if worst else None,
            "damage": worst.damage if worst else None,
            "residual_life_hours": worst.residual_life_hours if worst else None,
            "residual_life_days": worst.residual_life_days if worst else None,
            "residual_life_low_hours": worst.residual_life_low_hours if worst else None,
            "residual_life_high_hours": worst.residual_life_high_hours if worst else None,
            "survival_probability": worst.survival_probability if worst else None,
            "status": status_of(worst.damage if worst else None,
                                worst.survival_probability if worst else None,
                                worst.residual_life_days if worst else None, n_alerts),
            "active_alerts": n_alerts,
            "last_data_at": float(last[m.id]) if m.id in last else None,
            "jobs_unfinished": jc.get("queued", 0) + jc.get("running", 0),
            "jobs_failed": jc.get("failed", 0),
        })
    return {"machines": out, "thresholds": {
        "critical_days": CRITICAL_DAYS, "warning_days": WARNING_DAYS,
        "warning_damage": WARNING_DAMAGE, "survival_critical": SURVIVAL_CRITICAL}}


# --- static safety over time ----------------------------------------------------------------
def _range(s: Session, machine_id: int, start: float | None, end: float | None
           ) -> tuple[float, float]:
    from spindlewatch.api.services.results import _range as rng

    return rng(s, machine_id, start, end)


def s0_history(s: Session, machine_id: int, bearing: str, start: float | None,
               end: float | None, max_points: int) -> dict[str, Any]:
    """Lower bound of the static safety s0 = C0/P0 per bucket (module docstring) [-]."""
    from spindlewatch.life.bearings import bearing_ratings_for
    from spindlewatch.life.static import static_safety
    from spindlewatch.machine import MachineDescription

    m = machines.get(s, machine_id)
    names = repos.bearing_names(s, machine_id)
    if bearing not in names:
        raise Problem(404, "unknown-bearing", "Unknown bearing",
                      f"machine {machine_id} has no results for bearing {bearing!r}",
                      [field_error("path.bearing", "unknown",
                                   f"use one of {names}" if names else "upload data first")])
    ratings = bearing_ratings_for(MachineDescription.from_dict(m.description))
    i = names.index(bearing)
    if i >= len(ratings):
        raise Problem(409, "bearing-rating-missing", "Bearing rating missing",
                      f"the machine's spindle rates {len(ratings)} bearings; {bearing!r} is "
                      f"number {i + 1}", [field_error("description.spindle", "fewer bearings",
                                                      "re-process with the current spindle")])
    t0, t1 = _range(s, machine_id, start, end)
    level = pick_level(t0, t1, max_points)
    fr = repos.history(s, machine_id, bearing, level, t0, t1, "fr")
    fa = repos.history(s, machine_id, bearing, level, t0, t1, "fa")
    keep = fr["t"] + level > t0
    t = fr["t"][keep]
    s0 = static_safety(fr["max"][keep], fa["max"][keep], ratings[i], "single")
    s0 = np.where(np.isfinite(s0), s0, np.nan)
    ok = np.isfinite(s0)
    d = downsample_minmax(t[ok], np.ones(int(ok.sum())), s0[ok], s0[ok], s0[ok], t0, t1,
                          max_points)
    return {"machine_id": machine_id, "bearing": bearing, "unit": "-", "level_s": level,
            "start": t0, "end": t1, "c0_n": ratings[i].C0_n, "series": d,
            "events": _events(s, machine_id, t0, t1)}


def _events(s: Session, machine_id: int, t0: float, t1: float) -> list[dict[str, Any]]:
    from spindlewatch.api.services.results import maintenance_list

    return maintenance_list(s, machine_id, t0, t1)


# --- one trace taken apart ------------------------------------------------------------------
@dataclass(frozen=True)
class TraceParts:
    """Full-rate decomposition of one trace (cached): times [s from trace start], per axis the
    measured torque, model torque and each module's torque [N*m], estimated and reference
    force [N], bearing loads [N] from the stored results, the seed 000 metrics, and per axis
    the samples the estimator flags as a stalled axis (``drive.stalled``: standstill while the
    other XY axis cuts, where static friction may carry part of the load)."""

    time_s: FloatArray
    torque: dict[str, FloatArray]
    model_torque: dict[str, FloatArray]
    components: dict[str, dict[str, FloatArray]]
    force: dict[str, FloatArray]
    ref_force: dict[str, FloatArray]
    result_time_s: FloatArray
    bearings: dict[str, dict[str, FloatArray]]
    metrics: dict[str, Any]
    model_version: int | None
    note: str
    stalled: dict[str, npt.NDArray[np.bool_]] = field(default_factory=dict)


_CACHE: OrderedDict[tuple[int, int | None, str, int | None], TraceParts] = OrderedDict()
_LOCK = threading.Lock()


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def trace_parts(state: ServiceState, s: Session, row: TraceRow) -> TraceParts:
    """Estimate ``row`` with its recorded drive model (components on), score against the
    reference force if the trace has one, and read its stored bearing loads."""
    import pyarrow.parquet as pq

    from spindlewatch.drive.estimate import direct_motor_force, estimate
    from spindlewatch.drive.metrics import score
    from spindlewatch.drive.model import DriveModel
    from spindlewatch.jobs.tasks import load_trace
    from spindlewatch.machine import MachineDescription

    version = row.model_version
    mrow = repos.model_version(s, row.machine_id, version) if version is not None else None
    if mrow is None:
        mrow = repos.current_model(s, row.machine_id)
    res = s.scalars(select(TraceResult).where(TraceResult.trace_id == row.id)).first()
    key = (row.id, mrow.version if mrow else None, row.sha256, res.job_id if res else None)
    with _LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    trace = load_trace(state.blobs, row)
    machine = MachineDescription.from_dict(s.get_one(Machine, row.machine_id).description)
    torque = {a: np.asarray(trace.axes[a].torque_nm, dtype=np.float64) for a in trace.axis_names}
    model_torque: dict[str, FloatArray] = {}
    comps: dict[str, dict[str, FloatArray]] = {}
    force: dict[str, FloatArray] = {}
    metrics: dict[str, Any] = {}
    stalled: dict[str, npt.NDArray[np.bool_]] = {}
    note = ""
    ref = {a: np.asarray(v, dtype=np.float64) for a, v in (trace.ref_force_n or {}).items()}
    if mrow is None:
        note = "no drive model yet: upload an identification trace"
    else:
        model = DriveModel.from_json(mrow.model_json)
        try:
            est = estimate(trace, machine, model, components=True)
        except ValueError as e:
            note = f"drive model v{mrow.version} does not fit this trace: {e}"
        else:
            force = {a: np.asarray(v, dtype=np.float64) for a, v in est.force_n.items()}
            stalled = {a: np.asarray(w, dtype=np.bool_) for a, w in est.crossref.items()
                       if w.any()}
            for a, c in est.components.items():
                mods = {k: np.asarray(v, dtype=np.float64) for k, v in c.items()
                        if k != "process"}
                comps[a] = mods
                model_torque[a] = (np.sum(np.stack(list(mods.values())), axis=0) if mods
                                   else np.zeros_like(torque[a]))
            if ref:
                fs = float(trace.fs)
                metrics = _jsonable(score(ref, force, fs,
                                          direct=direct_motor_force(trace, machine)))
    bearings: dict[str, dict[str, FloatArray]] = {}
    rt = np.zeros(0)
    if res is not None:
        table = pq.read_table(state.blobs.local_path(res.blob_key))
        rt = table.column("time_s").to_numpy().astype(np.float64)
        for name in table.column_names:
            for q in ("fr", "fa", "p"):
                suf = f"_{q}_n"
                if name.endswith(suf):
                    bearings.setdefault(name[: -len(suf)], {})[q] = \
                        table.column(name).to_numpy().astype(np.float64)
    parts = TraceParts(np.asarray(trace.time_s, dtype=np.float64), torque, model_torque, comps,
                       force, ref, rt, bearings, metrics, mrow.version if mrow else None, note,
                       stalled)
    with _LOCK:
        _CACHE[key] = parts
        while len(_CACHE) > TRACE_CACHE_SIZE:
            _CACHE.popitem(last=False)
    return parts


def stalled_windows(t: FloatArray, mask: npt.NDArray[np.bool_], fs: float, t0: float,
                    t1: float) -> list[list[float]]:
    """Runs of ``mask`` as [start, end) intervals [s] clipped to [t0, t1); a run's end is its
    last flagged sample plus one sample period 1/fs."""
    if not mask.any():
        return []
    edges = np.diff(mask.astype(np.int8), prepend=np.int8(0), append=np.int8(0))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    out = []
    for i, j in zip(starts, stops, strict=True):
        a, b = max(float(t[i]), t0), min(float(t[j]) + 1.0 / fs, t1)
        if b > a:
            out.append([a, b])
    return out


def _series(t: FloatArray, v: FloatArray, t0: float, t1: float, max_points: int
            ) -> dict[str, list[float]]:
    keep = (t >= t0) & (t < t1)
    tk, vk = t[keep], v[keep]
    return downsample_minmax(tk, np.ones_like(vk), vk, vk, vk, t0, t1, max_points)


def trace_detail(state: ServiceState, s: Session, trace_id: int, start: float | None,
                 end: float | None, max_points: int) -> dict[str, Any]:
    """The trace page's data in [start, end) [s from trace start], <= max_points per series."""
    from spindlewatch.api.routers.traces import trace_out

    row = s.get(TraceRow, trace_id)
    if row is None:
        raise not_found("trace", trace_id, "List a machine's traces with "
                        "GET /api/v1/machines/{id}/traces.")
    p = trace_parts(state, s, row)
    t = p.time_s
    lo = float(t[0]) if t.shape[0] else 0.0  # trace time of the first sample [s]
    hi = float(t[-1]) + 1.0 / max(row.fs_hz, 1e-9) if t.shape[0] else 1.0
    t0 = lo if start is None else float(start)
    t1 = hi if end is None else float(end)
    if not t1 > t0:
        raise Problem(422, "invalid-range", "Invalid time range",
                      f"end ({t1}) must be after start ({t0})",
                      [field_error("query.end", "not after start", "give end > start")])
    axes: dict[str, Any] = {}
    for a in p.torque:
        ax: dict[str, Any] = {"torque": _series(t, p.torque[a], t0, t1, max_points)}
        if a in p.model_torque:
            ax["model_torque"] = _series(t, p.model_torque[a], t0, t1, max_points)
            ax["residual_torque"] = _series(t, p.torque[a] - p.model_torque[a], t0, t1,
                                            max_points)
            ax["components"] = {k: _series(t, v, t0, t1, max_points)
                                for k, v in p.components[a].items()}
        if a in p.force:
            ax["force"] = _series(t, p.force[a], t0, t1, max_points)
        if a in p.ref_force:
            ax["ref_force"] = _series(t, p.ref_force[a], t0, t1, max_points)
        ax["stalled"] = (stalled_windows(t, p.stalled[a], row.fs_hz, t0, t1)
                         if a in p.stalled else [])
        axes[a] = ax
    bearings = {b: {q: _series(p.result_time_s, v, t0, t1, max_points) for q, v in d.items()}
                for b, d in p.bearings.items()}
    return {"trace": trace_out(row).model_dump(), "model_version": p.model_version,
            "start": t0, "end": t1, "t_min": lo, "t_max": hi, "max_points": max_points,
            "units": {"time": "s", "torque": "N*m", "force": "N", "bearing": "N"},
            "axes": axes, "bearings": bearings, "metrics": p.metrics, "note": p.note}
