"""The model-discrepancy workflow: compare, locate, name, add, show — repeated until no candidate
improves the held-out error significantly.

``diagnose(trace, machine, base_model=None, ...) -> DiagnosisReport`` (pure: no I/O):

1. base: ``base_model`` as given (mode ``fixed``), or the basic model (Coulomb + viscous friction,
   inertia, gravity; diagnosis.augment.BASIC_EFFECTS) identified on the trace (mode ``refit``);
2. per axis, loop: gap (diagnosis.compare) -> location figures (diagnosis.locate) -> evidence of
   every applicable candidate (diagnosis.select) -> the significant candidate with the largest
   held-out gain is added (diagnosis.augment) -> again, at most ``max_effects`` times per axis;
3. the final model (a new model: base + added modules, with the diagnosis in its notes and
   metrics), the force figures before/after when the trace has a reference force.

Applicable candidates: ``load_dependent_friction`` only with a reference force on the axis and
the other axes in the trace (no process load, no information; its normal force is the other axes'
process force, taken from the base model's chains: diagnosis.compare.other_forces);
``inertia_mismatch`` only in mode ``fixed`` (a model fitted to the same trace has no mismatch);
effects already in the chain are not offered again.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from spindlewatch.diagnosis.augment import (
    BASIC_OPTIONS,
    basic_names,
    fit_added,
    fit_options,
    refit_axis,
)
from spindlewatch.diagnosis.catalogue import CANDIDATES
from spindlewatch.diagnosis.compare import (
    AxisResidual,
    axis_residual,
    has_reference,
    other_forces,
)
from spindlewatch.diagnosis.locate import locate
from spindlewatch.diagnosis.report import DiagnosisReport, Finding, reveal_plot
from spindlewatch.diagnosis.select import (
    SelectOptions,
    evaluate,
    model_standard_errors,
    nuisance_design,
)
from spindlewatch.drive.estimate import (
    check_compatible,
    direct_motor_force,
    estimate,
    trace_fs,
)
from spindlewatch.drive.identify import identify
from spindlewatch.drive.metrics import score
from spindlewatch.drive.model import AxisModel, DriveModel, trace_checksum
from spindlewatch.machine import MachineDescription
from spindlewatch.traces.trace import Trace

Progress = Callable[[float, str], None]


def fit_basic(trace: Trace, machine: MachineDescription) -> DriveModel:
    """The basic model identified on ``trace`` (Coulomb + viscous, inertia, gravity)."""
    effects = {a: basic_names(machine, a) for a in trace.axis_names if a in machine.axes}
    return identify(trace, machine, effects=effects, options=BASIC_OPTIONS).model


def _applicable(name: str, mode: str, has_ref: bool, present: Sequence[str],
                has_others: bool = False) -> bool:
    need = CANDIDATES[name].needs
    if name in present:
        return False
    if need == "load":
        return has_ref and has_others
    if need == "base_model":
        return mode == "fixed"
    return True


def diagnose(trace: Trace, machine: MachineDescription, base_model: DriveModel | None = None, *,
             axes: Sequence[str] | None = None, candidates: Sequence[str] | None = None,
             max_effects: int = 3, select: SelectOptions | None = None,
             progress: Progress | None = None) -> DiagnosisReport:
    """Run the workflow of the module doc on ``trace``; ``progress(fraction, message)``.

    axes : axes to diagnose (default: every trace axis the machine describes)
    candidates : catalogue names to test (default: all)
    select : selection thresholds and folds (diagnosis.select.SelectOptions)

    BLAS runs single-threaded inside (threadpoolctl): the fits are many small tall-skinny
    products, for which BLAS threads only contend (7x slower on the shared 2-core box).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        return _diagnose(trace, machine, base_model, axes=axes, candidates=candidates,
                         max_effects=max_effects, select=select or SelectOptions(),
                         progress=progress)


def _diagnose(trace: Trace, machine: MachineDescription, base_model: DriveModel | None, *,
              axes: Sequence[str] | None, candidates: Sequence[str] | None,
              max_effects: int, select: SelectOptions,
              progress: Progress | None) -> DiagnosisReport:
    t_start = time.perf_counter()
    notes: list[str] = []
    any_ref = any(has_reference(trace, a) for a in trace.axis_names)
    if base_model is None:
        if any_ref:
            raise ValueError("the trace carries a process (reference) force: the basic model "
                             "cannot be fitted on it; pass a model identified on an air cut "
                             "(--model MODEL.json) or diagnose an air cut with --base basic")
        mode = "refit"
        base_model = fit_basic(trace, machine)
    else:
        mode = "fixed"
        check_compatible(trace, machine, base_model)
    names_all = list(candidates) if candidates is not None else list(CANDIDATES)
    unknown = [n for n in names_all if n not in CANDIDATES]
    if unknown:
        raise ValueError(f"unknown candidate effect(s) {unknown}; the catalogue has "
                         f"{sorted(CANDIDATES)}")
    axes_run = [a for a in (axes or trace.axis_names) if a in base_model.axes
                and a in machine.axes]
    findings: list[Finding] = []
    steps: list[dict[str, Any]] = []
    gap_history: dict[str, list[float]] = {}
    located: dict[str, dict[str, Any]] = {}
    compare: dict[str, str] = {}
    new_axes: dict[str, AxisModel] = {}
    total = max(len(axes_run) * (max_effects + 1), 1)
    done = 0

    def tick(msg: str) -> None:
        if progress is not None:
            progress(min(done / total, 1.0), msg)

    for a in axes_run:
        am = base_model.axes[a]
        fixed = dict(am.effects)
        chain = dict(fixed)
        added: dict[str, Any] = {}
        has_ref = has_reference(trace, a)
        others = other_forces(trace, machine, {b: base_model.axes[b].effects
                                               for b in base_model.axes}, a)
        res = axis_residual(trace, machine, chain, a, other_force_n=others)
        compare[a] = res.mode
        located[a] = locate(res)
        gap_history[a] = [res.gap_nm]
        for k in range(1, max_effects + 1):
            tick(f"axis {a.upper()}: testing candidates (step {k})")
            offer = [n for n in names_all
                     if _applicable(n, mode, has_ref, list(chain), bool(others))]
            if not offer:
                break
            nuis = nuisance_design(res, fixed, inertia=mode == "refit")
            evs = evaluate(res, fixed, offer, nuisance=nuis, options=select,
                           fit_options=fit_options(res, fixed),
                           model_se=model_standard_errors(am.metrics) if mode == "fixed"
                           else None)
            best = evs[0] if evs and evs[0].significant else None
            step = {"axis": a, "step": k, "gap_record_nm": res.gap_nm,
                    "chosen": best.name if best else None,
                    "candidates": [e.to_dict() for e in evs]}
            steps.append(step)
            done += 1
            if best is None:
                break
            cand = CANDIDATES[best.name]
            plot = reveal_plot(cand, best.params, res)
            before_record = res.gap_nm
            before_res = res
            if mode == "refit":
                names = [n for n in chain if n in fixed] + [*added, best.name]
                chain = refit_axis(trace, machine, a, names)
                added = {n: chain[n] for n in chain if n not in fixed}
                fixed = {n: chain[n] for n in chain if n not in added}
            else:
                added[best.name] = best.params
                chain = fit_added(trace, machine, a, fixed, added, other_force_n=others)
                added = {n: chain[n] for n in added}
            res = axis_residual(trace, machine, chain, a, other_force_n=others)
            gap_history[a].append(res.gap_nm)
            summary = cand.summary(chain[best.name], res.sig.config, chain)
            summary["rms_torque_nm"] = _effect_rms(cand.rows, chain[best.name], res)
            evidence = {**best.to_dict(), "coordinate": plot.get("label"),
                        "location": _evidence_location(best.name, located[a])}
            if cand.needs == "load":
                evidence["correlation_gap_perp_force"] = _perp_correlation(before_res, others)
            findings.append(Finding(a, best.name, len(findings) + 1, chain[best.name], summary,
                                    evidence, best.rms_before_nm, best.rms_after_nm,
                                    before_record, res.gap_nm, plot))
        done = axes_run.index(a) * (max_effects + 1) + max_effects + 1
        tick(f"axis {a.upper()}: done")
        new_axes[a] = AxisModel(
            {n: chain[n] for n in chain}, {**am.metrics, "diagnosis": {
                "gap_before_nm": gap_history[a][0], "gap_after_nm": gap_history[a][-1],
                "n_added": float(len(gap_history[a]) - 1)}},
            [*am.notes, *(f"diagnosis: added {f.name} (held-out gap {f.gap_before:.4g} -> "
                          f"{f.gap_after:.4g} N*m)" for f in findings if f.axis == a)])
    for a, am in base_model.axes.items():
        new_axes.setdefault(a, am)
    model = DriveModel(axes=new_axes, fs_hz=base_model.fs_hz,
                       trace_sha256=trace_checksum(trace) if mode == "refit"
                       else base_model.trace_sha256, machine=base_model.machine)
    metrics: dict[str, Any] = {}
    if any_ref and trace.ref_force_n is not None:
        ref = {a: np.asarray(trace.ref_force_n[a], dtype=np.float64) for a in axes_run
               if a in trace.ref_force_n}
        direct = direct_motor_force(trace, machine)
        fs = trace_fs(trace)
        metrics = {"before": score(ref, estimate(trace, machine, base_model).force_n, fs,
                                   direct=direct),
                   "after": score(ref, estimate(trace, machine, model).force_n, fs,
                                  direct=direct)}
    if not findings:
        notes.append("no candidate improves the held-out error significantly: the model "
                     "explains the trace to within its noise and the catalogue")
    rep = DiagnosisReport(findings, steps, gap_history, located, model, base_model, mode,
                          compare, machine.name, metrics, notes,
                          time.perf_counter() - t_start)
    tick("done")
    return rep


def _effect_rms(rows_kind: str, params: Any, res: AxisResidual) -> float:
    """RMS of the effect's torque [N*m] on its rows (constant-speed or moving samples)."""
    from spindlewatch.drive.effects.base import ChainContext, rms

    rows = res.quasi_static_rows() if rows_kind == "const" else res.rows
    tau = params.predict(res.sig, ChainContext(res.process_torque, res.components,
                                               res.other_force_n))
    return rms(np.asarray(tau)[rows])


def _perp_correlation(res: AxisResidual, others: Mapping[str, Any]) -> float:
    """Pearson correlation of the gap with s(v) F_perp / k_F (low-passed like the gap) on the
    moving samples: the evidence of load-dependent friction."""
    from spindlewatch.diagnosis.effects.load_friction import regressor
    from spindlewatch.drive.effects.friction import sign_speed_from_noise

    col = regressor(res.sig, others, sign_speed_from_noise(res.sig),
                    res.reference_torque is not None)[res.rows]
    e = res.residual[res.rows]
    a, b = col - col.mean(), e - e.mean()
    den = float(np.sqrt((a @ a) * (b @ b)))
    return float(a @ b) / den if den > 0 else 0.0


def _evidence_location(name: str, loc: dict[str, Any]) -> dict[str, Any]:
    """The location figures that speak for ``name`` (its revealing coordinate)."""
    key = {"stribeck_friction": "velocity", "position_dependent_friction": "position",
           "position_periodic_ripple": "spectrum_space", "reversal_hysteresis": "reversal",
           "thermal_drift": "correlation", "load_dependent_friction": "correlation",
           "inertia_mismatch": "correlation"}[name]
    return {key: loc.get(key)}
