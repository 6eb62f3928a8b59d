"""Numba kernel: one feed axis (two-mass transmission, friction, cascade control) over a series.

State (SI, motor side in rad, load side in m): motor angle theta, speed w; load position x,
velocity v; LuGre bristle states z (load, m) and zm (motor, rad); speed-loop integrator; actual
torque tau_e (current loop output); smoothed torque for the record.

Mechanics (r = p / (2 pi i) [m/rad], eta the screw/belt efficiency, both directions):

    q   = r theta + e_p(theta / i) - x     transmission deflection referred to the load
                                           (e_p: periodic lead/pitch error of the screw)
    F_s = k q + c dq/dt                    (dead zone of +-b/2 in q with backlash)
    J dw/dt = tau_e - T_fm(w) - T_rip(theta) - (r / eta) F_s
    m dv/dt = F_s - F_f(v, x, t) - F_g - F_d(t)

F_d is the drive force of the process (machine.tool_force_sign * F_tool), F_g the net weight. In
steady state at constant speed this gives tau_e = T_fm + (r / eta) (F_f + F_g + F_d), i.e.
``tau = tau_friction + F_drive / force_per_torque`` (CONTRACTS.md). The undamped two-mass
frequency is w0^2 = k (1/m + r^2 / (eta J)) (``plant.two_mass_frequency_hz``).

Friction (load; motor side alike in rotation): LuGre (Canudas de Wit, Olsson, Astrom, Lischinsky,
IEEE TAC 40(3) 1995) with the seed-001 eq. 6 steady-state curve,
    g(v) = f_th(t) (c1 (1 + a_c sgn v) + dF_pos(x) + mu_n |F_perp| + c2 exp(-c3 |v|)),
    dz/dt = v - sigma0 |v| z / g(v),   F_f = sigma0 z + sigma1 dz/dt + f_th c4 v,
with z advanced by the exact solution for v constant over the step (unconditionally stable
although z is stiff at speed); "static" replaces sgn(v) by tanh(v / eps) and has no state.

Scheme: fixed step h (<= max_step_s, an integer divisor of 1/fs_sim), semi-implicit (symplectic)
Euler for the mechanics. Speed PI every n_speed steps on the quantised measured motor angle
theta_q = quant(theta + e_enc(theta)), speed = d theta_q / T_speed, conditional-integration
anti-windup. Position P every n_pos steps on held setpoint and feedback; speed feedforward from
the held setpoint difference quotient; with feedforward on, the setpoint seen by the P controller
passes a PT1 of the speed loop's equivalent time constant (Sinumerik MD32810
EQUIV_SPEEDCTRL_TIME) so that the axis does not overshoot. Current loop
tau_e += (1 - exp(-h / T_i)) (tau_c - tau_e). Each record is the state at the start of step j,
before that step's controller updates.

Measurement chain (optional, ``plant.daq``): with second-order sections ``sos`` (rows b0 b1 b2
a0=1 a1 a2, a causal low-pass designed at the step rate 1/h) every channel's sequence of
step-start values passes the cascade in transposed direct form II, per section
    y = b0 u + s1,   s1 <- b1 u - a1 y + s2,   s2 <- b2 u - a2 y
(the form of ``scipy.signal.sosfilt``), its states started at the steady state of the channel's
value at step 0 (``zi`` = ``scipy.signal.sosfilt_zi(sos)``, per unit input), and the records
take the filtered values: a DAQ's anti-alias filter before its sampler, with bounded memory
(2 states per section and channel). Zero sections: the raw states are recorded.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

# parameter vector layout
H, R, ETA, IRATIO, J, M, K, C, BHALF = 0, 1, 2, 3, 4, 5, 6, 7, 8
KV, FF, KP, TN, TSPEED, TPOS, ALPHA_I, TLIM, FB_LOAD, ENC, SCALE = (
    9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19)
LF_ON, LF_LUGRE, C1, C2, C3, C4, SIG0, SIG1, EPSV = 20, 21, 22, 23, 24, 25, 26, 27, 28
NL_MU, TH_FRAC, TH_TAU, TH_START = 29, 30, 31, 32
MF_ON, MF_LUGRE, TCM, BM, SIG0M, SIG1M, EPSW = 33, 34, 35, 36, 37, 38, 39
FG, ALPHA_MEAS, OPEN_LOOP, ALPHA_SYM, ASYM = 40, 41, 42, 43, 44
N_PARAMS = 45

# recorded channels
CH_TAU, CH_TAU_MEAS, CH_X, CH_THETA, CH_W, CH_V, CH_FF, CH_TFM = 0, 1, 2, 3, 4, 5, 6, 7
CH_COG, CH_SCR, CH_FS, CH_INTEG, CH_Z, CH_WREF, CH_PITCH, CH_ENC = 8, 9, 10, 11, 12, 13, 14, 15
CH_TAUC, CH_FD, CH_XSET = 16, 17, 18
N_CH = 19


@njit(cache=True)
def _lugre(z: float, v: float, g: float, sig0: float, sig1: float, h: float) -> tuple[float, float]:
    """One LuGre step: new bristle state and friction force sigma0 z + sigma1 dz/dt (no viscous)."""
    a = sig0 * abs(v) / g
    if a * h > 1e-12:
        zss = np.sign(v) * g / sig0
        zn = zss + (z - zss) * np.exp(-a * h)
    else:
        zn = z + v * h
    return zn, sig0 * zn + sig1 * (zn - z) / h


@njit(cache=True)
def _ripple(angle: float, harm: npt.NDArray[np.float64], amp: npt.NDArray[np.float64],
            ph: npt.NDArray[np.float64]) -> float:
    s = 0.0
    for n in range(harm.shape[0]):
        s += amp[n] * np.sin(harm[n] * angle + ph[n])
    return s


@njit(cache=True)
def _ripple_slope(angle: float, harm: npt.NDArray[np.float64], amp: npt.NDArray[np.float64],
                  ph: npt.NDArray[np.float64]) -> float:
    s = 0.0
    for n in range(harm.shape[0]):
        s += amp[n] * harm[n] * np.cos(harm[n] * angle + ph[n])
    return s


@njit(cache=True)
def simulate_axis_kernel(
    xset: npt.NDArray[np.float64],
    fd: npt.NDArray[np.float64],
    fperp: npt.NDArray[np.float64],
    tau_in: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64],
    cog: npt.NDArray[np.float64],
    scr: npt.NDArray[np.float64],
    posf: npt.NDArray[np.float64],
    pitch: npt.NDArray[np.float64],
    enc: npt.NDArray[np.float64],
    n_sub: int,
    n_speed: int,
    n_pos: int,
    rec_idx: npt.NDArray[np.int64],
) -> npt.NDArray[np.float64]:
    """:func:`simulate_axis_kernel_daq` without a measurement filter (point sampling)."""
    return simulate_axis_kernel_daq(xset, fd, fperp, tau_in, p, cog, scr, posf, pitch, enc,
                                    n_sub, n_speed, n_pos, rec_idx, np.zeros((0, 6)),
                                    np.zeros((0, 2)))


@njit(cache=True)
def simulate_axis_kernel_daq(
    xset: npt.NDArray[np.float64],
    fd: npt.NDArray[np.float64],
    fperp: npt.NDArray[np.float64],
    tau_in: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64],
    cog: npt.NDArray[np.float64],
    scr: npt.NDArray[np.float64],
    posf: npt.NDArray[np.float64],
    pitch: npt.NDArray[np.float64],
    enc: npt.NDArray[np.float64],
    n_sub: int,
    n_speed: int,
    n_pos: int,
    rec_idx: npt.NDArray[np.int64],
    sos: npt.NDArray[np.float64],
    zi: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """Integrate one axis over ``len(xset) * n_sub`` steps; returns (len(rec_idx), N_CH).

    xset [m] position setpoint, fd [N] process drive force, fperp [N] perpendicular process force
    magnitude, tau_in [N*m] motor torque for open loop (p[OPEN_LOOP] = 1), all at fs_sim;
    cog/scr rows (harmonics, amplitudes [N*m], phases); posf rows (wavenumber [rad/m],
    amplitude [N], phase); pitch rows (harmonics per screw rev, amplitudes [m], phases): nut
    position error; enc rows (harmonics per motor rev, amplitudes [rad], phases): error of the
    measured motor angle; rec_idx sorted step indices to record; sos (n_sec, 6) second-order
    sections of the measurement filter at the step rate (a0 = 1; n_sec = 0: none), zi (n_sec, 2)
    their steady-state states per unit input. Channels CH_FD and CH_XSET record the process
    drive force and the position setpoint acting in the step.
    """
    h = p[H]
    r = p[R]
    reta = r / p[ETA]
    inv_i = 1.0 / p[IRATIO]
    k = p[K]
    c = p[C]
    bh = p[BHALF]
    n_in = xset.shape[0]
    out = np.zeros((rec_idx.shape[0], N_CH))
    open_loop = p[OPEN_LOOP] > 0.5
    fb_load = p[FB_LOAD] > 0.5

    # initial equilibrium: axis at rest at the first setpoint, holding weight + process force
    f0 = p[FG] + fd[0]
    q0 = f0 / k + np.sign(f0) * bh
    if fb_load or open_loop:
        x = xset[0]
        theta = (x + q0) / r
        for _ in range(3):  # r theta + e_p(theta / i) = x + q0 (fixed point; |e_p'| << r)
            theta = (x + q0 - _ripple(theta * inv_i, pitch[0], pitch[1], pitch[2])) / r
    else:
        theta = xset[0] / r
        x = r * theta - q0 + _ripple(theta * inv_i, pitch[0], pitch[1], pitch[2])
    w = 0.0
    v = 0.0
    z = 0.0
    zm = 0.0
    integ = reta * f0 + _ripple(theta, cog[0], cog[1], cog[2]) + _ripple(
        theta * inv_i, scr[0], scr[1], scr[2])
    tau_e = 0.0 if open_loop else integ
    tau_meas = tau_e
    tau_c = tau_e
    w_ref = 0.0
    xs_prev = xset[0]
    xs_sym = xset[0]
    th_q_prev = np.floor((theta + _ripple(theta, enc[0], enc[1], enc[2])) / p[ENC]) * p[ENC]
    o = 0
    n_rec = rec_idx.shape[0]
    n_sec = sos.shape[0]
    cur = np.zeros(N_CH)
    filt = np.zeros(N_CH)
    fst = np.zeros((N_CH, n_sec, 2))
    for j in range(n_in * n_sub):
        kin = j // n_sub
        t = j * h
        # process forces linearly interpolated between input samples (first-order hold): a
        # held (zero-order) force acts, in band, T_s / 2 after the sample that is written to
        # the trace as the reference (50 us at fs_sim 10 kHz: +1.3 % apparent inertia and
        # +4 deg at 320 Hz on the Dolen benchmark); interpolated, the force acting at an
        # output instant is the reference itself
        kn1 = kin + 1 if kin + 1 < n_in else kin
        frac = (j - kin * n_sub) / n_sub
        fd_j = fd[kin] + frac * (fd[kn1] - fd[kin])
        fperp_j = fperp[kin] + frac * (fperp[kn1] - fperp[kin])
        # ---- forces at the start of the step
        th_s = theta * inv_i
        e_p = _ripple(th_s, pitch[0], pitch[1], pitch[2])
        q = r * theta + e_p - x
        qd = r * w + _ripple_slope(th_s, pitch[0], pitch[1], pitch[2]) * w * inv_i - v
        th_meas = theta + _ripple(theta, enc[0], enc[1], enc[2])
        if bh > 0.0:
            if q > bh:
                fs = k * (q - bh) + c * qd
            elif q < -bh:
                fs = k * (q + bh) + c * qd
            else:
                fs = 0.0
        else:
            fs = k * q + c * qd
        ff = 0.0
        if p[LF_ON] > 0.5:
            fth = 1.0
            if p[TH_FRAC] != 0.0:
                fth = 1.0 + p[TH_FRAC] * (1.0 - np.exp(-(t + p[TH_START]) / p[TH_TAU]))
            c1 = p[C1] * (1.0 + p[ASYM] * np.sign(v)) + p[NL_MU] * fperp_j
            for n in range(posf.shape[1]):
                c1 += posf[1, n] * np.cos(posf[0, n] * x + posf[2, n])
            g = fth * (c1 + p[C2] * np.exp(-p[C3] * abs(v)))
            if p[LF_LUGRE] > 0.5:
                z, ff = _lugre(z, v, g, p[SIG0], p[SIG1], h)
            else:
                ff = g * np.tanh(v / p[EPSV])
            ff += fth * p[C4] * v
        tfm = 0.0
        if p[MF_ON] > 0.5:
            if p[MF_LUGRE] > 0.5:
                zm, tfm = _lugre(zm, w, p[TCM], p[SIG0M], p[SIG1M], h)
            else:
                tfm = p[TCM] * np.tanh(w / p[EPSW])
            tfm += p[BM] * w
        tcog = _ripple(theta, cog[0], cog[1], cog[2])
        tscr = _ripple(th_s, scr[0], scr[1], scr[2])
        # ---- record the state at t = j h (through the measurement filter if there is one)
        due = o < n_rec and rec_idx[o] == j
        if n_sec > 0 or due:
            cur[CH_TAU] = tau_e
            cur[CH_TAU_MEAS] = tau_meas
            cur[CH_X] = x
            cur[CH_THETA] = theta
            cur[CH_W] = w
            cur[CH_V] = v
            cur[CH_FF] = ff
            cur[CH_TFM] = tfm
            cur[CH_COG] = tcog
            cur[CH_SCR] = tscr
            cur[CH_FS] = fs
            cur[CH_INTEG] = integ
            cur[CH_Z] = z
            cur[CH_WREF] = w_ref
            cur[CH_PITCH] = e_p
            cur[CH_ENC] = th_meas - theta
            cur[CH_TAUC] = tau_c
            cur[CH_FD] = fd_j
            cur[CH_XSET] = xset[kin]
        if n_sec > 0:
            if j == 0:
                for ch in range(N_CH):
                    for s in range(n_sec):
                        fst[ch, s, 0] = zi[s, 0] * cur[ch]
                        fst[ch, s, 1] = zi[s, 1] * cur[ch]
            for ch in range(N_CH):
                u = cur[ch]
                for s in range(n_sec):
                    y = sos[s, 0] * u + fst[ch, s, 0]
                    fst[ch, s, 0] = sos[s, 1] * u - sos[s, 4] * y + fst[ch, s, 1]
                    fst[ch, s, 1] = sos[s, 2] * u - sos[s, 5] * y
                    u = y
                filt[ch] = u
        while o < n_rec and rec_idx[o] == j:
            out[o, :] = filt if n_sec > 0 else cur
            o += 1
        # ---- control cascade
        if open_loop:
            tau_e = tau_in[kin]
        else:
            if j % n_pos == 0:
                xs = xset[kin]
                if fb_load:
                    xfb = np.round(x / p[SCALE]) * p[SCALE] if p[SCALE] > 0.0 else x
                else:
                    xfb = r * np.floor(th_meas / p[ENC]) * p[ENC]
                vff = (xs - xs_prev) / p[TPOS]
                xs_prev = xs
                xs_sym += p[ALPHA_SYM] * (xs - xs_sym)
                w_ref = (p[KV] * (xs_sym - xfb) + p[FF] * vff) / r
            if j % n_speed == 0:
                th_q = np.floor(th_meas / p[ENC]) * p[ENC]
                w_meas = (th_q - th_q_prev) / p[TSPEED]
                th_q_prev = th_q
                e = w_ref - w_meas
                u = p[KP] * e + integ
                windup = False
                if u > p[TLIM]:
                    tau_c = p[TLIM]
                    windup = e > 0.0
                elif u < -p[TLIM]:
                    tau_c = -p[TLIM]
                    windup = e < 0.0
                else:
                    tau_c = u
                if not windup:
                    integ += p[KP] * p[TSPEED] / p[TN] * e
            tau_e += p[ALPHA_I] * (tau_c - tau_e)
        if p[ALPHA_MEAS] >= 1.0:
            tau_meas = tau_e
        else:
            tau_meas += p[ALPHA_MEAS] * (tau_e - tau_meas)
        # ---- semi-implicit Euler
        w += h * (tau_e - tfm - tcog - tscr - reta * fs) / p[J]
        v += h * (fs - ff - p[FG] - fd_j) / p[M]
        theta += h * w
        x += h * v
    return out
