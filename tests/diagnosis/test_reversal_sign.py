"""The friction sign width profiled with the backlash model, and the catch during acceleration.

Truth: closed form for the sign-level algebra and the friction option; for the profile a
simulated backlash plant (benchmarks.diagnosis_cases, the benchmark's recipe) whose friction
sign width is set to a known value: the plant's load friction is c_L tanh(v/eps) and its motor
friction c_M tanh(w/(eps/2)) (w [rad/s] = r v, r = 2 pi / 16 mm), i.e. a width of
eps / (2 r) = 1.27 eps in mm/s; the lumped basic friction (c_L = 0.396, c_M = 0.12 N*m) has the
level-weighted width (0.396 + 0.12 * 1.27) / 0.516 eps = 1.06 eps.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from spindlewatch.diagnosis.augment import refit_axis
from spindlewatch.diagnosis.effects import reversal
from spindlewatch.drive.effects.base import FitContext
from spindlewatch.drive.effects.friction import fit_friction, sign_speed_from_noise
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import AxisConfig, MachineDescription

FS = 250.0
LUMPED_WIDTH = (0.396 + 0.12 * 0.5 / (2.0 * math.pi / 16.0)) / 0.516
"""Width of the lumped plant friction per unit eps (module doc): 1.06."""


def test_sign_level_is_the_coulomb_level() -> None:
    """F = c1 tanh(v/v0) (+ a Stribeck part that rides on the same sign): moving the width to
    v_s changes F by exactly (c1 + c2 exp(-|v|/vs)) (tanh(v/v_s) - tanh(v/v0)); without the
    Stribeck part the level is c1 to rounding, with it the level is between c1 and c1 + c2
    (the hump acts on the low-speed samples where the column lives)."""
    v = np.linspace(-3.0, 3.0, 6001)
    v0, vs, c1 = 0.025, 0.1, 0.5
    col = reversal.sign_column(v, vs, v0)
    assert reversal._sign_level(c1 * np.tanh(v / v0), v, vs, v0, col) == pytest.approx(
        c1, rel=1e-12)
    F = (c1 + 0.2 * np.exp(-np.abs(v) / 1.0)) * np.tanh(v / v0)
    lvl = reversal._sign_level(F, v, vs, v0, col)
    assert c1 < lvl < c1 + 0.2
    assert reversal.sign_column(np.array([0.0]), vs, v0)[0] == 0.0


def test_friction_sign_speed_option(sweep_sig: AxisSignals, cfg: AxisConfig) -> None:
    """fit_friction with ``sign_speed_mm_s``: exactly that width, and on an exact torque
    c1 tanh(v/0.1) + c4 v (sweep 0.5-100 mm/s, actual = setpoint) c1 and c4 to 1e-6 (least
    squares on exact data); without the option the width is the default estimate (unchanged),
    and a non-positive width is refused with what to do."""
    v = sweep_sig.v_act
    y = 0.5 * np.tanh(v / 0.1) + 0.002 * v
    opts = {"stribeck": False, "position_dependent": False}
    p = fit_friction(sweep_sig, y, FitContext(cfg, "x", FS, {}, None,
                                             {**opts, "sign_speed_mm_s": 0.1})).params
    assert p.sign_speed_mm_s == 0.1
    assert p.coulomb_nm == pytest.approx(0.5, rel=1e-6)
    assert p.viscous_nm_s_per_mm == pytest.approx(0.002, rel=1e-6)
    p0 = fit_friction(sweep_sig, y, FitContext(cfg, "x", FS, {}, None, opts)).params
    assert p0.sign_speed_mm_s == sign_speed_from_noise(sweep_sig)
    with pytest.raises(ValueError, match="sign_speed_mm_s"):
        fit_friction(sweep_sig, y, FitContext(cfg, "x", FS, {}, None,
                                              {**opts, "sign_speed_mm_s": 0.0}))


def _plant(m1: MachineDescription, seed: int, eps: float):  # type: ignore[no-untyped-def]
    """The benchmark's backlash case with the plant's friction sign width set to ``eps``."""
    from benchmarks.diagnosis_cases import make_case

    case = make_case(("reversal_hysteresis",), seed, m1)
    ap = case.plant.axes["x"]
    ap = dataclasses.replace(
        ap, friction=dataclasses.replace(ap.friction, static_eps_mm_s=eps),
        motor_friction=dataclasses.replace(ap.motor_friction, static_eps_rad_s=0.5 * eps))
    return dataclasses.replace(case.plant, axes={**case.plant.axes, "x": ap})


CHAIN = ["friction", "reversal_hysteresis", "inertia"]


@pytest.fixture(scope="module")
def case01(machines: tuple[MachineDescription, MachineDescription]) -> dict[str, Any]:
    """Benchmark recipe, seed 7005 (gap drawn 20-150 um), plant sign width 0.1 mm/s: the 128 s
    air cut, the basic chain and the chain with the backlash module refitted on it, and the
    stalled-axis milling trace of the same plant."""
    from benchmarks.diagnosis_cases import air_trace, process_trace, x_only

    _, m1 = machines
    pl = _plant(m1, 7005, 0.1)
    tr = air_trace(m1, pl, 7005)
    return {"m1": m1, "plant": pl, "trace": tr,
            "base": refit_axis(tr, m1, "x", ["friction", "inertia"]),
            "chain": refit_axis(tr, m1, "x", CHAIN),
            "proc": x_only(process_trace(m1, pl, 7008))}


def _check_width(base: dict[str, Any], chain: dict[str, Any], eps: float) -> None:
    assert base["friction"].sign_speed_mm_s == pytest.approx(0.025, rel=1e-9)
    rh = chain["reversal_hysteresis"]
    assert rh.mode == "backlash"
    assert chain["friction"].sign_speed_mm_s == pytest.approx(LUMPED_WIDTH * eps, rel=0.2)
    assert rh.base_sign_speed_mm_s == pytest.approx(0.025, rel=1e-9)
    assert not rh.has_sign_correction  # the width lives in the friction, not in the module


def test_sign_width_recovered_with_the_gap_model(
        case01: dict[str, Any], machines: tuple[MachineDescription, MachineDescription]) -> None:
    """Backlash plant (the benchmark's recipe, 0.1 um / 250 Hz) with the friction sign width
    eps = 0.1 (128 s air cut) and 0.2 mm/s (64 s): the load stands in the gap at rest, so the
    basic fit's width collapses to the speed resolution q fs = 0.025 mm/s (the default,
    unchanged), and the chain with the backlash module carries the profiled width in its
    friction: 1.06 eps (module doc) within 20 % (grid 1.26x refined 7 points per step; the
    held-out SSE is flat within ~+-15 % of its minimum). The module reports the width it
    started from."""
    from benchmarks.diagnosis_cases import air_trace

    _check_width(case01["base"], case01["chain"], 0.1)
    _, m1 = machines
    tr = air_trace(m1, _plant(m1, 7005, 0.2), 7005, repeats=1)
    _check_width(case01["base"], refit_axis(tr, m1, "x", CHAIN), 0.2)


def _model(effects: dict[str, Any], name: str) -> Any:
    from spindlewatch.drive.model import AxisModel, DriveModel

    return DriveModel(axes={"x": AxisModel(dict(effects))}, fs_hz=FS, trace_sha256="",
                      machine=name)


def test_milling_force_improves_with_backlash_modelled(case01: dict[str, Any]) -> None:
    """The 1 Hz X force error on the stalled-axis milling trace (61 s, 4 reversals, each
    caught during the acceleration) of the chain with the backlash module is >= 25 % below the
    basic model's (both fitted on the same air cut; the basic model's excess over the best
    basic-level model is 35-55 % of its error on the benchmark's cases) and within 10 % of the
    best basic-level model: the basic model identified on the CLEAN plant (no backlash, same
    noise seed) with the plant's true width 0.1 mm/s forced, on the same milling trace."""
    from benchmarks.bench_diagnosis import _force_err
    from benchmarks.diagnosis_cases import air_trace, basic_plant

    from spindlewatch.drive.identify import identify

    m1, proc = case01["m1"], case01["proc"]
    f_base = _force_err(proc, m1, _model(case01["base"], m1.name))
    f_diag = _force_err(proc, m1, _model(case01["chain"], m1.name))
    clean = identify(air_trace(m1, basic_plant(), 7005), m1, effects={"x": ["friction", "inertia"]},
                     options={"friction": {"stribeck": False, "position_dependent": False,
                                           "sign_speed_mm_s": 0.1}}).model
    f_best = _force_err(proc, m1, clean)
    assert f_diag <= 0.75 * f_base
    assert f_diag <= 1.1 * f_best


def test_catch_during_acceleration_carries_the_missing_momentum(case01: dict[str, Any]) -> None:
    """On the milling trace every reversal is caught while the setpoint still accelerates
    (~480 mm/s^2). Over each reversal event (5 samples before to 300 ms after) the module's
    torque impulse must match what the rest of the chain leaves there beyond the TRUE process
    torque (measured - friction - inertia - s F_ref / k_F): the load's momentum is delivered at
    the catch and the basic inertia term has already delivered the part of it that the model's
    load speed had reached (module doc, contact speed = the drive's closed-loop speed). Sum of
    |module - left| over the events <= 0.7 x sum of |left| (the 1 Hz force error sees this
    impulse; with the setpoint speed at the contact the module's impulse was 2-4x too large,
    ratio 2.6 on the dev case; measured 0.61 here, 0.60 before the simulator's process force
    got its first-order hold: the bound separates the two with margin)."""
    from spindlewatch.drive.estimate import run_chain, trace_fs

    m1, proc, chain = case01["m1"], case01["proc"], case01["chain"]
    cfg = m1.axes["x"]
    sig = AxisSignals.from_trace(proc, "x", cfg, fs=trace_fs(proc))
    rest = {k: v for k, v in chain.items() if k != "reversal_hysteresis"}
    r_rest, _ = run_chain(sig, rest, None)
    assert proc.ref_force_n is not None
    left = r_rest - proc.ref_force_n["x"] * cfg.tool_force_sign / cfg.force_per_torque
    mod = chain["reversal_hysteresis"].predict(sig)
    anchor, _ = reversal.reversal_anchor(sig.pos_set_mm, sig.v_set)
    revs = np.flatnonzero(np.diff(anchor) != 0) + 1
    assert revs.size >= 3
    a_set = np.array([np.abs(sig.a_set[r:r + 10]).max() for r in revs])
    assert np.all(a_set > 100.0)  # caught while accelerating
    w = [slice(r - 5, r + int(0.3 * FS)) for r in revs]
    m_imp = np.array([mod[s].sum() for s in w]) / FS
    l_imp = np.array([left[s].sum() for s in w]) / FS
    assert float(np.abs(m_imp - l_imp).sum()) <= 0.7 * float(np.abs(l_imp).sum())


def test_backlash_chain_chunks_exactly_and_survives_json(case01: dict[str, Any]) -> None:
    """The chain with the backlash module, its sign-width correction switched on (as in a
    selection fold or a fixed given model: c_s = the friction's c1 at v_s = 0.1 against
    v_0 = 0.025 mm/s), keeps the chunking contract (a chunk with the warm-up prepended equals
    the whole-trace estimate to 1e-9 N: the closed-loop speed v_m starts from rest like a_m)
    and survives the model's JSON round trip."""
    from spindlewatch.drive.estimate import WARMUP_SAMPLES, estimate
    from spindlewatch.drive.model import DriveModel

    m1, tr, chain = case01["m1"], case01["trace"], dict(case01["chain"])
    rh = dataclasses.replace(chain["reversal_hysteresis"], sign_speed_mm_s=0.1,
                             base_sign_speed_mm_s=0.025,
                             sign_coef_nm=chain["friction"].coulomb_nm)
    assert rh.has_sign_correction
    chain["reversal_hysteresis"] = rh
    model = DriveModel.from_json(_model(chain, m1.name).to_json())
    assert model.axes["x"].effects["reversal_hysteresis"] == rh
    whole = estimate(tr, m1, model).force_n["x"]
    w = WARMUP_SAMPLES(tr.fs)
    a = w + 300
    part = estimate(tr.slice(a - w, tr.n), m1, model).force_n["x"][w:]
    np.testing.assert_allclose(part, whole[a:], atol=1e-9)
    sig = AxisSignals.from_trace(tr, "x", m1.axes["x"], fs=FS)
    corr = rh.predict(sig) - dataclasses.replace(rh, sign_coef_nm=0.0).predict(sig)
    assert float(np.abs(corr).max()) > 0.05  # the correction is there (~c1 near zero speed)


def test_fixed_model_gets_the_width_through_the_module(case01: dict[str, Any]) -> None:
    """Mode ``fixed`` (a given model stays as it is; diagnosis.augment.fit_added): the given
    friction keeps its width 0.025 mm/s, so the backlash module carries the change itself,
    c_s (tanh(v/v_s) - tanh(v/v_0)) with v_0 = the given friction's width (passed by
    fit_options), v_s = 1.06 x 0.1 mm/s within 20 % and c_s = the friction's c1 within 1 %
    (exact for Coulomb + viscous friction up to c4 v); the milling-force error drops >= 25 %."""
    from benchmarks.bench_diagnosis import _force_err

    from spindlewatch.diagnosis.augment import fit_added

    m1, base = case01["m1"], case01["base"]
    chain = fit_added(case01["trace"], m1, "x", base, {"reversal_hysteresis": None})
    rh = chain["reversal_hysteresis"]
    assert chain["friction"] == base["friction"]
    assert rh.has_sign_correction
    assert rh.base_sign_speed_mm_s == base["friction"].sign_speed_mm_s
    assert rh.sign_speed_mm_s == pytest.approx(LUMPED_WIDTH * 0.1, rel=0.2)
    assert rh.sign_coef_nm == pytest.approx(base["friction"].coulomb_nm, rel=0.01)
    proc = case01["proc"]
    assert _force_err(proc, m1, _model(chain, m1.name)) <= 0.75 * _force_err(
        proc, m1, _model(base, m1.name))
