"""load_dependent_friction end to end: a plant whose X friction grows with the force
perpendicular to X (simulate's normal-load law, mu_n hidden at random), a 3-axis model from the
identification air cut, milling passes in which every axis moves while cutting
(benchmarks/diagnosis_cases.load_process_trace, 3 passes here); the bar over 16 unseen cases is
measured by benchmarks/bench_diagnosis.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from benchmarks.diagnosis_cases import load_process_trace, make_case, x_only

from spindlewatch.diagnosis.workflow import diagnose, fit_basic
from spindlewatch.drive.estimate import estimate
from spindlewatch.drive.metrics import active_mask, lowpass_zero_phase
from spindlewatch.drive.model import DriveModel
from spindlewatch.machine import MachineDescription
from spindlewatch.simulate.scenarios import run_scenario
from spindlewatch.traces.trace import Trace


def _force_err(tr: Trace, m: MachineDescription, model: DriveModel) -> float:
    assert tr.ref_force_n is not None
    ref = tr.ref_force_n["x"]
    d = lowpass_zero_phase(estimate(tr, m, model).force_n["x"] - ref, tr.fs)
    return float(np.sqrt(np.mean(d[active_mask({"x": ref}, tr.fs)] ** 2)))


def test_hidden_normal_load_friction_named_and_fitted(
        machines: tuple[MachineDescription, MachineDescription]) -> None:
    """Named first, mu within 10 % (the benchmark's bar is 20 %; over 16 unseen cases the error
    was +0.5 ... +6 %: the other axes' forces are estimates), the 1 Hz X force error on the
    trace at least halved; the evidence correlation of the gap with s(v) F_perp above 0.9."""
    m, m1 = machines
    case = make_case(("load_dependent_friction",), 41, m1)
    mu = case.truth["load_dependent_friction"]["mu_n"]
    base = fit_basic(run_scenario("identification", m, case.plant, seed=41), m)
    tr = load_process_trace(m, case.plant, 41, passes=3)
    rep = diagnose(tr, m, base, axes=["x"],
                   candidates=["load_dependent_friction", "stribeck_friction", "thermal_drift"],
                   max_effects=1)
    assert rep.named[:1] == ["load_dependent_friction"]
    f = rep.findings[0]
    assert f.summary["mu"] == pytest.approx(mu, rel=0.10)
    assert f.evidence["correlation_gap_perp_force"] > 0.9
    assert _force_err(tr, m, rep.model) < 0.5 * _force_err(tr, m, base)
    assert math.isfinite(f.gap_after) and f.gap_after < 0.5 * f.gap_before


def test_single_axis_trace_does_not_offer_it(
        machines: tuple[MachineDescription, MachineDescription]) -> None:
    """Without the other axes there is no normal force to read: not offered (no error)."""
    m, m1 = machines
    case = make_case(("load_dependent_friction",), 42, m1)
    base = fit_basic(run_scenario("identification", m, case.plant, seed=42), m)
    tr = x_only(load_process_trace(m, case.plant, 42, passes=2))
    rep = diagnose(tr, m1, base, axes=["x"], candidates=["load_dependent_friction"])
    assert rep.steps == [] or all(c["name"] != "load_dependent_friction"
                                  for s in rep.steps for c in s["candidates"])
