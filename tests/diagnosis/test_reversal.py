"""Backlash structure of ``reversal_hysteresis`` against closed-form truth.

The load position is the play operator of the setpoint (a rigid motor following the setpoint
exactly, the load moved only when a flank of the gap b pushes it):
``x[n] = clip(x[n-1], x_set[n] - b/2, x_set[n] + b/2)`` — the textbook backlash (Tao & Kokotovic
1996). On it the gap phase, the contact and the lost motion are known exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spindlewatch.diagnosis.effects import reversal
from spindlewatch.diagnosis.effects._common import constant_speed_rows
from spindlewatch.drive.effects.base import FitContext
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import AxisConfig

FS = 250.0  # the sweep fixture's sample rate (tests/diagnosis/conftest.py)


def play(x_set: np.ndarray, b_mm: float) -> np.ndarray:
    """The play operator of the module doc (load position [mm])."""
    x = np.empty_like(x_set)
    x[0] = x_set[0] - 0.5 * b_mm
    for n in range(1, x_set.size):
        x[n] = min(max(x[n - 1], x_set[n] - 0.5 * b_mm), x_set[n] + 0.5 * b_mm)
    return x


@pytest.fixture(scope="module")
def gap_sig(cfg: AxisConfig, sweep_sig: AxisSignals) -> AxisSignals:
    """The sweep (0.5 ... 100 mm/s, instant reversals) through a gap of 80 um."""
    xs, t = sweep_sig.pos_set_mm, sweep_sig.t
    assert sweep_sig.fs == FS
    return AxisSignals.from_arrays(t, play(xs, 0.08), xs, np.zeros_like(xs), cfg, fs=FS)


def test_gap_phase_is_the_play_operators_dead_zone(gap_sig: AxisSignals) -> None:
    """G = 1 exactly where the load has not moved since the setpoint reversed (the setpoint
    crossing the 80 um gap), and the setpoint travel to the contact is the gap (to one sample
    of travel, v/fs, plus the 0.5 um threshold)."""
    G, k, d_c = reversal.gap_phase(gap_sig, 0.5)
    x, xs = gap_sig.pos_mm, gap_sig.pos_set_mm
    # truth: after a reversal, the load stands until |x_set - x_set(anchor)| exceeds b
    still = np.concatenate([[False], np.abs(np.diff(x)) < 1e-12])
    moving = np.abs(gap_sig.v_set) > 0
    assert np.all(still[(G > 0) & moving])  # the load never moves inside G
    dc = d_c[np.isfinite(d_c)]
    v = np.abs(gap_sig.v_set[np.isfinite(d_c)])
    assert dc.size >= 9  # every reversal but the first (the record starts on a flank)
    np.testing.assert_array_less(np.abs(dc - 0.08), v / FS + 5e-4 + 1e-9)
    assert np.all(k[G > 0] == -1)
    assert xs.size == G.size


def test_lost_motion_from_the_lag_is_the_gap(gap_sig: AxisSignals) -> None:
    """lag = x_set - x = s_dir b/2 at constant speed on the play operator: gap_um = 80 exactly
    (1e-6 relative: least squares on exact data)."""
    rows = np.abs(gap_sig.v_set) > 0
    _, k, _ = reversal.gap_phase(gap_sig, 0.5)
    assert reversal.lag_gap_um(gap_sig, rows, k, 10) == pytest.approx(80.0, rel=1e-6)


def test_hats_interpolate_their_coefficients() -> None:
    """The hat basis sums to 1 on the knot span and reproduces a piecewise-linear function."""
    knots = tuple(k * 1e-3 for k in reversal.IMPACT_KNOTS_MS)
    tau = np.linspace(0.0, knots[-1], 997)
    H = reversal.hats(tau, knots)
    np.testing.assert_allclose(H.sum(axis=1), 1.0, atol=1e-12)
    c = np.sin(np.arange(len(knots)))
    np.testing.assert_allclose(H @ c, np.interp(tau, knots, c), atol=1e-12)
    assert not np.any(reversal.hats(np.array([-1.0, 0.05]), knots))


def test_backlash_fit_recovers_its_parameters(gap_sig: AxisSignals, cfg: AxisConfig) -> None:
    """Torque built from the backlash model at known A = 0.12 N*m (the motor friction) and an
    impact response h = 0.4 N*m per mm/s decaying over 10 ms, plus 0.02 N*m noise: the fit
    picks the backlash structure, A within 5 % (A is linear; ~700 gap samples), the residual
    on the fit rows is the noise alone (RMS within 3 % of 0.02: the model spans the truth), the
    lost motion is 80 um from the lag (exact data), and the effect is exactly zero far from any
    reversal. h itself is pinned only at the sub-sample phases the catches sample (here three:
    the sweep's speeds divide the gap into whole samples), so its integral is not asserted."""
    knots = reversal.IMPACT_KNOTS_MS
    h = tuple(0.4 * math.exp(-k / 4.0) if k <= 10.0 else 0.0 for k in knots)
    true = reversal.ReversalParams(0.12, 0.08, 4.0, "backlash", 0.5, knots, h, math.nan,
                                   (0.0, 0.0), (300.0, 0.7, 0.0))
    tau = true.predict(gap_sig)
    y = tau + np.random.default_rng(3).normal(0.0, 0.02, gap_sig.n)
    f = reversal.fit_reversal_hysteresis(gap_sig, y, FitContext(cfg, "x", FS, {}, None, {}))
    p = f.params
    assert p.mode == "backlash"
    assert p.amplitude_nm == pytest.approx(0.12, rel=0.05)
    rows = constant_speed_rows(gap_sig)
    assert float(np.sqrt(np.mean((y - p.predict(gap_sig))[rows] ** 2))) == pytest.approx(
        0.02, rel=0.03)
    assert p.impact_impulse_nm_s_per_mm > 0.0
    assert p.gap_um == pytest.approx(80.0, rel=1e-6)
    G, k, _ = reversal.gap_phase(gap_sig, p.still_um)
    far = (G == 0) & ((k < 0) | (k > 0.05 * FS))
    assert not np.any(p.predict(gap_sig)[far])
    fig = p.figures(cfg.force_per_torque)
    assert fig["backlash"] == 1.0 and fig["gap_um"] == pytest.approx(80.0, rel=1e-6)


def test_no_gap_no_backlash(sweep_sig: AxisSignals, cfg: AxisConfig) -> None:
    """Without lost motion (load = setpoint) there is no gap phase to fit: a pre-sliding
    (Dahl, q = 1) torque of 0.1 N*m over 200 um is fitted by the travel structure with q = 1;
    A and d0 within 12 % (for the exponential they are correlated: the refined d0 grid's ~5 %
    steps alone leave 3-5 % on A noise-free, the noise about as much again)."""
    true = reversal.ReversalParams(0.1, 0.2, 1.0)
    y = true.predict(sweep_sig) + np.random.default_rng(4).normal(0.0, 0.02, sweep_sig.n)
    p = reversal.fit_reversal_hysteresis(sweep_sig, y,
                                         FitContext(cfg, "x", FS, {}, None, {})).params
    assert p.mode == "travel" and p.shape == 1.0
    assert p.amplitude_nm == pytest.approx(0.1, rel=0.12)
    assert p.extent_mm == pytest.approx(0.2, rel=0.12)
