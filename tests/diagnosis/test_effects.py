"""Each catalogue effect recovers its own parameters from synthetic torque (closed-form truth).

The signals are a synthetic sweep (actual = setpoint, reversals, 0.5 ... 100 mm/s); the target is
the effect's own model at known parameters plus white noise of 0.02 N*m (the simulator's torque
noise). Tolerances: a few % where the parameter is linear in the data (error ~ noise / sqrt(n)),
looser where a grid sets the resolution (stated per test).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spindlewatch.diagnosis.effects import (
    inertia_mismatch,
    load_friction,
    periodic_ripple,
    position_friction,
    reversal,
    stribeck,
    thermal,
)
from spindlewatch.diagnosis.effects._common import grid_lstsq, reversal_distance
from spindlewatch.diagnosis.spectra import spatial_peaks, spatial_spectrum
from spindlewatch.drive.effects.base import ChainContext, FitContext
from spindlewatch.drive.effects.inertia import InertiaParams
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import AxisConfig

NOISE = 0.02


def _noisy(sig: AxisSignals, tau: np.ndarray, seed: int = 0) -> np.ndarray:
    return tau + np.random.default_rng(seed).normal(0.0, NOISE, sig.n)


def _fctx(sig: AxisSignals, cfg: AxisConfig, **opts: object) -> FitContext:
    return FitContext(cfg, "x", sig.fs, {}, None, dict(opts))


def test_reversal_distance_closed_form() -> None:
    """Travel since the last direction change, held through a dwell, inf before the first."""
    x = np.array([0.0, 1.0, 2.0, 3.0, 3.0, 3.0, 2.5, 2.0, 2.0, 2.5])
    v = np.diff(x, prepend=x[0])
    d, s = reversal_distance(x, v)
    assert np.all(np.isinf(d[:6]))
    np.testing.assert_allclose(d[6:], [0.5, 1.0, 1.0, 0.5])  # anchor at x = 3 (n = 5)
    np.testing.assert_array_equal(s, [0, 1, 1, 1, 1, 1, -1, -1, -1, 1])


def test_spatial_spectrum_finds_a_sinusoid() -> None:
    """Peak at k0 = 1/2.5 mm^-1 with the sinusoid's amplitude (within 3 %: bin averaging over
    0.05 mm attenuates by sinc(0.05/2.5) = 0.9993; leakage of the 4x padded grid < 2 %)."""
    rng = np.random.default_rng(1)
    x = np.sort(rng.uniform(0.0, 300.0, 40000))
    y = 0.07 * np.cos(2 * math.pi * x / 2.5 + 0.4) + rng.normal(0, 0.02, x.size)
    k, a = spatial_spectrum(x, y)
    (kk, aa), = spatial_peaks(k, a, 0.01, 8.0, n=1)
    assert kk == pytest.approx(0.4, rel=2e-3)
    assert aa == pytest.approx(0.07, rel=0.03)


def test_grid_lstsq_with_nuisance_matches_joint_fit() -> None:
    """Projecting the nuisance out gives the joint least-squares optimum (normal equations)."""
    rng = np.random.default_rng(2)
    n = 500
    N = np.column_stack([np.ones(n), rng.normal(size=n)])
    a = rng.normal(size=n)
    y = 2.0 * a + N @ np.array([0.5, -1.0]) + rng.normal(0, 0.1, n)
    rows = np.ones(n, bool)
    _, c, sse = grid_lstsq([1], lambda _g: a[:, None], y, rows, N)
    ref = np.linalg.lstsq(np.column_stack([a, N]), y, rcond=None)[0]
    np.testing.assert_allclose(c, ref, rtol=1e-9)
    r = y - np.column_stack([a, N]) @ ref
    assert sse == pytest.approx(float(r @ r), rel=1e-9)


def test_stribeck_recovered(sweep_sig: AxisSignals, cfg: AxisConfig) -> None:
    """c2 within 3 %, v_S within 3 % (grid refined to 1.5 % steps, noise adds < 1 %)."""
    true = stribeck.StribeckParams(0.25, 3.0, 1e-3)
    y = _noisy(sweep_sig, true.predict(sweep_sig))
    p = stribeck.fit_stribeck_friction(sweep_sig, y, _fctx(sweep_sig, cfg)).params
    assert p.stribeck_nm == pytest.approx(0.25, rel=0.03)
    assert p.stribeck_speed_mm_s == pytest.approx(3.0, rel=0.03)


def test_position_friction_recovered(sweep_sig: AxisSignals, cfg: AxisConfig) -> None:
    """A cosine profile of 0.06 N*m over the travel: its half peak-to-peak within 5 %
    (the half-range series represents it to < 1 %; the rest is noise)."""
    x0, x1 = float(sweep_sig.pos_mm.min()), float(sweep_sig.pos_mm.max())
    g = 0.06 * np.cos(2 * math.pi * sweep_sig.pos_mm / 250.0 + 0.7)
    y = _noisy(sweep_sig, np.tanh(sweep_sig.v_act / 1e-3) * g)
    p = position_friction.fit_position_dependent_friction(sweep_sig, y,
                                                          _fctx(sweep_sig, cfg)).params
    xx = np.linspace(x0, x1, 2001)
    gt = 0.06 * np.cos(2 * math.pi * xx / 250.0 + 0.7)
    gp = p.profile(xx)
    assert 0.5 * (gp.max() - gp.min()) == pytest.approx(0.5 * (gt.max() - gt.min()), rel=0.05)
    assert float(np.sqrt(np.mean((gp - gt) ** 2))) < 0.1 * 0.06


def test_periodic_ripple_recovered(sweep_sig: AxisSignals, cfg: AxisConfig) -> None:
    """Period 3.7 mm within 0.3 %, amplitude 0.05 N*m within 5 %, no attenuation (f_c = inf
    in the truth; the fit may choose a high f_c)."""
    true = periodic_ripple.PeriodicRippleParams(3.7, 0.03, -0.04)
    y = _noisy(sweep_sig, true.predict(sweep_sig))
    f = periodic_ripple.fit_position_periodic_ripple(sweep_sig, y, _fctx(sweep_sig, cfg))
    p = f.params
    assert p.period_mm == pytest.approx(3.7, rel=3e-3)
    assert p.amplitude_nm == pytest.approx(0.05, rel=0.05)
    assert f.quality["per_motor_rev"] == pytest.approx(16.0 / 3.7, rel=3e-3)


def test_reversal_recovered(sweep_sig: AxisSignals, cfg: AxisConfig) -> None:
    """A box-like deficit (q = 4) of -0.3 N*m over 80 um: A within 5 %, d0 within 10 % (grid
    refined to ~5 % steps)."""
    true = reversal.ReversalParams(-0.3, 0.08, 4.0)
    y = _noisy(sweep_sig, true.predict(sweep_sig))
    p = reversal.fit_reversal_hysteresis(sweep_sig, y, _fctx(sweep_sig, cfg)).params
    assert p.amplitude_nm == pytest.approx(-0.3, rel=0.05)
    assert p.extent_mm == pytest.approx(0.08, rel=0.10)
    assert p.shape == 4.0


def test_thermal_recovered(sweep_sig: AxisSignals, cfg: AxisConfig) -> None:
    """Coulomb drift -0.1 N*m with T = 0.5 record: drift over the record within 5 %."""
    T = 0.5 * float(sweep_sig.t[-1])
    true = thermal.ThermalDriftParams(-0.1, 0.0, T, 0.0, float(sweep_sig.t[-1]), 1e-3)
    y = _noisy(sweep_sig, true.predict(sweep_sig))
    p = thermal.fit_thermal_drift(sweep_sig, y, _fctx(sweep_sig, cfg)).params
    assert p.drift_over_record_nm == pytest.approx(true.drift_over_record_nm, rel=0.05)


def test_thermal_fit_is_blind_to_the_coulomb_level(sweep_sig: AxisSignals,
                                                   cfg: AxisConfig) -> None:
    """Backfitting hands the drift fit a target from which the friction module has already taken
    a (biased) Coulomb/viscous level. The fit profiles those directions out, so its (A, B, T)
    are the same whatever level was taken (invariant to 1e-9); the drift over the record within
    3 % and T within 15 % (noise-free the fit gives T within 2.5 %, the refined grid's step; on
    this 55 s sweep the 0.02 N*m noise spreads T over +2 ... +13 % for seeds 0-3): T = 0.3
    record, a curved drift that a Coulomb offset cannot mimic. Before the profiling the second
    fit locked onto a 2-3x longer T."""
    t_end = float(sweep_sig.t[-1])
    true = thermal.ThermalDriftParams(-0.08, 2e-4, 0.3 * t_end, 0.0, t_end, 1e-3)
    y = _noisy(sweep_sig, true.predict(sweep_sig))
    s = np.tanh(sweep_sig.v_act / 1e-3)
    biased = y - (-0.05 * s + 3e-4 * sweep_sig.v_act)  # friction that absorbed part of the drift
    p1 = thermal.fit_thermal_drift(sweep_sig, y, _fctx(sweep_sig, cfg)).params
    p2 = thermal.fit_thermal_drift(sweep_sig, biased, _fctx(sweep_sig, cfg)).params
    assert p2.time_constant_s == p1.time_constant_s
    assert p2.coulomb_drift_nm == pytest.approx(p1.coulomb_drift_nm, rel=1e-9)
    assert p1.time_constant_s == pytest.approx(true.time_constant_s, rel=0.15)
    assert p1.drift_over_record_nm == pytest.approx(true.drift_over_record_nm, rel=0.03)


def test_load_friction_recovered(sweep_sig: AxisSignals, cfg: AxisConfig) -> None:
    """mu = 0.08 on the force perpendicular to the axis (Fy bursts of 500 N, Fz 150 N): the
    predicted torque is mu s(v) sqrt(L(Fy)^2 + L(Fz)^2) / k_F with L the PT1 written as its
    impulse-response sum (1 - a) sum_k a^k F[n-k] (truncated at a^k < 1e-30), and the fit
    recovers mu within 3 % (noise 0.02 N*m against an effect of ~0.05 N*m); without the other
    axes' forces it predicts zero."""
    t = sweep_sig.t
    fy = np.where((t % 10.0) < 5.0, 500.0, 100.0) * (1 + 0.3 * np.sin(t))
    fz = np.full(t.shape, -150.0)
    true = load_friction.LoadFrictionParams(0.08, 1e-3)
    eff = true.predict(sweep_sig, ChainContext(np.zeros(sweep_sig.n), {}, {"y": fy, "z": fz}))
    s = np.tanh(sweep_sig.v_act / 1e-3)
    a = math.exp(-1.0 / (sweep_sig.fs * load_friction.SMOOTHING_S))
    kern = (1.0 - a) * a ** np.arange(int(30 * math.log(10) / -math.log(a)) + 1)

    def pt1(f: np.ndarray) -> np.ndarray:
        return np.convolve(f, kern)[: f.size]

    np.testing.assert_allclose(eff, 0.08 * s * np.hypot(pt1(fy), pt1(fz)) / cfg.force_per_torque,
                               rtol=1e-9, atol=1e-12)
    assert not np.any(true.predict(sweep_sig, ChainContext(np.zeros(sweep_sig.n))))
    y = _noisy(sweep_sig, eff)
    p = load_friction.fit_load_dependent_friction(
        sweep_sig, y, _fctx(sweep_sig, cfg, other_force_n={"y": fy, "z": fz})).params
    assert p.mu == pytest.approx(0.08, rel=0.03)
    with pytest.raises(ValueError, match="other axes"):
        load_friction.fit_load_dependent_friction(sweep_sig, y, _fctx(sweep_sig, cfg))


def test_inertia_mismatch_recovered(cfg: AxisConfig) -> None:
    """Added inertia 2e-3 kg*m^2 on a sine-accelerated axis: within 2 %; the added mass follows
    dm = dJ / (p/(2 pi i))^2 exactly."""
    t = np.arange(40 * 250) / 250.0
    x = 50.0 * np.sin(2 * math.pi * 0.7 * t) * np.sin(2 * math.pi * 0.05 * t)
    sig = AxisSignals.from_arrays(t, x, x, np.zeros_like(x), cfg, fs=250.0)
    base = InertiaParams(8e-3, 0.5, 300.0, 0.7, 0, math.inf)
    true = inertia_mismatch.InertiaMismatchParams(2e-3, 0.5, 300.0, 0.7, 0, math.inf)
    y = _noisy(sig, true.predict(sig))
    f = inertia_mismatch.fit_inertia_mismatch(sig, y, _fctx(sig, cfg, base_inertia=base))
    assert f.params.added_inertia_kgm2 == pytest.approx(2e-3, rel=0.02)
    rho = 0.016 / (2 * math.pi)
    assert f.params.added_mass_kg(cfg) == pytest.approx(f.params.added_inertia_kgm2 / rho**2,
                                                        rel=1e-12)


def test_inertia_mismatch_needs_base(sweep_sig: AxisSignals, cfg: AxisConfig) -> None:
    with pytest.raises(ValueError, match="base model's inertia"):
        inertia_mismatch.fit_inertia_mismatch(sweep_sig, np.zeros(sweep_sig.n),
                                              _fctx(sweep_sig, cfg))


def test_negative_stribeck_hump_is_refused(sweep_sig: AxisSignals, cfg: AxisConfig) -> None:
    """Friction BELOW the Coulomb level at low speed is not a Stribeck effect: no fit."""
    dip = stribeck.StribeckParams(-0.2, 1.0, 1e-3)
    y = _noisy(sweep_sig, dip.predict(sweep_sig))
    with pytest.raises(ValueError, match="no Stribeck hump"):
        stribeck.fit_stribeck_friction(sweep_sig, y, _fctx(sweep_sig, cfg))
