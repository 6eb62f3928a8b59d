"""Friction alone: a pure Stribeck plant (seed 001 eq. 6) recovered within 2 % of its parameters;
the sign-regularisation speed v_eps on quantised, dithering and float rests."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from spindlewatch.drive.effects.base import FitContext
from spindlewatch.drive.effects.friction import (
    FrictionParams,
    fit_friction,
    position_quantum,
    sign_speed_from_noise,
)
from spindlewatch.drive.signals import AxisSignals, settled_rest

C1, C2, VS, C4 = 0.6, 0.25, 2.5, 1.5e-3  # N*m, N*m, mm/s, N*m per mm/s


def _stribeck(v: np.ndarray) -> np.ndarray:
    return np.sign(v) * (C1 + C2 * np.exp(-np.abs(v) / VS)) + C4 * v


def _signals(synth: Any, speeds: list[float], fs: float = 250.0) -> AxisSignals:
    xs = synth.speed_profile(speeds, fs, hold_s=1.5)
    x = synth.closed_loop_follow(xs, fs)
    return AxisSignals.from_arrays(np.arange(xs.size) / fs, x, xs, np.zeros(xs.size), synth.CFG)


def test_pure_stribeck_within_2_percent(synth: Any) -> None:
    speeds = [0.2, 0.5, 1, 2, 3, 5, 8, 12, 20, 40, 80, 150, 300]
    sig = _signals(synth, speeds)
    rng = np.random.default_rng(1)
    # truth evaluated on the same (causal) speed the module sees; white torque noise 0.01 N*m
    target = _stribeck(sig.v_act) + 0.01 * rng.standard_normal(sig.n)
    fit = fit_friction(sig, target, FitContext(synth.CFG, "x", sig.fs,
                                               options={"position_dependent": False}))
    p = fit.params
    assert isinstance(p, FrictionParams)
    # 2 %: the bar of issue 3 for a pure Stribeck plant
    assert abs(p.coulomb_nm - C1) / C1 < 0.02
    assert abs(p.stribeck_nm - C2) / C2 < 0.02
    assert abs(p.stribeck_speed_mm_s - VS) / VS < 0.02
    assert abs(p.viscous_nm_s_per_mm - C4) / C4 < 0.02
    assert fit.quality["rms_after_nm"] < 0.012  # noise level + < 20 % model error


def test_no_low_speed_data_reports_stribeck_unidentified(synth: Any) -> None:
    sig = _signals(synth, [20, 40, 60])
    target = _stribeck(sig.v_act)
    fit = fit_friction(sig, target, FitContext(synth.CFG, "x", sig.fs))
    text = " ".join(fit.notes)
    # only speeds >= 20 mm/s >> v_s: the hump (0.25*exp(-8) = 8e-5 N*m) is invisible
    assert "Stribeck" in text
    assert "above 5 m/min" in text  # highest constant speed 3.6 m/min


def test_position_dependent_term_recovered(synth: Any) -> None:
    speeds = [5, 10, 20, 40, 80]
    xs = np.concatenate([synth.speed_profile(speeds, 250.0, hold_s=3.0)])
    x = synth.closed_loop_follow(xs, 250.0)
    sig = AxisSignals.from_arrays(np.arange(xs.size) / 250.0, x, xs, np.zeros(xs.size), synth.CFG)
    span = float(np.ptp(x))
    g = 0.08 * np.sin(2 * np.pi * (x - x.min()) / span)
    target = np.sign(sig.v_act) * (0.5 + g) + 1e-3 * sig.v_act
    fit = fit_friction(sig, target, FitContext(synth.CFG, "x", sig.fs,
                                               options={"stribeck": False, "n_knots": 16}))
    p = fit.params
    assert p.pos_knots_mm, fit.notes
    gk = 0.08 * np.sin(2 * np.pi * (np.asarray(p.pos_knots_mm) - x.min()) / span)
    # piecewise-linear on 16 knots with smoothing: knot values within 15 % of the amplitude
    assert np.max(np.abs(np.asarray(p.pos_values_nm) - gk)) < 0.15 * 0.08
    assert abs(p.coulomb_nm - 0.5) < 0.01


# --- sign-regularisation speed v_eps (sign_speed_from_noise) -----------------------------------
FS_Q, Q_MM = 250.0, 1e-4  # sample rate [Hz], position quantum [mm]: the example machines' values


def _rest_signals(synth: Any, dither_mm: float, quantum_mm: float, seed: int = 3) -> AxisSignals:
    """Moves at 5 and 20 mm/s with 1 s rests around x = 100 mm; the actual position follows
    the setpoint, plus white dither of std ``dither_mm`` [mm], quantised to ``quantum_mm``
    (0: float positions)."""
    xs = 100.0 + synth.speed_profile([5.0, 20.0], FS_Q, hold_s=0.5, rest_s=1.0)
    x = synth.closed_loop_follow(xs, FS_Q)
    x = x + dither_mm * np.random.default_rng(seed).standard_normal(x.size)
    if quantum_mm > 0.0:
        x = np.round(x / quantum_mm) * quantum_mm
    return AxisSignals.from_arrays(np.arange(xs.size) / FS_Q, x, xs, np.zeros(xs.size),
                                   synth.CFG)


def test_sign_speed_quantised_rest_without_dither_is_the_speed_resolution(synth: Any) -> None:
    # the backlash case: the load stands still at rest, its speed reads exactly 0
    sig = _rest_signals(synth, 0.0, Q_MM)
    rest = settled_rest(sig.v_set, sig.fs)
    assert np.all(sig.v_act[rest] == 0.0)  # the premise: a dead rest
    # q recovered from float64 increments of ~100 mm positions: round-off <= ~1e-14 mm,
    # i.e. 1e-10 of q, so 1e-6 relative is loose yet would catch any other step (2q, q/2)
    assert position_quantum(sig.pos_mm) == pytest.approx(Q_MM, rel=1e-6)
    assert sign_speed_from_noise(sig) == pytest.approx(Q_MM * FS_Q, rel=1e-6)  # 0.025 mm/s


def test_sign_speed_dithering_rest_is_three_sigma(synth: Any) -> None:
    sig = _rest_signals(synth, 5.0 * Q_MM, Q_MM)
    rest = settled_rest(sig.v_set, sig.fs)
    # independent: 3x the std of the hand-differenced position on the settled rests
    v = np.diff(sig.pos_mm) * FS_Q
    expect = 3.0 * float(np.std(v[rest[1:]]))
    assert sign_speed_from_noise(sig) == pytest.approx(expect, rel=1e-9)
    # closed form: white dither sigma plus uniform quantisation (q^2/12), differenced ->
    # std(v) = fs sqrt(2 (sigma^2 + q^2/12)); 10 %: sampling error of a std from ~560 samples
    # is ~3 % (1/sqrt(2n)), the loop's residual settling adds < 1 %
    closed = 3.0 * FS_Q * np.sqrt(2.0 * ((5.0 * Q_MM) ** 2 + Q_MM**2 / 12.0))
    assert sign_speed_from_noise(sig) == pytest.approx(closed, rel=0.10)
    assert sign_speed_from_noise(sig) > 10.0 * Q_MM * FS_Q  # well above the floor


def test_sign_speed_float_positions_fall_back_to_1e3(synth: Any) -> None:
    sig = _rest_signals(synth, 0.0, 0.0)
    assert position_quantum(sig.pos_mm) == 0.0  # continuous increments: no quantum
    assert sign_speed_from_noise(sig) == 1e-3


def test_position_quantum_ignores_a_single_odd_step(synth: Any) -> None:
    sig = _rest_signals(synth, 0.0, Q_MM)
    x = sig.pos_mm.copy()
    assert np.all(np.diff(x[:200]) == 0.0)  # the first rest
    # one off-grid increment of 0.3 q inside that rest (e.g. a resampling round-off): it is the
    # smallest non-zero step but does not recur, so it is not the quantum
    x[100:] += 0.3 * Q_MM
    assert position_quantum(x) == pytest.approx(Q_MM, rel=1e-6)


def test_position_quantum_needs_neighbouring_multiples() -> None:
    # a noise-free line at 0.5, 2 and 8 mm/s (250 Hz): increments 0.002, 0.008, 0.032 mm, all
    # multiples of 0.002 mm, but no two neighbouring multiples -> a common divisor, not a
    # resolution (a quantiser at 0.5 mm/s + dither would read 1 and 2 steps): not quantised
    v = np.repeat([0.5, 2.0, 8.0, -0.5, -2.0, -8.0], 500)
    x = -100.0 + np.concatenate([[0.0], np.cumsum(v / FS_Q)])
    assert position_quantum(x) == 0.0
    # the same line quantised after a sub-quantum dither of 0.4 q: q is found
    xq = np.round((x + 0.4 * 2e-3 * np.random.default_rng(5).standard_normal(x.size)) / 2e-3)
    assert position_quantum(xq * 2e-3) == pytest.approx(2e-3, rel=1e-6)
