"""Transfer stage, time-aligned mode: the lookahead acceleration against closed forms, and its
identification on a rigid axis (beta = 0, the whole inertia on the measured motion)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from spindlewatch.drive.effects.base import FitContext
from spindlewatch.drive.effects.transfer import (
    LOOKAHEAD,
    TransferParams,
    aligned_accel,
    aligned_accel_taps,
    fit_transfer,
)
from spindlewatch.drive.estimate import LOOKAHEAD_SAMPLES
from spindlewatch.drive.signals import AxisSignals, backward_diff2

FS = 2500.0


def test_aligned_accel_exact_on_a_parabola() -> None:
    """sum g = 0, sum k g = 0, sum k^2 g = 2 make it exact for x = c t^2 + b t + d at every
    inner sample (closed form x'' = 2c); only rounding differs."""
    t = np.arange(200) / FS
    x = 37.0 * t ** 2 - 3.0 * t + 12.5  # [mm]
    a = aligned_accel(x, FS)
    inner = slice(8, -LOOKAHEAD)
    assert np.max(np.abs(a[inner] - 74.0)) < 1e-6 * 74.0 * 1e3  # rounding of fs^2 sum g x


def test_aligned_accel_on_sinusoids_time_aligned() -> None:
    """A sampled sinusoid: the lookahead acceleration refers to t_n itself. Closed form
    x'' = -w^2 A sin(w t_n). Error vector (amplitude and phase together) <= 12 % up to
    0.13 fs (the noise-weighted least-squares design, module doc: gain 1.03, +6 deg at
    0.064 fs), and far better than the causal second difference, which refers to t_n - T."""
    t = np.arange(4000) / FS
    for f in (40.0, 160.0, 320.0):
        w = 2 * math.pi * f
        x = 0.01 * np.sin(w * t)
        ref = -w * w * 0.01 * np.sin(w * t)
        inner = slice(20, -20)
        err = np.sqrt(np.mean((aligned_accel(x, FS) - ref)[inner] ** 2) / np.mean(ref[inner] ** 2))
        err_causal = np.sqrt(np.mean((backward_diff2(x, FS) - ref)[inner] ** 2)
                             / np.mean(ref[inner] ** 2))
        assert err <= 0.12, (f, err)
        assert err < 0.5 * err_causal, (f, err, err_causal)


def test_aligned_taps_noise_gain_and_lookahead_bound() -> None:
    """White position noise passes with gain |g| = 0.56 (plain second difference sqrt 6 =
    2.45); the mode reads LOOKAHEAD future samples, within the chunking contract's bound."""
    g = np.asarray(aligned_accel_taps())
    assert abs(float(np.sqrt(g @ g)) - 0.56) < 0.02
    assert LOOKAHEAD_SAMPLES(FS) >= LOOKAHEAD


def _rigid_air_cut(synth: Any, quant_mm: float) -> tuple[AxisSignals, np.ndarray, np.ndarray]:
    """A rigid axis at 2.5 kHz: the load follows the setpoint through a 25 Hz loop; the motor
    torque is J r x'' of the ACTUAL motion (central differences, time aligned; no friction);
    the setpoint-driven inertia model is J r a_set (what the inertia stage predicts without
    the loop lag). Positions quantised by ``quant_mm``."""
    cfg = synth.CFG
    rng = np.random.default_rng(5)
    n = int(8 * FS)
    t = np.arange(n) / FS
    # chirp 2 ... 150 Hz of 20 um plus slow moves: a rich air cut
    x_set = 20.0 * np.sin(2 * math.pi * 0.3 * t) + 0.02 * np.sin(
        2 * math.pi * (2.0 * t + 0.5 * (148.0 / 8.0) * t ** 2))
    x_act = synth.closed_loop_follow(x_set, FS, f0=40.0)
    jr = 0.004 * cfg.motor_rad_per_mm  # J r [N*m per mm/s^2]
    # x'' by the 9-point (8th-order) central stencil: gain error (wT)^8 / 3150 ~ 1e-7 at 150 Hz
    c = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])
    acc = np.gradient(np.gradient(x_act, 1 / FS), 1 / FS)
    acc[4:-4] = np.convolve(x_act, c, mode="valid") * FS ** 2
    tau = jr * acc + 0.002 * rng.standard_normal(n)
    xq = np.round(x_act / quant_mm) * quant_mm
    sig = AxisSignals.from_arrays(t, xq, x_set, tau, cfg, fs=FS)
    return sig, tau, jr * sig.a_set


def test_fit_chooses_aligned_mode_on_a_rigid_axis(synth: Any) -> None:
    """Identification on the rigid air cut: time-aligned mode, beta = 0 (motor and load move
    alike, nothing follows the setpoint model), J_al within 4 % of J r (truth: the design's
    passband gain is 1.00-1.03 up to the chirp's 150 Hz = 0.06 fs), despite the 0.1 um
    quantisation that biased the raw fit towards the setpoint column."""
    sig, tau, set_inertia = _rigid_air_cut(synth, 1e-4)
    target = tau - set_inertia
    fctx = FitContext(config=synth.CFG, axis="x", fs=FS, components={"inertia": set_inertia})
    fit = fit_transfer(sig, target, fctx)
    p = fit.params
    assert isinstance(p, TransferParams)
    assert p.lookahead_samples == LOOKAHEAD
    assert p.setpoint_share == 0.0
    jr = 0.004 * synth.CFG.motor_rad_per_mm
    assert abs(p.taps_nm_per_mm_s2[0] / jr - 1.0) < 0.04
    assert any("time-aligned" in s for s in fit.notes)
