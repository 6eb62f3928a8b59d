"""Closed-loop FRF identification and the transfer stage's two-mass mode (drive/two_mass.py,
drive/effects/transfer.py).

Truth: a LINEAR two-mass axis (motor m_M, screw k + d s, load m_L, load position measured) in a
P position / PI speed cascade, simulated exactly (zero-order hold at 20 kHz, scipy's
cont2discrete + dlsim) and recorded at 2.5 kHz. Its mechanical transfer function from motor
force to load acceleration is known in closed form,
a_L / F_m = (d s + k) / (m_M m_L s^2 + m_tot (d s + k)), and so is the load force a process
force F puts on it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import cont2discrete, dlsim

from spindlewatch.drive.effects.base import ChainContext, params_from_dict, params_to_dict
from spindlewatch.drive.effects.transfer import (
    ZETA_MIN,
    ZETA_REG,
    TransferParams,
    aligned_accel,
    aligned_accel_taps,
    inverse_damping,
)
from spindlewatch.drive.estimate import estimate, model_lookahead_samples, model_warmup_samples
from spindlewatch.drive.model import AxisModel, DriveModel
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.drive.two_mass import (
    closed_loop_frf,
    excitation_window,
    identify_frf,
    two_mass_accel_per_force,
)
from spindlewatch.machine import AxisConfig, MachineDescription
from spindlewatch.traces.trace import AxisTrace, Trace

FS = 2500.0
SUB = 8  # 20 kHz simulation
M_M, M_L = 600.0, 600.0
K_EX = 200e6  # [N/m]: f_z = sqrt(k / m_M) = 91.9 Hz, f_0 = 130 Hz (the example plant's X)
ZETA = 0.05
KV, KP, TN = 33.3, 2.2 * (2 * math.pi / 0.016) ** 2, 0.02  # [1/s], [N s/m], [s]


def _damping(k: float) -> float:
    return 2.0 * ZETA * math.sqrt(k * M_M * M_L / (M_M + M_L))


def simulate(k: float, x_set: np.ndarray, f_proc: np.ndarray, seed: int = 0,
             noise_n: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """(motor force [N], load position [m]) at FS of the linear cascade for the setpoint
    x_set [m] and a process force f_proc [N] on the load (both at FS, interpolated),
    plus a white disturbance force on the motor (noise_n RMS at the 20 kHz step, fed back by
    the loop: what biases the open-loop FRF estimate) and 0.1 um position quantisation.
    States x_M, v_M, x_L, v_L, integral of the speed error; P position loop on the motor."""
    d = _damping(k)
    # F = KP (e + I / TN), e = KV (x_set - x_M) + v_set - v_M, I' = e
    A = np.zeros((5, 5))
    B = np.zeros((5, 4))  # inputs: x_set, v_set, f_proc, f_noise
    A[0, 1] = 1.0
    A[2, 3] = 1.0
    # motor: m_M a_M = F + f_noise - k (x_M - x_L) - d (v_M - v_L)
    A[1, 0] = (-KP * KV - k) / M_M
    A[1, 1] = (-KP - d) / M_M
    A[1, 2] = k / M_M
    A[1, 3] = d / M_M
    A[1, 4] = KP / TN / M_M
    B[1, 0] = KP * KV / M_M
    B[1, 1] = KP / M_M
    B[1, 3] = 1.0 / M_M
    # load: m_L a_L = k (x_M - x_L) + d (v_M - v_L) - f_proc
    A[3, 0] = k / M_L
    A[3, 1] = d / M_L
    A[3, 2] = -k / M_L
    A[3, 3] = -d / M_L
    B[3, 2] = -1.0 / M_L
    A[4, 0] = -KV
    A[4, 1] = -1.0
    B[4, 0] = KV
    B[4, 1] = 1.0
    C = np.zeros((2, 5))
    C[0, [0, 1, 4]] = [-KP * KV, -KP, KP / TN]
    C[1, 2] = 1.0
    D = np.zeros((2, 4))
    D[0, :2] = [KP * KV, KP]
    sysd = cont2discrete((A, B, C, D), 1.0 / (FS * SUB), method="zoh")
    rng = np.random.default_rng(seed)
    n = x_set.size
    v_set = np.gradient(x_set, 1.0 / FS)
    # setpoint and process force linearly interpolated to the 20 kHz step (held over FS
    # samples they would make the controller's force a 2.5 kHz staircase: a half-sample delay)
    ts = np.arange(n * SUB) / (FS * SUB)
    tk = np.arange(n) / FS
    u = np.column_stack([np.interp(ts, tk, x_set), np.interp(ts, tk, v_set),
                         np.interp(ts, tk, f_proc), noise_n * rng.standard_normal(n * SUB)])
    _, y, _ = dlsim(sysd, u)
    y = y[::SUB]
    force = y[:, 0] + 2.0 * rng.standard_normal(n)  # + current measurement noise [N]
    pos = np.round(y[:, 1] / 1e-7) * 1e-7
    return force, pos


def chirp_setpoint(f1: float = 200.0, T: float = 8.0, a_max: float = 3.0) -> np.ndarray:
    """The identification scenario's chirp (simulate.path Excitation): log 2 Hz -> f1 over T,
    amplitude min(50 um, 0.3 a_max / w^2), 0.25 s cosine fades, 1 s rest either side [m]."""
    t = np.arange(int(T * FS)) / FS
    rate = math.log(f1 / 2.0) / T
    f = 2.0 * np.exp(rate * t)
    theta = 2 * np.pi * 2.0 * (np.exp(rate * t) - 1.0) / rate
    amp = np.minimum(50e-6, 0.3 * a_max / (2 * np.pi * f) ** 2)
    fade = np.clip(np.minimum(t, T - t) / 0.25, 0.0, 1.0)
    x = (0.5 - 0.5 * np.cos(np.pi * fade)) * amp * np.sin(theta)
    rest = np.zeros(int(FS))
    return np.concatenate([rest, x, rest])


_SIM: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def chirp_run(k: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if k not in _SIM:
        xs = chirp_setpoint()
        f, x = simulate(k, xs, np.zeros(xs.size))
        _SIM[k] = (xs, f, x)
    return _SIM[k]


def _acc(x: np.ndarray) -> np.ndarray:
    a = np.zeros_like(x)
    a[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) * FS * FS
    return a


def test_closed_loop_frf_matches_the_analytic_two_mass_transfer_function() -> None:
    xs, f, x = chirp_run(K_EX)
    win = excitation_window(xs, FS)
    assert win is not None
    fr, h, _, _ = closed_loop_frf(_acc(xs[win]), f[win], _acc(x[win]), FS, 512)
    half = np.pi * fr / FS
    h = h / np.where(half > 0, (np.sin(half) / np.where(half > 0, half, 1.0)) ** 2, 1.0)
    s = 2j * np.pi * np.maximum(fr, 1e-3)
    truth = two_mass_accel_per_force(s, M_M + M_L, 0.5, K_EX, _damping(K_EX), 0.0, 0.0)
    band = (fr >= 15.0) & (fr <= 180.0)
    err = np.abs(h - truth) / np.abs(truth)
    # away from the resonance within 8 % (measured 0.4-5 %): what remains is the 20 kHz hold
    # (0.5 deg at 100 Hz) and the finite averaging of the disturbance; within +-25 Hz of the
    # resonance (half-power width 2 zeta f_0 = 13 Hz, while the Hann window of 512 samples
    # smears over +-5 Hz) within 20 %
    near = np.abs(fr - 130.0) < 25.0
    assert float(np.max(err[band & ~near])) < 0.08
    assert float(np.max(err[band & near])) < 0.2


def test_open_loop_estimate_is_biased_where_the_instrument_is_not() -> None:
    # 10x the motor-side disturbance: the loop feeds it back into the force, so S_Fa / S_FF
    # is pulled towards the controller's inverse; S_ra / S_rF only gets noisier. Measured mean
    # relative error over 15-180 Hz: instrument 0.046, open loop 0.111 (seeded run)
    from scipy.signal import csd, welch

    xs = chirp_setpoint()
    f, x = simulate(K_EX, xs, np.zeros(xs.size), noise_n=300.0)
    win = excitation_window(xs, FS)
    assert win is not None
    fr, h, _, _ = closed_loop_frf(_acc(xs[win]), f[win], _acc(x[win]), FS, 512)
    half = np.pi * fr / FS
    g = np.where(half > 0, (np.sin(half) / np.where(half > 0, half, 1.0)) ** 2, 1.0)
    truth = two_mass_accel_per_force(2j * np.pi * np.maximum(fr, 1e-3), M_M + M_L, 0.5, K_EX,
                                     _damping(K_EX), 0.0, 0.0)
    band = (fr >= 15.0) & (fr <= 180.0)
    _, s_fa = csd(f[win], _acc(x[win]), fs=FS, nperseg=512)
    _, s_ff = welch(f[win], fs=FS, nperseg=512)
    e_inst = float(np.mean((np.abs(h / g - truth) / np.abs(truth))[band]))
    e_open = float(np.mean((np.abs(s_fa / s_ff / g - truth) / np.abs(truth))[band]))
    assert e_inst < 0.08
    assert e_open > 2.0 * e_inst


def test_example_stiffness_selects_two_mass_with_its_resonance() -> None:
    xs, f, x = chirp_run(K_EX)
    fit = identify_frf(xs, x, f, FS, M_M + M_L)
    assert fit is not None and fit.model == "two-mass", fit
    # the load-side FRF of a FRICTIONLESS two-mass axis is 1 / (m_tot + (m_M m_L / k) s^2):
    # it fixes m_tot and f_0 = sqrt(k m_tot / (m_M m_L)) only, not the split (the module doc
    # of two_mass; on the simulator the guideway's pre-sliding friction, which acts on the load
    # and not on the motor, is what separates m_M from m_L, see the simulator test below).
    # f_0 within 3 % (5 Hz bins; the fit interpolates between them)
    f0 = math.sqrt(K_EX * (1 / M_M + 1 / M_L)) / (2 * math.pi)
    assert fit.resonance_hz == pytest.approx(f0, rel=0.03)
    assert fit.cost_two_mass < 0.05 * fit.cost_rigid


def test_stiff_axis_comes_out_rigid() -> None:
    # 100x stiffer: resonance 1300 Hz, far above the 200 Hz chirp -> rigid, with the reason
    xs, f, x = chirp_run(100.0 * K_EX)
    fit = identify_frf(xs, x, f, FS, M_M + M_L)
    assert fit is not None and fit.model == "rigid", fit
    assert "rigid" in fit.reason


def test_no_chirp_no_frf() -> None:
    t = np.arange(int(10 * FS)) / FS
    xs = 5e-3 * t  # a constant-velocity move: nothing above 10 Hz
    assert identify_frf(xs, xs, np.zeros(t.size), FS, 1200.0) is None


# --- the transfer stage's two-mass mode against the closed form --------------------------

CFG = AxisConfig(screw_lead_mm=16.0, gear_ratio=1.0, moves="workpiece", vertical=False,
                 efficiency=1.0)
KF = CFG.force_per_torque  # [N per N*m]
J_TOT = (M_M + M_L) / KF * 1e-3  # [N*m per mm/s^2]


ZETA_Z = ZETA * math.sqrt(M_L / (M_M + M_L))  # d / (2 sqrt(k m_M)) of G^-1 [-]: 0.035


def _two_mass_params(k: float = K_EX, zeta: float = ZETA_Z) -> TransferParams:
    fz = math.sqrt(k / M_M) / (2 * math.pi)
    return TransferParams((J_TOT,), 0.125 * FS, 0.0, 2, fz, M_M / (M_M + M_L), zeta,
                          _damping(k) / k)


def _process_run() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Constant feed 5 mm/s with a process force of DC + 40 Hz + 160 Hz (the example's
    tooth passing range, one below and one above f_z = 92 Hz) on the load [N]."""
    t = np.arange(int(3.0 * FS)) / FS
    xs = 5e-3 * t
    fp = 800.0 + 1500.0 * np.cos(2 * np.pi * 40.0 * t + 0.3) + 1000.0 * np.cos(
        2 * np.pi * 160.0 * t + 1.1)
    f, x = simulate(K_EX, xs, fp, seed=3, noise_n=0.0)
    return t, xs, f, x


def test_two_mass_inverse_recovers_the_process_force() -> None:
    t, xs, f, x = _process_run()
    sig = AxisSignals.from_arrays(t, x * 1e3, xs * 1e3, f / KF, CFG, fs=FS)
    steady = t > 1.0
    # the drive force that balances the process force: F = F_s - m_L a_L = f_proc [N]
    ref = (800.0 + 1500.0 * np.cos(2 * np.pi * 40.0 * t + 0.3)
           + 1000.0 * np.cos(2 * np.pi * 160.0 * t + 1.1))

    def force(p: TransferParams) -> np.ndarray:
        tau = sig.torque_nm
        return np.asarray((tau - p.predict(sig, ChainContext(tau, {}))) * KF)

    def rel(est: np.ndarray) -> float:
        e = est[steady] - ref[steady]
        return float(np.sqrt(np.mean(e * e) / np.mean(ref[steady] ** 2)))

    rigid = replace(_two_mass_params(), antiresonance_hz=0.0)
    # true parameters (no friction, no noise but the 0.1 um quantisation): within 6 %
    # (measured 4.8 %: the aligned FIR pinned at f_z is 0.4 % / -0.8 deg off at 160 Hz, plus
    # the quantisation noise through m_L a_al; 6.6 % with the unpinned FIR); damped at 0.1
    # instead of the plant's 0.035 (the identification's regularisation) the 40 Hz component
    # turns by ~4 deg: measured 8.3 %, asserted >= 1.2x; the rigid inverse subtracts the whole
    # mass above f_z and is off by > 50 % (measured 105 %)
    exact = rel(force(_two_mass_params()))
    assert exact < 0.06
    assert rel(force(_two_mass_params(zeta=0.1))) > 1.2 * exact
    assert rel(force(rigid)) > 0.5


def test_two_mass_inverse_near_the_antiresonance() -> None:
    # an 80 Hz process force, 13 % below f_z = 92 Hz, where the spring force is ~4x the process
    # force and G^-1 ~4: an acceleration error eps becomes ~15 eps of force; the FIR pinned
    # exact at f_z (module doc) recovers it within 9 % (measured 6.2 %; the unpinned FIR,
    # +4 deg / +1.1 % at 80 Hz, gave 19.5 %)
    t = np.arange(int(3.0 * FS)) / FS
    xs = 5e-3 * t
    ref = 800.0 + 1000.0 * np.cos(2 * np.pi * 80.0 * t + 0.3)
    f, x = simulate(K_EX, xs, ref, seed=3, noise_n=0.0)
    sig = AxisSignals.from_arrays(t, x * 1e3, xs * 1e3, f / KF, CFG, fs=FS)
    p = _two_mass_params()
    tau = sig.torque_nm
    est = (tau - p.predict(sig, ChainContext(tau, {}))) * KF
    e = (est - ref)[t > 1.0]
    assert float(np.sqrt(np.mean(e * e) / np.mean(ref[t > 1.0] ** 2))) < 0.09
    # the pinned FIR against the closed form -w^2 at f_z (to rounding) and its constraints
    g = np.asarray(aligned_accel_taps(exact_at=p.antiresonance_hz / FS))
    k = np.arange(-2, g.size - 2)
    wz = 2 * math.pi * p.antiresonance_hz / FS
    assert abs(np.sum(g * np.exp(-1j * wz * k)) + wz * wz) < 1e-9 * wz * wz
    assert abs(np.sum(g)) < 1e-12 and abs(np.sum(k * g)) < 1e-11
    assert np.sum(k * k * g) == pytest.approx(2.0, abs=1e-10)


def test_pinned_acceleration_only_inside_the_fir_band() -> None:
    # f_z above ALIGNED_BAND fs (420 Hz at 2.5 kHz): the plain aligned FIR (pinning there has
    # noise gain 2.8 at 0.37 fs instead of 0.56); below it the pinned one
    t, xs, f, x = _process_run()
    sig = AxisSignals.from_arrays(t, x * 1e3, xs * 1e3, f / KF, CFG, fs=FS)
    tau = sig.torque_nm
    for fz, pinned in ((500.0, False), (92.0, True)):
        p = replace(_two_mass_params(), antiresonance_hz=fz)
        a = aligned_accel(sig.pos_mm, FS, 2, exact_at_hz=fz if pinned else 0.0)
        j = p.taps_nm_per_mm_s2[0]
        jm = p.motor_share * j
        want = tau - (p.inverse_g(tau - jm * a, FS) - (j - jm) * a)
        got = p.predict(sig, ChainContext(tau, {}))
        assert float(np.max(np.abs(got - want))) <= 1e-12 * float(np.max(np.abs(tau)))


def test_old_model_files_load_as_the_rigid_mode() -> None:
    d = params_to_dict(TransferParams((J_TOT,), 300.0, 0.0, 2))
    for k in ("antiresonance_hz", "motor_share", "zeta_z", "tau_s"):
        d.pop(k)
    p = params_from_dict(TransferParams, d)
    assert not p.two_mass and p.warmup_s == 1.1
    q = _two_mass_params()
    assert params_from_dict(TransferParams, params_to_dict(q)) == q
    assert q.warmup_s == pytest.approx(1.1 + math.log(1e12) / (ZETA_Z * 2 * math.pi
                                                               * q.antiresonance_hz))
    # below ZETA_MIN the damping is held at it (memory bound)
    r = replace(q, zeta_z=0.0)
    assert r.warmup_s == pytest.approx(1.1 + math.log(1e12) / (ZETA_MIN * 2 * math.pi
                                                               * q.antiresonance_hz))
    assert r.warmup_s <= TransferParams.max_warmup_s


_CH: dict[str, Any] = {}


def _chunk_setup() -> tuple[DriveModel, MachineDescription, Trace, np.ndarray]:
    if not _CH:
        _, xs, f, _ = _process_run()
        # rests and moves so chunks start in both
        xs2 = np.concatenate([xs, np.full(int(2 * FS), xs[-1]), xs[::-1]])
        _, x2 = simulate(K_EX, xs2, np.zeros(xs2.size), seed=4, noise_n=0.0)
        f2 = np.concatenate([f, np.full(xs2.size - f.size, f[-1])])
        tr = Trace(time_s=np.arange(xs2.size) / FS,
                   axes={"x": AxisTrace(f2 / KF, x2 * 1e3, xs2 * 1e3)},
                   spindle_rpm=np.zeros(xs2.size))
        machine = MachineDescription(sample_rate_hz=FS, axes={"x": CFG}, name="two-mass")
        model = DriveModel({"x": AxisModel({"transfer": _two_mass_params()})}, FS, "0" * 64)
        whole = estimate(tr, machine, model, stalled=None).force_n["x"]
        _CH.update(m=model, mc=machine, tr=tr, w=whole)
    return _CH["m"], _CH["mc"], _CH["tr"], _CH["w"]


@settings(max_examples=8, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.02, 0.3))
def test_two_mass_chunk_equals_whole_trace(start: float, length: float) -> None:
    model, machine, tr, whole = _chunk_setup()
    w = model_warmup_samples(model, FS, None)
    la = model_lookahead_samples(model)
    assert la == 2
    a = w + int(start * (tr.n - w - 10))
    b = min(tr.n, a + max(int(length * tr.n), 5))
    e = min(tr.n, b + la)
    got = estimate(tr.slice(a - w, e), machine, model, stalled=None).force_n["x"][w:w + b - a]
    scale = float(np.max(np.abs(whole)))
    # the contract: 1e-9 of the force scale (G^-1 started w >= its 1e-12 decay earlier)
    assert float(np.max(np.abs(got - whole[a:b]))) <= 1e-9 * scale


def test_two_mass_chunk_needs_its_warmup() -> None:
    model, machine, tr, whole = _chunk_setup()
    w = model_warmup_samples(model, FS, None)
    a = w + int(0.4 * FS)
    short = 20  # samples of warm-up: G^-1 (decay 49 ms at zeta 0.035) has not forgotten
    got = estimate(tr.slice(a - short, a + 500), machine, model, stalled=None).force_n["x"]
    assert float(np.max(np.abs(got[short:short + 400] - whole[a:a + 400]))) > 1e-6


# --- on the simulator: the example plant (two-mass) and its 100x stiffer variant ----------

_AIR: dict[float, tuple[Trace, MachineDescription]] = {}


def _simulated_air_cut(stiffness_factor: float) -> tuple[Trace, MachineDescription]:
    """The ``identification`` air cut of examples/dmc850v at 2.5 kHz, X axis only (cached)."""
    if stiffness_factor not in _AIR:
        _AIR[stiffness_factor] = _simulate_air_cut(stiffness_factor)
    return _AIR[stiffness_factor]


def _simulate_air_cut(stiffness_factor: float) -> tuple[Trace, MachineDescription]:
    from pathlib import Path

    from spindlewatch.simulate.plant_config import load_plant
    from spindlewatch.simulate.scenarios import run_scenario

    root = Path(__file__).resolve().parents[2]
    d = MachineDescription.load(root / "examples" / "dmc850v.toml").to_dict()
    d["sample_rate_hz"] = FS
    d["axes"] = {"x": d["axes"]["x"]}
    machine = MachineDescription.from_dict(d)
    plant = load_plant(root / "examples" / "dmc850v.plant.toml")
    if stiffness_factor != 1.0:
        ax = plant.axes["x"]
        mech = replace(ax.mechanics,
                       stiffness_n_per_um=ax.mechanics.stiffness_n_per_um * stiffness_factor)
        plant = replace(plant, axes={**plant.axes, "x": replace(ax, mechanics=mech)},
                        max_step_s=plant.max_step_s / math.sqrt(stiffness_factor) * 2.0)
    return run_scenario("identification", machine, plant, 202, fs_out=FS), machine


@pytest.mark.parametrize("factor", [1.0, 100.0])
def test_simulator_plant_selection(factor: float) -> None:
    tr, machine = _simulated_air_cut(factor)
    ax, cfg = tr.axes["x"], machine.axes["x"]
    # total moved mass as the chain's time-aligned inertia finds it on this air cut (1177 kg;
    # the plant: m_M = k_F J r = 597 kg, m_L = 600 kg)
    fit = identify_frf(ax.pos_set_mm * 1e-3, ax.pos_mm * 1e-3, ax.torque_nm * cfg.force_per_torque,
                       FS, 1177.0)
    assert fit is not None
    if factor == 100.0:
        # f_0 = 1300 Hz, far above the 200 Hz chirp: rigid
        assert fit.model == "rigid", fit
        return
    assert fit.model == "two-mass", fit
    # the plant: f_z = sqrt(k / m_M) = 92.1 Hz, f_0 = 130 Hz, beta = 0.50. The chirp moves the
    # table by 0.6-3 um above 70 Hz, inside the guideway friction's pre-sliding range (2 um):
    # the bristles act as springs and dampers to ground on the load (and the bearings' on the
    # motor), which the fit carries as nuisances and which is what separates m_M from m_L;
    # measured f_z 91.8 Hz (-0.4 %), f_0 138 Hz (+6 %), beta 0.56 (+0.06). Tolerances: f_z and
    # f_0 within 20 %, beta within 0.1 (the Y axis of the same air cut comes out at f_z -13 %,
    # beta +0.18: the split is the weak part, docs/drive.md)
    assert fit.antiresonance_hz == pytest.approx(92.1, rel=0.2)
    assert fit.resonance_hz == pytest.approx(130.3, rel=0.2)
    assert fit.motor_share == pytest.approx(0.5, abs=0.1)


def test_simulator_split_from_the_data_sheet_inertia() -> None:
    # with the motor-side inertia known (rotor 2.5e-3 + screw 1.8e-3 kg m^2, the plant TOML's
    # data-sheet values) the split is held: beta = J r / J_al = 0.508 (plant 0.499), and f_z
    # = f_0 sqrt(1 - beta) follows from the well-determined resonance (f_0 138 Hz on seeds
    # 202-206, plant 130 Hz): f_z 96.8-97.3 Hz there. Within 10 % of the plant's 92.1 Hz (the
    # f_0 bias of the pre-sliding nuisances, +6 %, carries over)
    tr, machine = _simulated_air_cut(1.0)
    ax, cfg = tr.axes["x"], machine.axes["x"]
    beta = 4.3e-3 * (2 * math.pi / 16.0) / 3.3256e-3
    fit = identify_frf(ax.pos_set_mm * 1e-3, ax.pos_mm * 1e-3, ax.torque_nm * cfg.force_per_torque,
                       FS, 1177.0, motor_share=beta)
    assert fit is not None and fit.model == "two-mass"
    assert fit.motor_share == beta
    assert fit.antiresonance_hz == pytest.approx(92.1, rel=0.1)
    assert fit.antiresonance_hz == pytest.approx(fit.resonance_hz * math.sqrt(1 - beta), rel=1e-9)


def test_machine_description_inertia_reaches_the_transfer_fit() -> None:
    # the data-sheet inertia given as the machine TOML's axis key (not as a Python fit option)
    # holds the split of the identified transfer stage: beta = J_m r / J_al with J_al the
    # stage's own fitted inertia, exactly (the FRF fit keeps a given share)
    from spindlewatch.drive.identify import identify

    tr, machine = _simulated_air_cut(1.0)
    d = machine.to_dict()
    d["axes"]["x"]["motor_inertia_kgm2"] = 4.3e-3
    with_sheet = MachineDescription.from_dict(d)
    assert MachineDescription.from_dict(with_sheet.to_dict()) == with_sheet
    res = identify(tr, with_sheet)
    tp = res.model.axes["x"].effects["transfer"]
    assert not any("UNIDENTIFIABLE" in n for n in res.report.notes())  # the split was given
    # without the data sheet the report says the split is a guess and what to give instead
    notes = identify(tr, machine).report.notes()
    assert any("UNIDENTIFIABLE" in n and "motor_inertia_kgm2" in n for n in notes), notes
    r = with_sheet.axes["x"].motor_rad_per_mm
    assert tp.antiresonance_hz > 0.0
    assert tp.motor_share == pytest.approx(4.3e-3 * r / tp.taps_nm_per_mm_s2[0], rel=1e-9)
    # the f_z it gives: 96.8-97.3 Hz on seeds 202-206 (plant 92.1 Hz; see the test above)
    assert tp.antiresonance_hz == pytest.approx(92.1, rel=0.1)
    # G^-1 regularised: the fitted zeta = tau w_z / 2 = d / (2 sqrt(k m_M)) (measured 0.066,
    # plant 0.035) raised to ZETA_REG
    zeta_fit = tp.tau_s * math.pi * tp.antiresonance_hz
    assert ZETA_MIN < zeta_fit < ZETA_REG
    assert tp.zeta_z == ZETA_REG


def test_inverse_damping_and_its_memory_bound() -> None:
    assert inverse_damping(0.035) == ZETA_REG
    assert inverse_damping(0.2) == 0.2
    # a given zeta below ZETA_REG (a known plant damping) is used down to ZETA_MIN
    q = _two_mass_params()
    assert q.warmup_s == pytest.approx(1.1 + math.log(1e12) / (ZETA_Z * 2 * math.pi
                                                               * q.antiresonance_hz))


def test_machine_description_rejects_an_implausible_inertia() -> None:
    from spindlewatch.machine import MachineDescriptionError

    d = MachineDescription.load("examples/dmc850v.toml").to_dict()
    d["axes"]["y"]["motor_inertia_kgm2"] = -1.0
    with pytest.raises(MachineDescriptionError, match=r"axes\.y\.motor_inertia_kgm2"):
        MachineDescription.from_dict(d)


def test_load_side_frf_does_not_see_the_split() -> None:
    """Closed form behind the identification note: with F = 0, a_L / F_m = c / (m_M m_L s^2 +
    m_tot c), c = k + d s. Two splits (beta 0.3 and 0.7) with the same m_tot, f_0 =
    sqrt(k m_tot / (m_M m_L)) / 2 pi and d / (m_M m_L) give the same FRF to rounding, while the
    process-force inverse F = G^-1 (F_m - m_M a_L) - m_L a_L, G^-1 = c / (m_M s^2 + c), differs
    by tens of percent around f_z = f_0 sqrt(1 - beta)."""
    # d / (m_M m_L) = 2 zeta_0 w_0 / m_tot with zeta_0 = 0.05 [1/(kg s)]
    m_tot, f0 = 1200.0, 130.0  # kg, Hz
    dn = 2 * 0.05 * 2 * math.pi * f0 / m_tot
    s_ = 2j * math.pi * np.linspace(10.0, 400.0, 200)
    frf, inv = [], []
    for beta in (0.3, 0.7):
        m_m, m_l = beta * m_tot, (1 - beta) * m_tot
        k = (2 * math.pi * f0) ** 2 * m_m * m_l / m_tot
        c = k + dn * m_m * m_l * s_
        g_l = c / (m_m * m_l * s_ ** 2 + m_tot * c)
        frf.append(g_l)
        inv.append(c / (m_m * s_ ** 2 + c))  # G^-1 of this split
    assert np.max(np.abs(frf[0] - frf[1]) / np.abs(frf[0])) < 1e-12
    assert np.max(np.abs(inv[0] - inv[1]) / np.abs(inv[0])) > 0.3
