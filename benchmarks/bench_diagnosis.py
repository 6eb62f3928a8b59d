"""Diagnosis bar (issue 8) over random hidden-effect cases the workflow has not seen.

For every catalogue effect: simulated X traces of an otherwise basic plant with only that effect
hidden at random amplitude/period/position (benchmarks/diagnosis_cases.py; seeds from 1000 on,
never used while developing, which used seeds 11-13), diagnosed with ``--base basic`` (air-cut
effects), against a model identified on the clean plant (``inertia_mismatch``: mass added since)
or on a milling trace with reference force against an air-cut model (``load_dependent_friction``:
the 3-axis identification air cut and ``load_process_trace``, milling passes in which every axis
moves while it cuts, since the friction grows with the OTHER axes' force).

Printed per effect: named first [%], period error (ripple), amplitude error, held-out gap
reduction on a fresh trace of the same plant (other noise seed) on the effect's rows, the same
after removing the clean plant's gap in quadrature (the part the catalogue can explain), and the
process-force error reduction on a milling trace (stalled-axis scenario, X force vs truth).
Then: clean traces (nothing named), two hidden effects (both found, order of importance =
RMS of each effect's own torque, from noise-identical simulations), and the wall time of a 200 s
3-axis identification trace.

Run: ``python -m benchmarks diagnosis`` (env ``DIAG_N`` cases per effect, default 20;
``DIAG_FORCE_N`` of them also on a milling trace, default max(3, DIAG_N // 3); ``DIAG_SEED0``
the first seed, default 1000;
``DIAG_EFFECTS=a,b`` only those effects' sections; the names ``clean`` (air cuts) and
``clean_process`` (milling traces with reference force, load-friction workflow) select the
clean-trace sections).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import math
import time
from typing import Any

import numpy as np

from benchmarks.diagnosis_cases import (
    EFFECT_NAMES,
    air_trace,
    basic_plant,
    load_process_trace,
    machines,
    make_case,
    process_trace,
    x_only,
)
from spindlewatch.diagnosis.compare import other_forces
from spindlewatch.diagnosis.effects._common import constant_speed_rows
from spindlewatch.diagnosis.workflow import diagnose, fit_basic
from spindlewatch.drive.estimate import estimate, is_cross_axis, run_chain, trace_fs
from spindlewatch.drive.metrics import active_mask, lowpass_zero_phase
from spindlewatch.drive.model import DriveModel
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import MachineDescription
from spindlewatch.simulate.scenarios import run_scenario
from spindlewatch.traces.trace import Trace

AIR = ("stribeck_friction", "position_dependent_friction", "position_periodic_ripple",
       "reversal_hysteresis", "thermal_drift")
SEED0 = int(os.environ.get("DIAG_SEED0", "1000"))
"""First case seed (env ``DIAG_SEED0``: the same recipe on other unseen seeds, >= 1000)."""


def _gap(trace: Trace, machine: MachineDescription, model: DriveModel, rows_kind: str) -> float:
    sig = AxisSignals.from_trace(trace, "x", machine.axes["x"], fs=trace_fs(trace))
    others = (other_forces(trace, machine, {b: am.effects for b, am in model.axes.items()}, "x")
              if is_cross_axis(model.axes["x"].effects) else None)  # as drive.estimate
    r, _ = run_chain(sig, model.axes["x"].effects, others)
    if trace.ref_force_n is not None and np.any(trace.ref_force_n["x"] != 0):
        cfg = machine.axes["x"]  # as diagnosis.compare: the force error at 1 Hz, torque units
        r = lowpass_zero_phase(r - trace.ref_force_n["x"] * cfg.tool_force_sign
                               / cfg.force_per_torque, sig.fs)
    rows = constant_speed_rows(sig) if rows_kind == "const" else np.abs(sig.v_set) > 1e-9
    return float(np.sqrt(np.mean(r[rows] ** 2)))


def _force_err(trace: Trace, machine: MachineDescription, model: DriveModel) -> float:
    assert trace.ref_force_n is not None
    ref = trace.ref_force_n["x"]
    fs = trace_fs(trace)
    est = estimate(trace, machine, model).force_n["x"]
    m = active_mask({"x": ref}, fs)
    d = lowpass_zero_phase(est, fs) - lowpass_zero_phase(ref, fs)
    return float(np.sqrt(np.mean(d[m] ** 2)))


def _truth_amp(effect: str, truth: dict[str, float], t_end: float) -> float:
    if effect == "thermal_drift":
        return truth["coulomb_drift_nm"] * (1.0 - math.exp(-t_end / truth["time_constant_s"]))
    return truth.get("amplitude_nm", math.nan)


def _pct(x: list[bool]) -> str:
    return f"{100.0 * sum(x) / max(len(x), 1):5.1f} % ({sum(x)}/{len(x)})"


def _stats(name: str, v: list[float]) -> str:
    a = np.array([x for x in v if math.isfinite(x)])
    if a.size == 0:
        return f"{name}: n/a"
    return (f"{name}: median {np.median(a):.3g}, min {a.min():.3g}, max {a.max():.3g}, "
            f"n {a.size}")


def clean_gap(m1: MachineDescription, seeds: int = 3) -> float:
    """Held-out gap of the basic model on the clean plant (constant-speed rows) [N*m]."""
    out = []
    for k in range(seeds):
        pl = basic_plant()
        tr = air_trace(m1, pl, SEED0 + 900 + k)
        tr2 = air_trace(m1, pl, SEED0 + 950 + k)
        out.append(_gap(tr2, m1, fit_basic(tr, m1), "const"))
    return float(np.median(out))


def bench_single(effect: str, n: int, m: MachineDescription, m1: MachineDescription,
                 g_clean: float) -> dict[str, Any]:
    """The per-effect figures of the module doc."""
    first, per_ok, amp_err, red, red_x, f_red, times = [], [], [], [], [], [], []
    names: list[str] = []
    f_case: list[str] = []
    for k in range(n):
        seed = SEED0 + 37 * k + EFFECT_NAMES.index(effect)
        case = make_case((effect,), seed, m1)
        rows_kind = "moving" if effect in ("inertia_mismatch", "load_dependent_friction") \
            else "const"
        mg = m1
        if effect == "load_dependent_friction":
            # the normal force comes from the OTHER axes: 3-axis model from the identification
            # air cut, diagnosed on milling passes in which every axis moves while cutting
            mg = m
            base = fit_basic(run_scenario("identification", m, case.plant, seed=seed), m)
            tr = load_process_trace(m, case.plant, seed)
            fresh = load_process_trace(m, case.plant, seed + 1)
            t0 = time.perf_counter()
            rep = diagnose(tr, m, base, axes=["x"])
        elif effect == "inertia_mismatch":
            assert case.base_plant is not None
            base = fit_basic(air_trace(m1, case.base_plant, seed + 2), m1)
            tr = air_trace(m1, case.plant, seed)
            fresh = air_trace(m1, case.plant, seed + 1)
            t0 = time.perf_counter()
            rep = diagnose(tr, m1, base)
        else:
            tr = air_trace(m1, case.plant, seed)
            fresh = air_trace(m1, case.plant, seed + 1)
            t0 = time.perf_counter()
            rep = diagnose(tr, m1)
            base = rep.base_model
        times.append(time.perf_counter() - t0)
        named = [f.name for f in rep.findings if f.axis == "x"]
        names.append(",".join(named) or "-")
        first.append(bool(named) and named[0] == effect)
        truth = case.truth[effect]
        summ = next((f.summary for f in rep.findings if f.name == effect), None)
        if summ is not None:
            if effect == "position_periodic_ripple":
                per_ok.append(abs(summ["period_mm"] / truth["period_mm"] - 1.0) <= 0.05)
            if effect == "inertia_mismatch":
                amp_err.append(summ["added_mass_kg"] / truth["added_mass_kg"] - 1.0)
            elif effect == "load_dependent_friction":
                amp_err.append(summ["mu"] / truth["mu_n"] - 1.0)
            else:
                amp_err.append(summ["amplitude_nm"]
                               / _truth_amp(effect, truth, float(tr.time_s[-1])) - 1.0)
        g0 = _gap(fresh, mg, base, rows_kind)
        g1 = _gap(fresh, mg, rep.model, rows_kind)
        red.append(1.0 - g1 / g0)
        gc = g_clean if rows_kind == "const" else 0.0
        e0 = math.sqrt(max(g0 * g0 - gc * gc, 0.0))
        e1 = math.sqrt(max(g1 * g1 - gc * gc, 0.0))
        red_x.append(1.0 - e1 / e0 if e0 > 0 else math.nan)
        if k < int(os.environ.get("DIAG_FORCE_N", max(3, n // 3))):  # milling-force cases
            proc = fresh if effect == "load_dependent_friction" else \
                x_only(process_trace(m1, case.plant, seed + 3))
            f0, f1 = _force_err(proc, mg, base), _force_err(proc, mg, rep.model)
            f_red.append(1.0 - f1 / f0)
            f_case.append(f"{seed}: {f0:.3f} -> {f1:.3f} N")
    return {"first": first, "period": per_ok, "amp": amp_err, "red": red, "red_x": red_x,
            "force": f_red, "force_cases": f_case, "time": times, "names": names}


def bench_clean(n: int, m1: MachineDescription) -> tuple[list[bool], list[str]]:
    """Nothing named on clean traces."""
    ok, names = [], []
    for k in range(n):
        tr = air_trace(m1, basic_plant(), SEED0 + 500 + k)
        rep = diagnose(tr, m1)
        ok.append(not rep.findings)
        names.append(",".join(rep.named) or "-")
    return ok, names


def bench_clean_process(n: int, m: MachineDescription) -> tuple[list[bool], list[str]]:
    """Nothing named on clean milling traces with reference force (the load-friction workflow:
    3-axis identification model, load_process_trace, X diagnosed). Per case also the largest
    held-out gain of any candidate in the first step (how far from the 10 % bar)."""
    ok, names = [], []
    for k in range(n):
        pl = basic_plant()
        seed = SEED0 + 600 + k
        base = fit_basic(run_scenario("identification", m, pl, seed=seed), m)
        rep = diagnose(load_process_trace(m, pl, seed), m, base, axes=["x"])
        ok.append(not rep.findings)
        top = max(rep.steps[0]["candidates"], key=lambda c: c["heldout_gain"]) \
            if rep.steps and rep.steps[0]["candidates"] else None
        best = f"{top['name']} {100.0 * top['heldout_gain']:+.1f} %" if top else "none"
        names.append(f"{seed}:{','.join(rep.named) or '-'} (top {best})")
    return ok, names


def _importance(m1: MachineDescription, case: Any, effect: str, seed: int,
                clean: Trace) -> tuple[float, float]:
    """(gap share, torque RMS) of one hidden effect of a pair [N*m].

    gap share: the gap the basic model, fitted to a trace with ONLY this effect (same draws,
    same noise seed), leaves on the constant-speed rows beyond the clean plant's gap (in
    quadrature) — the part of the effect the base cannot absorb, which is what the workflow
    ranks; torque RMS: the effect's whole torque signature (torque difference to the clean
    plant, noise identical), part of which the base's Coulomb/viscous/inertia terms absorb."""
    from benchmarks.diagnosis_cases import hide

    assert case.base_plant is not None
    rng = np.random.default_rng([seed, 4242])
    plant = case.base_plant
    for i, e in enumerate(case.effects):
        p2, _ = hide(plant, e, rng, m1, case.scales[i])
        if e == effect:  # same draws as make_case, only this effect applied
            plant = p2
    tr = air_trace(m1, plant, seed)
    n = min(tr.n, clean.n)
    sig = AxisSignals.from_trace(clean.slice(0, n), "x", m1.axes["x"])
    rows = constant_speed_rows(sig)
    d = tr.axes["x"].torque_nm[:n] - clean.axes["x"].torque_nm[:n]
    g_e = _gap(tr, m1, fit_basic(tr, m1), "const")
    g_c = _gap(clean, m1, fit_basic(clean, m1), "const")
    return (math.sqrt(max(g_e * g_e - g_c * g_c, 0.0)),
            float(np.sqrt(np.mean(d[rows] ** 2))))


PAIRS = (("position_periodic_ripple", "stribeck_friction"),
         ("stribeck_friction", "position_dependent_friction"),
         ("position_dependent_friction", "thermal_drift"),
         ("thermal_drift", "position_periodic_ripple"),
         ("position_periodic_ripple", "reversal_hysteresis"))


def bench_pairs(n: int, m1: MachineDescription) -> list[dict[str, Any]]:
    """Two hidden effects: both found, in the order of importance."""
    out = []
    for k in range(n):
        pair = PAIRS[k % len(PAIRS)]
        seed = SEED0 + 700 + k
        scales = (1.3, 0.6)
        case = make_case(pair, seed, m1, scales)
        tr = air_trace(m1, case.plant, seed)
        clean = air_trace(m1, basic_plant(), seed)
        both_imp = {e: _importance(m1, case, e, seed, clean) for e in pair}
        imp = {e: v[0] for e, v in both_imp.items()}
        raw = {e: v[1] for e, v in both_imp.items()}
        rep = diagnose(tr, m1)
        named = rep.named
        found = [x for x in named if x in pair]
        out.append({"pair": pair, "importance": imp, "raw": raw, "named": named,
                    "both": set(pair) <= set(named),
                    "order": found == sorted(pair, key=lambda e: -imp[e]),
                    "order_raw": found == sorted(pair, key=lambda e: -raw[e])})
    return out


def bench_time(m: MachineDescription) -> tuple[float, float, list[str]]:
    """Wall time of diagnose on a 200 s 3-axis identification trace (Stribeck hidden on X)."""
    case = make_case(("stribeck_friction",), SEED0 + 999, m)
    tr = run_scenario("identification", m, case.plant, seed=SEED0 + 999, duration_s=200.0)
    t0 = time.perf_counter()
    rep = diagnose(tr, m)
    return float(tr.time_s[-1]), time.perf_counter() - t0, [f"{f.axis}:{f.name}"
                                                            for f in rep.findings]


def bench_stiffness() -> None:
    """Spindle: one bearing's radial stiffness off in the 'measured' test (the FE model with it
    scaled, X/Y/45 deg at 2 kN, device lengths 100/160/220 mm, 0.02 um reading noise)."""
    from spindlewatch.diagnosis.spindle_stiffness import diagnose_stiffness
    from spindlewatch.spindle import calibration as cal
    from spindlewatch.spindle.description import default_spindle

    sp = default_spindle()
    kr = np.array([b.radial_stiffness_n_per_m for b in sp.bearings])
    print("\nspindle stiffness test vs FE model (default spindle, bearings "
          f"{', '.join(sp.bearing_names)}):")
    for k, f in ((0, 0.6), (1, 1.5), (2, 0.5), (3, 0.7)):
        fac = np.ones(len(kr))
        fac[k] = f
        true = sp.with_radial_stiffness((kr * fac).tolist())
        pts = [cal.StiffnessMeasurement(tuple(F), L, tuple(d), 0.0)
               for L in (100.0, 160.0, 220.0) for F, d in cal.standard_test(2000.0, L)]
        y = cal.predict_readings(true, pts) + np.random.default_rng(k).normal(0, 0.02, len(pts))
        meas = [cal.StiffnessMeasurement(p.force_n, p.tool_length_mm, p.direction, float(v))
                for p, v in zip(pts, y, strict=True)]
        d = diagnose_stiffness(sp, meas)
        print(f"  {sp.bearing_names[k]} x{f}: named {d.named} (factor {d.factor:.3f}), TCP RMS "
              f"error {d.rms_before_um:.3f} -> {d.rms_after_um:.4f} um, also fits: "
              f"{d.indistinguishable or 'none'}")


def main() -> None:
    n = int(os.environ.get("DIAG_N", "20"))
    only = os.environ.get("DIAG_EFFECTS")
    m, m1 = machines()
    t_all = time.perf_counter()
    g_clean = clean_gap(m1)
    print(f"clean plant held-out gap (basic model, constant-speed rows): {g_clean:.4f} N*m")
    print(f"{n} random cases per effect, seeds >= {SEED0} (development used 11-13)")
    rows = []
    sel = only.split(",") if only else [*AIR, "inertia_mismatch", "load_dependent_friction"]
    for eff in [e for e in sel if e not in ("clean", "clean_process")]:
        t0 = time.perf_counter()
        r = bench_single(eff, n, m, m1, g_clean)
        rows.append((eff, r))
        amp_ok = [abs(a) <= 0.2 for a in r["amp"] if math.isfinite(a)]
        print(f"\n{eff}  ({time.perf_counter() - t0:.0f} s)")
        print(f"  named first: {_pct(r['first'])}   named: {' '.join(r['names'])}")
        if r["period"]:
            print(f"  period within 5 %: {_pct(r['period'])}")
        print(f"  amplitude within 20 %: {_pct(amp_ok)}   {_stats('rel. error', r['amp'])}")
        print(f"  held-out gap reduction: {_stats('raw', r['red'])}; "
              f">= 50 %: {_pct([x >= 0.5 for x in r['red']])}")
        print(f"  held-out excess-gap reduction (clean gap removed): "
              f"{_stats('', r['red_x'])}; >= 50 %: {_pct([x >= 0.5 for x in r['red_x']])}")
        print(f"  1 Hz process-force RMS error reduction (milling): {_stats('', r['force'])}")
        print(f"    base -> diagnosed per case: {'; '.join(r['force_cases'])}")
        print(f"  diagnose time per {n} traces: {_stats('s', r['time'])}")
    if not only or "clean_process" in sel:
        ok, names = bench_clean_process(n, m)
        print(f"\nclean milling traces with reference force (load-friction workflow), nothing "
              f"named: {_pct(ok)}; per seed: named (largest held-out gain of step 1):")
        for line in names:
            print(f"  {line}")
    if only and "clean" in sel:
        ok, names = bench_clean(n, m1)
        print(f"\nclean traces, nothing named: {_pct(ok)}   named: {' '.join(names)}")
    if only:
        return
    ok, names = bench_clean(n, m1)
    print(f"\nclean traces, nothing named: {_pct(ok)}   named: {' '.join(names)}")
    pr = bench_pairs(max(n // 2, 5), m1)
    print(f"\ntwo hidden effects: both found {_pct([p['both'] for p in pr])}, in the order of "
          f"their share of the gap {_pct([p['order'] for p in pr])}, in the order of their whole "
          f"torque RMS {_pct([p['order_raw'] for p in pr])}")
    for p in pr:
        imp = ", ".join(f"{e} {v:.3f} (torque {p['raw'][e]:.3f})"
                        for e, v in p["importance"].items())
        print(f"  hidden {imp} N*m -> named {p['named']}")
    bench_stiffness()
    dur, wall, found = bench_time(m)
    print(f"\n{dur:.0f} s 3-axis trace (250 Hz): diagnose {wall:.1f} s wall, named {found}; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"(benchmark total {time.perf_counter() - t_all:.0f} s)")


if __name__ == "__main__":
    main()
