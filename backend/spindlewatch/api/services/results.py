"""Results: forces and bearing histories (server-side min/max downsampling), damage, fleet.

Residual life at the recent duty (``life.residual``): damage rate r = D / spindle-running hours
since the last replacement (Palmgren-Miner), residual = (1 - D) / r hours, calendar days at the
duty observed in the data (running hours per calendar day spanned). Band: bearing forces scaled
by 1 +- 0.046 (seed 000's drive-vs-dynamometer difference; damage scales exactly with the cube)
and Weibull slope 10/9..1.5. Survival: ``life.residual.survival_probability``, the
three-parameter Weibull law consistent with ISO 281's a1, S = exp(ln 0.9 ((D - 0.05)/0.95)^1.5)
for D > 0.05, S = 1 below (not the former two-parameter exp(ln 0.9 D^1.5)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from spindlewatch.api.deps import ServiceState
from spindlewatch.api.problems import Problem, field_error
from spindlewatch.api.schemas import (
    BearingDamage,
    DamageOut,
    FleetMachine,
    FleetOut,
    ForcesOut,
    HistoryOut,
    Series,
)
from spindlewatch.api.services import machines
from spindlewatch.store import repos
from spindlewatch.store.aggregates import downsample_minmax, pick_level
from spindlewatch.store.models import (
    BearingAgg,
    DamageLedger,
    MaintenanceEvent,
    TraceResult,
    TraceRow,
)

MAX_FORCE_SAMPLES = 25_000_000
"""Full-rate samples a forces query may read (about 28 h at 250 Hz); longer: 422."""

LOAD_DELTA = 0.046
"""Relative force uncertainty of the drive-based estimate (seed 000: 4.6 % vs dynamometer)."""


def data_range(s: Session, machine_id: int) -> tuple[float, float]:
    lo, hi = s.execute(select(func.min(TraceResult.t_start), func.max(TraceResult.t_end))
                       .where(TraceResult.machine_id == machine_id)).one()
    if lo is None:
        return 0.0, 1.0
    return float(lo), float(hi) + 1.0


def _range(s: Session, machine_id: int, start: float | None, end: float | None
           ) -> tuple[float, float]:
    lo, hi = data_range(s, machine_id)
    t0 = lo if start is None else start
    t1 = hi if end is None else end
    if not t1 > t0:
        raise Problem(422, "invalid-range", "Invalid time range",
                      f"end ({t1}) must be after start ({t0})",
                      [field_error("query.end", "not after start", "give end > start")])
    return t0, t1


def forces(state: ServiceState, s: Session, machine_id: int, start: float | None,
           end: float | None, max_points: int) -> ForcesOut:
    """Estimated process force per axis in [start, end), at most max_points per series."""
    import pyarrow.parquet as pq

    machines.get(s, machine_id)
    t0, t1 = _range(s, machine_id, start, end)
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    found = repos.results_in_range(s, machine_id, t0, t1)
    samples = sum(s.get_one(TraceRow, r.trace_id).n_samples for r in found)
    if samples > MAX_FORCE_SAMPLES:
        raise Problem(422, "range-too-large", "Time range too large",
                      f"[{t0}, {t1}) covers {samples} full-rate samples "
                      f"(limit {MAX_FORCE_SAMPLES})",
                      [field_error("query.start", "range too large for full-rate forces",
                                   "narrow start/end (about a day of 250 Hz data at most), "
                                   "or use the bearing histories for long ranges")])
    for r in found:
        tr = s.get_one(TraceRow, r.trace_id)
        table = pq.read_table(state.blobs.local_path(r.blob_key))
        t = tr.t_start + table.column("time_s").to_numpy()
        keep = (t >= t0) & (t < t1)
        for name in table.column_names:
            if name.startswith("f") and name.endswith("_n") and len(name) == 4:
                parts.setdefault(name[1], []).append((t[keep], table.column(name).to_numpy()[keep]))
    axes: dict[str, Series] = {}
    for a, chunks in sorted(parts.items()):
        t = np.concatenate([c[0] for c in chunks])
        v = np.concatenate([c[1] for c in chunks])
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        d = downsample_minmax(t, np.ones_like(v), v, v, v, t0, t1, max_points)
        axes[a] = Series(**d)
    return ForcesOut(machine_id=machine_id, start=t0, end=t1, max_points=max_points, axes=axes)


def history(s: Session, machine_id: int, bearing: str, quantity: str, start: float | None,
            end: float | None, max_points: int) -> HistoryOut:
    """Per-bucket mean/min/max (and RMS) of one bearing's Fr, Fa or P in [start, end)."""
    machines.get(s, machine_id)
    names = repos.bearing_names(s, machine_id)
    if names and bearing not in names:
        raise Problem(404, "unknown-bearing", "Unknown bearing",
                      f"machine {machine_id} has no bearing {bearing!r}",
                      [field_error("path.bearing", "unknown", f"use one of {names}")])
    t0, t1 = _range(s, machine_id, start, end)
    level = pick_level(t0, t1, max_points)
    h = repos.history(s, machine_id, bearing, level, t0, t1, quantity)
    keep = h["t"] + level > t0
    t, n, sm, sq, mn, mx = (h[k][keep] for k in ("t", "n", "sum", "sumsq", "min", "max"))
    d = downsample_minmax(t, n, sm, mn, mx, t0, t1, max_points)
    if t.shape[0] <= max_points:
        d["rms"] = np.sqrt(sq / n).tolist()
        d["n"] = n.astype(int).tolist()
    events = maintenance_list(s, machine_id, t0, t1)
    unit = {"damage": "-", "revs": "rev"}.get(quantity, "N")
    return HistoryOut(machine_id=machine_id, bearing=bearing, quantity=quantity, unit=unit,
                      level_s=level, start=t0, end=t1, series=Series(**d), events=events)


def maintenance_list(s: Session, machine_id: int, t0: float | None = None,
                     t1: float | None = None) -> list[dict[str, Any]]:
    q = select(MaintenanceEvent).where(MaintenanceEvent.machine_id == machine_id)
    if t0 is not None and t1 is not None:
        q = q.where(MaintenanceEvent.at >= t0, MaintenanceEvent.at < t1)
    return [{"id": e.id, "kind": e.kind, "bearing": e.bearing, "at": e.at, "note": e.note}
            for e in s.scalars(q.order_by(MaintenanceEvent.at))]


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class Life:
    """Residual life at the recent duty (module docstring): rate [1/h], duty [h/day], the
    nominal/high/low damage states (loads x 1, 1 + 0.046, 1 - 0.046; damage ~ load^3) and the
    ``life.residual.residual_life_band`` of them."""

    rate: float
    duty: float
    nominal: Any
    high: Any
    low: Any
    band: Any


def residual_life(dmg: float, hours: float, t_from: float, t_last: float) -> Life | None:
    """Residual life of a bearing with damage ``dmg`` [-] over ``hours`` running hours [h] of
    data spanning epochs ``t_from`` (the replacement, or the first segment) .. ``t_last`` [s].

    Duty = running hours per calendar day spanned, clipped to [1/60, 24] h/day. None without
    running hours (no rate). Shared by GET /machines/{id}/damage and GET /fleet.
    """
    from spindlewatch.life.residual import DamageState, residual_life_band

    if not hours > 0:
        return None
    rate = dmg / hours
    span_days = max((t_last - t_from) / 86400.0, hours / 24.0)
    duty = min(max(hours / span_days, 1.0 / 60.0), 24.0) if span_days > 0 else 24.0
    up, dn = (1.0 + LOAD_DELTA) ** 3, (1.0 - LOAD_DELTA) ** 3
    nom = DamageState(dmg, rate)
    high = DamageState(dmg * up, rate * up)
    low = DamageState(dmg * dn, rate * dn)
    return Life(rate, duty, nom, high, low, residual_life_band(nom, high, low, duty))


def bearing_damage(s: Session, machine_id: int, bearing: str) -> BearingDamage:
    """Damage since the last replacement, residual life with band and the survival forecast."""
    from spindlewatch.life.residual import survival_forecast, survival_probability

    since = repos.replacement_time(s, machine_id, bearing)
    dmg = repos.damage_since(s, machine_id, bearing, since)
    total = repos.damage_since(s, machine_id, bearing, None)
    rows = [r for r in repos.ledger(s, machine_id, bearing)
            if since is None or r.t_end >= since]
    hours = 0.0
    revs = 0.0
    t_cum: list[float] = []
    d_cum: list[float] = []
    acc = 0.0
    for r in rows:
        if since is None or r.t_start >= since:
            hours += r.running_s / 3600.0
            revs += r.revs
            acc += r.damage
        else:  # straddles the replacement: its 1 s buckets from then on (as repos.damage_since)
            n_after, revs_after = s.execute(
                select(func.coalesce(func.sum(BearingAgg.n), 0),
                       func.coalesce(func.sum(BearingAgg.revs), 0.0))
                .where(BearingAgg.trace_id == r.trace_id, BearingAgg.bearing == bearing,
                       BearingAgg.level_s == 1, BearingAgg.bucket_t >= since)).one()
            hours += float(n_after) / s.get_one(TraceRow, r.trace_id).fs_hz / 3600.0
            revs += float(revs_after)
        t_cum.append(r.t_end)
        d_cum.append(acc)
    if d_cum:
        d_cum[-1] = dmg
    life = residual_life(dmg, hours, since if since is not None else rows[0].t_start,
                         max(r.t_end for r in rows)) if rows else None
    forecast: dict[str, list[float]] = {"t": t_cum, "damage": d_cum}
    residual = residual_days = res_low = res_high = None
    if life is not None:
        band = life.band
        residual, residual_days = _finite(band.nominal.running_h), \
            _finite(band.nominal.calendar_days)
        res_low, res_high = _finite(band.low.running_h), _finite(band.high.running_h)
        if life.rate > 0:
            fc = survival_forecast(life.nominal, life.high, life.low, life.duty, n_points=50)
            t_last = rows[-1].t_end
            forecast.update(future_t=(t_last + fc.days * 86400.0).tolist(),
                            future_damage=fc.damage.tolist(),
                            future_survival=fc.survival.tolist(),
                            future_survival_low=fc.survival_low.tolist(),
                            future_survival_high=fc.survival_high.tolist())
        forecast["duty_h_per_day"] = [life.duty]
    return BearingDamage(bearing=bearing, damage=dmg, damage_total_history=total, since=since,
                         revs=revs, operating_hours=hours,
                         damage_rate_per_hour=None if life is None else life.rate,
                         residual_life_hours=residual, residual_life_days=residual_days,
                         residual_life_low_hours=res_low, residual_life_high_hours=res_high,
                         survival_probability=float(survival_probability(dmg)),
                         forecast=forecast)


def damage(s: Session, machine_id: int) -> DamageOut:
    machines.get(s, machine_id)
    cur = repos.current_model(s, machine_id)
    return DamageOut(machine_id=machine_id, model_version=cur.version if cur else None,
                     bearings=[bearing_damage(s, machine_id, b)
                               for b in repos.bearing_names(s, machine_id)])


def fleet(s: Session) -> FleetOut:
    """Every machine with its worst bearing (largest damage since replacement; the first in
    first-seen order on a tie), model version, last data and job counts.

    A constant number of statements whatever the fleet size (at most eight: machines, model
    versions, job counts, last data, and ``repos.bearing_totals``), where the former loop ran
    ~8 per bearing and 3 per machine. The figures are those of GET /machines/{id}/damage for
    that bearing (same residual-life rule, :func:`residual_life`).
    """
    from spindlewatch.life.residual import survival_probability

    ms = repos.list_machines(s)
    ids = [m.id for m in ms]
    versions = repos.model_versions(s, ids)
    counts = repos.job_counts(s, ids)
    last = repos.last_data_times(s, ids)
    totals = repos.bearing_totals(s, ids)
    out = []
    for m in ms:
        worst: repos.BearingTotals | None = None
        for bt in totals.get(m.id, []):
            if worst is None or bt.damage > worst.damage:
                worst = bt
        life = None
        if worst is not None and worst.t_first is not None and worst.t_last is not None:
            life = residual_life(worst.damage, worst.hours,
                                 worst.since if worst.since is not None else worst.t_first,
                                 worst.t_last)
        jc = counts.get(m.id, {})
        out.append(FleetMachine(
            id=m.id, name=m.name, model_version=versions.get(m.id),
            worst_bearing=worst.bearing if worst else None,
            worst_damage=worst.damage if worst else None,
            worst_residual_life_hours=None if life is None
            else _finite(life.band.nominal.running_h),
            worst_survival_probability=float(survival_probability(worst.damage)) if worst
            else None,
            last_data_at=last.get(m.id),
            jobs_unfinished=jc.get("queued", 0) + jc.get("running", 0),
            jobs_failed=jc.get("failed", 0)))
    return FleetOut(machines=out)


def ledger_rows(s: Session, machine_id: int, bearing: str) -> list[DamageLedger]:
    return list(repos.ledger(s, machine_id, bearing))
