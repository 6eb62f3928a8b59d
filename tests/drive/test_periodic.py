"""Periodic output stage (drive/periodic.py): the projection onto the spindle harmonics and the
exact harmonic acceleration, against closed forms; the stage inside ``estimate`` on a rigid
synthetic axis with known process force (conftest plant, not the simulator)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from spindlewatch.drive.effects.transfer import TransferParams, aligned_accel
from spindlewatch.drive.estimate import estimate
from spindlewatch.drive.model import AxisModel, DriveModel
from spindlewatch.drive.periodic import (
    PeriodicOptions,
    fir_response,
    harmonic_gains,
    periodic_force,
)
from spindlewatch.traces.trace import AxisTrace, Trace

FS = 2500.0


def _harmonics(t: np.ndarray, f0: float, amps: dict[int, float]) -> np.ndarray:
    return sum((a * np.cos(2 * math.pi * k * f0 * t + 0.3 * k) for k, a in amps.items()),
               np.zeros_like(t))


def test_projection_keeps_the_harmonics_and_drops_the_rest() -> None:
    """4800 1/min (31.25 samples per revolution, 4 revolutions = 125 samples: bins exact):
    DC + spindle + tooth (z 4) + 2x tooth pass unchanged to 1e-9 once the window is filled; a
    non-harmonic 97 Hz line is removed to its sidelobe leakage, white noise (it passes with
    the window's equivalent bandwidth: 4 bins of 2/N each, sqrt(7/N) of its RMS; bound 1.5x
    that)."""
    n = 6000
    t = np.arange(n) / FS
    f0 = 80.0
    harm = _harmonics(t, f0, {0: 120.0, 1: 300.0, 4: 800.0, 8: 150.0})
    rng = np.random.default_rng(3)
    noise = 50.0 * rng.standard_normal(n)
    opts = PeriodicOptions(teeth=4, exact_acceleration=False)
    rpm = np.full(n, 4800.0)
    clean = periodic_force(harm + 200.0 * np.sin(2 * math.pi * 97.0 * t), np.zeros(n), rpm, FS,
                           opts)
    w = round(0.25 * FS / 125) * 125  # window: >= 0.25 s in whole revolutions (rdft)
    assert w >= 625
    inner = slice(800, None)
    # the rectangular window's sidelobe: 97 Hz lies 17 Hz = 4.25 bins (1 / 0.25 s) from the
    # 80 Hz unit, response <= 1 / (pi 4.25) = 7.5 % (a longer min_window_s leaks less)
    assert np.max(np.abs(clean[inner] - harm[inner])) < 0.08 * 200.0
    out = periodic_force(harm + noise, np.zeros(n), rpm, FS, opts)
    resid = np.sqrt(np.mean((out - harm)[inner] ** 2))
    assert resid < 1.5 * 50.0 * math.sqrt(7.0 / 625.0)
    exact = periodic_force(harm, np.zeros(n), rpm, FS, opts)
    assert np.max(np.abs(exact[inner] - harm[inner])) < 1e-9 * 1000.0


def test_stage_keeps_the_chain_force_where_it_cannot_act() -> None:
    """Spindle standing, the first window after a speed change and after the trace start:
    the input force comes back unchanged."""
    n = 5000
    rng = np.random.default_rng(0)
    f = rng.standard_normal(n)
    rpm = np.concatenate([np.zeros(2000), np.full(3000, 1200.0)])
    out = periodic_force(f, np.zeros(n), rpm, FS, PeriodicOptions(teeth=2))
    assert np.array_equal(out[:2000], f[:2000])
    assert np.array_equal(out[2000:2600], f[2000:2600])  # window 0.25 s = 625 samples
    assert not np.allclose(out[2700:], f[2700:])


def test_fir_response_is_the_aligned_acceleration() -> None:
    """H(w) of fir_response against aligned_accel on sampled cosines (closed form: the FIR of
    a sinusoid is Re(H A e^{j w t})) at 40 / 160 / 320 Hz, 1e-9 relative."""
    t = np.arange(3000) / FS
    for f in (40.0, 160.0, 320.0):
        x = 0.02 * np.cos(2 * math.pi * f * t + 0.4)
        h = fir_response(np.array([f]), FS, 2)[0]
        ref = np.real(h * 0.02 * np.exp(1j * (2 * math.pi * f * t + 0.4)))
        a = aligned_accel(x, FS)
        inner = slice(10, -5)
        assert np.max(np.abs(a[inner] - ref[inner])) < 1e-9 * np.max(np.abs(ref)), f


def test_exact_acceleration_correction_closed_form() -> None:
    """Rigid time-aligned transfer (J_al): a following error e = A cos(w t) at the tooth
    frequency gives the force correction -s k_F J_al (a_exact - a_al), a_exact = -w^2 e,
    a_al the FIR (its error at 160 Hz is the +6 deg / 1.03 of the design); 1e-6 relative.
    Above the FIR's design band (0.168 fs = 420 Hz) no correction."""
    n = 5000
    t = np.arange(n) / FS
    tp = TransferParams((3.3e-3,), 312.5, 0.0, 2)
    sk = -640.0
    for f0, k, corrected in ((40.0, 4, True), (120.0, 4, False)):
        f = k * f0
        e = 0.001 * np.cos(2 * math.pi * f * t)
        out = periodic_force(np.zeros(n), e, np.full(n, f0 * 60.0), FS,
                             PeriodicOptions(teeth=4), tp, sk)
        want = -sk * 3.3e-3 * (-(2 * math.pi * f) ** 2 * e - aligned_accel(e, FS))
        inner = slice(1000, -5)
        if corrected:
            assert np.max(np.abs(want[inner])) > 1.0  # the FIR's error is not negligible
            assert np.max(np.abs(out[inner] - want[inner])) < 1e-6 * np.max(np.abs(want))
        else:
            assert np.max(np.abs(out[inner])) < 1e-9
    g_f, c_e = harmonic_gains(TransferParams((3.3e-3,), 312.5), np.array([160.0]), FS, sk)
    assert g_f[0] == 1.0 and c_e[0] == 0.0  # causal mode: not applicable


def test_two_mass_sensitivity_is_the_inverse_applied() -> None:
    """S(w) = G^-1(e^{jwT}) J_M + J_L against TransferParams.inverse_g run on a cosine
    (steady state, Tustin): the two-mass mode's response to its acceleration input."""
    tp = TransferParams((3.3e-3,), 312.5, 0.0, 2, antiresonance_hz=90.0, motor_share=0.55,
                        zeta_z=0.1, tau_s=2e-4)
    t = np.arange(20000) / FS
    for f in (40.0, 90.0, 160.0):
        x = np.cos(2 * math.pi * f * t)
        jm = 0.55 * 3.3e-3
        y = tp.inverse_g(jm * x, FS) + (3.3e-3 - jm) * x
        s = tp.accel_sensitivity(np.array([f]), FS)[0]
        ref = np.real(s * np.exp(2j * math.pi * f * t))
        tail = slice(15000, None)
        assert np.max(np.abs(y[tail] - ref[tail])) < 1e-6 * abs(s), f


def test_two_mass_stage_applies_the_continuous_time_inverse() -> None:
    """Two-mass mode with f_z 900 Hz at 2.5 kHz (Tustin prewarped at f_z compresses 320 Hz to
    0.19 f_z): the chain's process torque tau_p = G_d (u - J_M a_al) - J_L a_al on a net torque
    u and a following error e at 80 and 320 Hz (4800 1/min, z 4), through the stage, equals the
    continuous-time s k_F (G_a (U - J_M (-w^2) E) - J_L (-w^2) E) at each harmonic to 1e-6 of
    its amplitude (steady state), while the chain alone is off by more than 5 %."""
    n = 8000
    t = np.arange(n) / FS
    j, beta = 3.3e-3, 0.5
    tp = TransferParams((j,), 312.5, 0.0, 2, antiresonance_hz=900.0, motor_share=beta,
                        zeta_z=0.05, tau_s=2.0 * 0.05 / (2 * math.pi * 900.0))
    sk = -640.0
    u = 2.0 * np.cos(2 * math.pi * 80.0 * t + 0.4) + 1.5 * np.cos(2 * math.pi * 320.0 * t - 1.0)
    e = 2e-3 * np.cos(2 * math.pi * 80.0 * t + 1.1) + 3e-4 * np.cos(2 * math.pi * 320.0 * t)
    a_al = aligned_accel(e, FS, 2)
    chain = sk * (tp.inverse_g(u - beta * j * a_al, FS) - (1.0 - beta) * j * a_al)
    out = periodic_force(chain, e, np.full(n, 4800.0), FS, PeriodicOptions(teeth=4), tp, sk)
    want = np.zeros(n)
    for f, (ua, up), (ea, ep) in ((80.0, (2.0, 0.4), (2e-3, 1.1)),
                                  (320.0, (1.5, -1.0), (3e-4, 0.0))):
        w = 2 * math.pi * f
        g_a = tp.inverse_g_response(np.array([f]), FS, analog=True)[0]
        uc, ec = ua * np.exp(1j * up), ea * np.exp(1j * ep)
        fc = sk * (g_a * (uc + beta * j * w * w * ec) + (1.0 - beta) * j * w * w * ec)
        want += np.real(fc * np.exp(1j * w * t))
    tail = slice(4000, -5)
    scale = np.max(np.abs(want))
    assert np.max(np.abs(out[tail] - want[tail])) < 1e-6 * scale
    assert np.max(np.abs(chain[tail] - want[tail])) > 0.05 * scale


@pytest.mark.parametrize("teeth", [4, None])
def test_estimate_with_periodic_stage_on_a_rigid_axis(synth: Any, teeth: int | None) -> None:
    """A rigid axis (m = J_al) feeding at 5 mm/s with a periodic process force at 2400 1/min
    (z 4: 40 / 160 Hz), position quantised at 10 nm, exact accelerations in the torque. The
    chain (rigid time-aligned transfer with the TRUE J_al) errs by its FIR (+6 deg at
    160 Hz) and the quantisation noise; the periodic stage with the exact harmonic
    acceleration brings it within 0.2 % of the force RMS with the teeth known (measured
    0.04 %: quantisation noise in 4 bins) and 1.5 % with every order up to 0.4 fs (0.64 %:
    25 bins of it), at least 4x better than the chain (8.9 %)."""
    n = 15000
    t = np.arange(n) / FS
    f0 = 40.0
    force = _harmonics(t, f0, {0: 400.0, 1: 600.0, 4: 900.0})
    cfg = synth.CFG
    kf = cfg.force_per_torque
    j = 1.0e-3  # N*m per mm/s^2 (k_F j ~ 940 kg)
    # motion at the tooth harmonics on top of the feed (amplitude F_k / (J k_F w^2) [mm]),
    # torque by Newton with the exact acceleration: tau = J a + s F / k_F
    x_set = 5.0 * t
    x = x_set.copy()
    acc = np.zeros(n)
    for k, f_k in ((1, 600.0), (4, 900.0)):
        wk = 2 * math.pi * k * f0
        x += f_k / (j * kf) / wk ** 2 * np.cos(wk * t + 0.3 * k)
        acc -= f_k / (j * kf) * np.cos(wk * t + 0.3 * k)
    tau = j * acc + cfg.tool_force_sign * force / kf
    xq = np.round(x * 1e5) / 1e5  # 10 nm scale resolution
    tr = Trace(time_s=t, axes={"x": AxisTrace(tau, xq, x_set)}, spindle_rpm=np.full(n, 2400.0),
               ref_force_n={"x": force})
    machine = synth.machine(FS)
    model = DriveModel(axes={"x": AxisModel({"transfer": TransferParams((j,), 312.5, 0.0, 2)})},
                       fs_hz=FS, trace_sha256="synthetic")
    plain = estimate(tr, machine, model).force_n["x"]
    per = estimate(tr, machine, model, periodic=PeriodicOptions(teeth=teeth)).force_n["x"]
    inner = slice(3000, -10)

    def err(est: np.ndarray) -> float:
        return float(np.sqrt(np.mean((est - force)[inner] ** 2) / np.mean(force[inner] ** 2)))

    bound = 0.002 if teeth else 0.015
    assert err(per) < bound, (err(per), err(plain))
    assert err(per) < 0.25 * err(plain)


def test_detected_orders_are_the_lines_out_of_the_noise() -> None:
    """Spindle and tooth pass (z 4) of 300 / 800 N in white noise of 50 N RMS, plus a 2x line
    of 2 N: over n = 5000 samples a line of amplitude A has bin power (n A / 2)^2 against the
    noise's n sigma^2, ratio n A^2 / (4 sigma^2): 45000 for the 300 N line, 2 for the 2 N one
    (below the threshold 20). Detection at 2400 1/min keeps exactly (0, 1, 4) of the
    candidates, orders 0..25 (up to 0.4 fs = 1000 Hz)."""
    from spindlewatch.drive.periodic import detect_orders

    n = 5000
    t = np.arange(n) / FS
    rng = np.random.default_rng(7)
    x = _harmonics(t, 40.0, {0: 100.0, 1: 300.0, 2: 2.0, 4: 800.0}) + 50.0 * rng.standard_normal(n)
    cand = PeriodicOptions().orders_for(40.0, FS)
    assert len(cand) == 26
    assert detect_orders(x, 40.0, FS, cand, 20.0) == (0, 1, 4)
