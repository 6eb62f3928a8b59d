"""Two-mass extension of Dolen's estimator: per-harmonic compliance correction in the RDFT network.

Seed 001's drive model (eq. 4) is rigid. A ball-screw axis is a two-mass system: motor side m_M
(rotor, screw inertia seen at the table), load m_L, transmission stiffness k and damping d. With
the LOAD position measured (a_L its acceleration) and F_d the drive force on the load:

    m_L a_L = F_s - F_d,  F_m = m_M a_M + F_s,  F_s = (k + s d)(x_M - x_L)
    =>  F_m(w) = (m_M + m_L G(w)) a_L(w) + G(w) F_d(w),   G(w) = 1 - w^2 / (w_z^2 (1 + j w tau))

with w_z = sqrt(k / m_M) (the motor mass on the spring with the load held) and tau = d / k. In
the periodic steady state the RDFT network gives the phasor of every harmonic, so the exact
inverse is one complex factor per harmonic (no differentiation beyond D1):

    F_d(w) = (F_m(w) - (m_M + m_L G) a_L(w)) conj(G) / (|G|^2 + eps^2)

regularised near w_z, where the motor torque carries no information about F_d (|G| -> 0).
DC (w = 0): G = 1, the rigid formula with friction. An air cut identifies only m_M + m_L and
m_M m_L / k; :func:`fit_two_mass` therefore uses runs with known process force (seed 001's
"machining tests on the simulated drives").

From the air cut alone, :func:`identify_frf` estimates the closed-loop frequency response of the
chirp segment with the setpoint as instrument and selects rigid or two-mass; it is the
identification of the chain's transfer stage (effects/transfer.py, two-mass mode). The split
m_M / m_tot it returns rests on the pre-sliding friction nuisances (a frictionless load-side FRF
carries none of it): weakly determined, see :func:`fit_frf` and docs/drive.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.ndimage import maximum_filter1d, minimum_filter1d
from scipy.optimize import least_squares
from scipy.signal import butter, sosfiltfilt

from spindlewatch.drive.feed_model import backward_velocity, drive_forces_from_ref, motor_force
from spindlewatch.drive.rdft import RDFTBank
from spindlewatch.drive.signals import true_runs
from spindlewatch.machine import MachineDescription
from spindlewatch.traces.trace import Trace

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class TwoMassParams:
    """motor_mass_kg m_M, load_mass_kg m_L [kg]; antiresonance_hz w_z / 2 pi [Hz]; tau_s = d/k [s];
    load_damping_ns_m : b_L, small-signal damping of speed ripple on the load [N s/m] (sliding
    friction is dissipative for ripples: LuGre gives ~ F_c / v at low speed), entering as
    m_L -> m_L + b_L / (j w); motor_damping_ns_m : b_M, the same on the motor side (bearing
    friction), m_M -> m_M + b_M / (j w) in G and H_a; eps : regularisation of 1/G [-]
    (0.1: at most 10x amplification)."""

    motor_mass_kg: float
    load_mass_kg: float
    antiresonance_hz: float
    tau_s: float = 0.0
    load_damping_ns_m: float = 0.0
    motor_damping_ns_m: float = 0.0
    eps: float = 0.1

    def g(self, w: FloatArray) -> ComplexArray:
        """G(w) of the module docstring."""
        wz = 2.0 * np.pi * self.antiresonance_hz
        wsafe = np.where(w == 0.0, 1.0, w)
        mot = 1.0 + np.where(w == 0.0, 0.0, self.motor_damping_ns_m
                             / (1j * wsafe * self.motor_mass_kg))
        return np.asarray(1.0 - w * w * mot / (wz * wz * (1.0 + 1j * w * self.tau_s)),
                          np.complex128)

    def h_a(self, w: FloatArray) -> ComplexArray:
        """m_M + (m_L + b_L / (j w)) G(w) [kg]: load acceleration -> motor force (w != 0)."""
        wsafe = np.where(w == 0.0, 1.0, w)
        load = self.load_mass_kg + np.where(w == 0.0, 0.0, self.load_damping_ns_m / (1j * wsafe))
        mot = self.motor_mass_kg + np.where(w == 0.0, 0.0, self.motor_damping_ns_m / (1j * wsafe))
        return np.asarray(mot + load * self.g(w), np.complex128)


def harmonic_components(f_motor: FloatArray, v_b: FloatArray, bank: RDFTBank
                        ) -> tuple[ComplexArray, ComplexArray]:
    """Analytic harmonic components (n, H) of the motor force [N] and the load acceleration
    [m/s^2] (Re of each = the D0 / D1 unit outputs; backward-difference correction as in
    :func:`spindlewatch.drive.dolen.rdft_force_and_acceleration`)."""
    RF, _, _ = bank.phasors(f_motor)
    Rv, _, _ = bank.phasors(v_b)
    T = 1.0 / bank.fs
    w = bank.omegas
    k = np.where(w == 0.0, 1.0, 2.0) / bank.window
    half = 0.5 * w * T
    sinc = np.where(half == 0.0, 1.0, np.sin(half) / np.where(half == 0.0, 1.0, half))
    corr = np.exp(1j * half) / sinc
    return RF * k[None, :], (1j * w * k * corr)[None, :] * Rv


def dynamic_drive_force(cF: ComplexArray, ca: ComplexArray, w: FloatArray, p: TwoMassParams
                        ) -> FloatArray:
    """Sum over the harmonics w != 0 of Re[(F_m - H_a a_L) conj(G) / (|G|^2 + eps^2)] [N]."""
    G = p.g(w)
    inv = np.conj(G) / (np.abs(G) ** 2 + p.eps ** 2)
    term = (cF - p.h_a(w)[None, :] * ca) * inv[None, :]
    return np.asarray(np.sum(np.real(term[:, w != 0.0]), axis=1), np.float64)


def fit_two_mass(traces: Sequence[Trace], machine: MachineDescription, axis: str,
                 banks: Sequence[Sequence[tuple[int, int, RDFTBank]]], total_mass_kg: float
                 ) -> TwoMassParams:
    """Least-squares fit of :class:`TwoMassParams` on harmonic phasors of known-force runs.

    banks : per trace the (start, stop, bank) segments to analyse (steady spindle speed);
    total_mass_kg : rigid-body mass m_M + m_L (start value, e.g. ``fit_feed_params``).
    Phasors are taken every half window inside each segment once its window is full, where the
    whole window moves at one constant setpoint speed (the phasor relation holds in the periodic
    steady state only: no acceleration ramps, no standstill with static friction).
    """
    rows_f, rows_a, rows_d, rows_w = [], [], [], []
    for tr, segs in zip(traces, banks, strict=True):
        fm = motor_force(tr, axis, machine)
        vb = backward_velocity(tr.axes[axis].pos_mm, tr.fs)
        fd = drive_forces_from_ref(tr, machine)[axis]
        vs = backward_velocity(tr.axes[axis].pos_set_mm, tr.fs)
        for s0, s1, bank in segs:
            if s1 - s0 < 2 * bank.window:
                continue
            cF, ca = harmonic_components(fm[s0:s1], vb[s0:s1], bank)
            cD, _ = harmonic_components(fd[s0:s1], vb[s0:s1], bank)
            N = bank.window
            seg_v = vs[s0:s1]
            # trailing-window extremes of the setpoint speed: steady where max - min ~ 0
            hi = maximum_filter1d(seg_v, N, origin=(N - 1) // 2)
            lo = minimum_filter1d(seg_v, N, origin=(N - 1) // 2)
            steady = (hi - lo < 1e-6) & (np.abs(seg_v) > 1e-5)
            pick = np.arange(N, s1 - s0, max(1, N // 2))
            pick = pick[steady[pick]]
            if pick.size == 0:
                continue
            nz = bank.omegas != 0.0
            rows_f.append(cF[pick][:, nz].ravel())
            rows_a.append(ca[pick][:, nz].ravel())
            rows_d.append(cD[pick][:, nz].ravel())
            rows_w.append(np.tile(bank.omegas[nz], pick.size))
    if not rows_f:
        raise ValueError(f"axis {axis}: no steady segment of two windows for the two-mass fit")
    F, A, D, W = (np.concatenate(r) for r in (rows_f, rows_a, rows_d, rows_w))
    scale = float(np.sqrt(np.mean(np.abs(F) ** 2))) or 1.0

    def resid(x: FloatArray) -> FloatArray:
        p = TwoMassParams(x[0], x[1], x[2], x[3], x[4], x[5])
        r = (F - p.h_a(W) * A - p.g(W) * D) / scale
        return np.concatenate([r.real, r.imag])

    best = None
    for fz in (50.0, 100.0, 200.0, 400.0, 800.0):
        x0 = np.array([0.5 * total_mass_kg, 0.5 * total_mass_kg, fz, 1e-4, 1e3, 1e3])
        sol = least_squares(resid, x0, bounds=([1.0, 1.0, 5.0, 0.0, 0.0, 0.0],
                                                [1e5, 1e5, 1e4, 1e-2, 1e7, 1e7]), x_scale="jac")
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    x = best.x
    return TwoMassParams(*(float(v) for v in x[:6]))


def two_mass_from_air_cut(motor_force_n: FloatArray, pos_mm: FloatArray, moving: BoolArray,
                          fs: float, setpoint_share: float, lowpass_hz: float = 150.0
                          ) -> TwoMassParams:
    """Two-mass parameters from an AIR CUT alone (no known process force), for the harmonic
    inverse: F_m = H_a a_L with H_a(w) = m_M + m_L G(w) = m_tot - (m_M m_L / k) w^2, i.e. in time

        F_m = m_tot a_L + c_2 d^2 a_L / dt^2,   c_2 = m_M m_L / k = m_L / w_z^2

    fitted by least squares on ``moving`` samples after a zero-phase 4th-order Butterworth at
    ``lowpass_hz`` (central differences of the filtered load position [mm]). The air cut cannot
    split m_tot (module doc); the split comes from the chain's transfer stage, beta = m_M / m_tot
    (``TransferParams.setpoint_share``, the motor share held by the speed loop). motor_force_n :
    k_F times the motor torque minus friction, ripple and gravity [N]; fs [Hz].
    Measured (dmc850v X, 2.5 kHz): m_tot within 2 %, f_z 113 Hz against the plant's 92 Hz -- the
    fourth derivative of a 0.1 um-quantised position is the weak point (docs/drive.md)."""
    sos = butter(4, lowpass_hz, fs=fs, output="sos")
    x = sosfiltfilt(sos, np.asarray(pos_mm, np.float64) * 1e-3)
    f = sosfiltfilt(sos, np.asarray(motor_force_n, np.float64))
    a = np.gradient(np.gradient(x, 1.0 / fs), 1.0 / fs)
    a2 = np.gradient(np.gradient(a, 1.0 / fs), 1.0 / fs)
    sgn = np.sign(np.gradient(x))
    A = np.column_stack([a, a2, sgn])[moving]
    m_tot, c2, _ = np.linalg.lstsq(A, f[moving], rcond=None)[0]
    if not (m_tot > 0 and c2 > 0 and 0.0 < setpoint_share < 1.0):
        raise ValueError(f"air cut gives no two-mass model (m_tot {m_tot:.3g} kg, c2 {c2:.3g} "
                         f"kg s^2, beta {setpoint_share:.3g}): record a chirp up to above the "
                         "transmission resonance at >= 1 kHz")
    m_m, m_l = setpoint_share * m_tot, (1.0 - setpoint_share) * m_tot
    return TwoMassParams(float(m_m), float(m_l), float(np.sqrt(m_l / c2) / (2.0 * np.pi)))


# --------------------------------------------------------------------------------------------
# Mechanical frequency response from the air cut's chirp, estimated in CLOSED LOOP
# --------------------------------------------------------------------------------------------

FRF_MIN_HZ = 10.0
"""Lowest frequency the FRF fit considers [Hz] (below it the chirp moves the axis by tens of
um and sliding friction, not the mechanics, dominates the torque)."""
FRF_BAND_LOW_SHARE = 0.3
"""The fit band starts at this share of the highest coherently excited frequency f_hi [-]."""
FRF_BAND_HIGH_SHARE = 0.95
FRF_MIN_COHERENCE = 0.1
"""Bins below this coherence are left out of the fit [-] (a chirp dwells ~1 s per octave, so a
Welch estimate averages few segments per bin: coherence is a weight, not a band detector)."""
FRF_MIN_EXCITATION = 1e-2
FRF_COHERENCE_CAP = 0.5
"""Coherence above this counts as this in the fit weight coh / (1 - coh) [-]."""
"""The excited band: instrument PSD >= this share of its maximum above FRF_MIN_HZ [-]."""
TWO_MASS_COST_RATIO = 0.2
"""The two-mass model is selected only where its weighted misfit is at most this share of the
rigid model's [-]."""
TWO_MASS_RESONANCE_SHARE = 0.9
"""... and its resonance f_0 lies inside the fit band, below this share of f_hi [-]: a resonance
the chirp did not pass through is an extrapolation (the stiff axis must come out rigid)."""


@dataclass(frozen=True)
class FrfFit:
    """Outcome of :func:`identify_frf` in the units of the given force and acceleration.

    model : "rigid" or "two-mass" (the selected one); total_mass : m_tot (given, from the rigid
    inertia fit) [force per acceleration]; motor_share : beta = m_M / m_tot [-] (0 when rigid);
    antiresonance_hz : f_z = sqrt(k / m_M) / 2 pi [Hz] (0 when rigid); resonance_hz :
    f_0 = sqrt(k (1/m_M + 1/m_L)) / 2 pi of the two-mass fit [Hz]; zeta_z : d / (2 sqrt(k m_M))
    [-]; tau_s : d / k [s]; band_hz : the fitted band [Hz]; cost_rigid, cost_two_mass : mean
    coherence-weighted squared relative misfit per frequency bin of each model [-];
    reason : why the model was selected, in words."""

    model: str
    total_mass: float
    motor_share: float
    antiresonance_hz: float
    resonance_hz: float
    zeta_z: float
    tau_s: float
    band_hz: tuple[float, float]
    cost_rigid: float
    cost_two_mass: float
    reason: str


def excitation_window(pos_set_mm: FloatArray, fs: float, min_hz: float = FRF_MIN_HZ
                      ) -> slice | None:
    """The longest run of samples where the SETPOINT carries content above ``min_hz`` [Hz]
    (a chirp/PRBS test signal; jerk-limited moves carry next to none): zero-phase 4th-order
    Butterworth high-pass of the setpoint's second difference, its 0.25 s moving RMS above 5 %
    of its maximum, widened by 0.25 s each side. None when no such run of >= 2 s exists."""
    x = np.asarray(pos_set_mm, np.float64)
    if x.size < int(4 * fs) or min_hz >= 0.45 * fs:
        return None
    a = np.zeros_like(x)
    a[1:-1] = x[2:] - 2.0 * x[1:-1] + x[:-2]
    hp = sosfiltfilt(butter(4, min_hz, btype="high", fs=fs, output="sos"), a)
    from scipy.ndimage import uniform_filter1d

    ms = uniform_filter1d(hp * hp, max(int(0.25 * fs), 1))
    on = ms > 0.0025 * float(np.max(ms)) if np.max(ms) > 0 else np.zeros(x.size, bool)
    if not on.any():
        return None
    starts, stops = true_runs(on)
    k = int(np.argmax(stops - starts))
    pad = int(0.25 * fs)
    i0, i1 = max(int(starts[k]) - pad, 0), min(int(stops[k]) + pad, x.size)
    if i1 - i0 < int(2.0 * fs):
        return None
    return slice(i0, i1)


def closed_loop_frf(instrument: FloatArray, force: FloatArray, accel: FloatArray, fs: float,
                    nperseg: int) -> tuple[FloatArray, ComplexArray, FloatArray, FloatArray]:
    """(f [Hz], H = S_ra / S_rF [accel per force], coherence [-], S_rr) of the plant from the
    motor force to the load acceleration, with the setpoint-derived ``instrument`` r:

        H(w) = S_{r,a}(w) / S_{r,F}(w)       (Welch cross-spectra, Hann, 50 % overlap)

    In the closed loop the force responds to the measurement noise and to every disturbance
    through the controller, so the plain S_{F,a}/S_{F,F} is biased towards the inverse
    controller; the setpoint is uncorrelated with those and both cross-spectra carry the same
    loop sensitivity, which cancels (instrumental-variable / "indirect" closed-loop estimate,
    Ljung 1999, System Identification, sec. 13.5). coherence : min of |S_rF|^2/(S_rr S_FF) and
    |S_ra|^2/(S_rr S_aa)."""
    from scipy.signal import csd, welch

    f, s_ra = csd(instrument, accel, fs=fs, nperseg=nperseg)
    _, s_rf = csd(instrument, force, fs=fs, nperseg=nperseg)
    _, s_rr = welch(instrument, fs=fs, nperseg=nperseg)
    _, s_ff = welch(force, fs=fs, nperseg=nperseg)
    _, s_aa = welch(accel, fs=fs, nperseg=nperseg)
    tiny = 1e-300
    h = s_ra / np.where(np.abs(s_rf) > tiny, s_rf, tiny)
    coh = np.minimum(np.abs(s_rf) ** 2 / np.maximum(s_rr * s_ff, tiny),
                     np.abs(s_ra) ** 2 / np.maximum(s_rr * s_aa, tiny))
    return (np.asarray(f, np.float64), np.asarray(h, np.complex128),
            np.asarray(coh, np.float64), np.asarray(s_rr, np.float64))


def two_mass_accel_per_force(s: ComplexArray, m_tot: float, beta: float, k: float, d: float,
                             k_l: float, b_l: float, k_m: float = 0.0, b_m: float = 0.0
                             ) -> ComplexArray:
    """a_L / F_m of the two-mass axis with linear friction to ground on both sides, k_L + b_L s
    on the load and k_M + b_M s on the motor [accel/force]:

        F_m = Z_M x_M + K (x_M - x_L),  K (x_M - x_L) = Z_L x_L,
        K = k + d s,  Z_L = m_L s^2 + b_L s + k_L,  Z_M = m_M s^2 + b_M s + k_M
        =>  a_L / F_m = s^2 K / (Z_M (K + Z_L) + Z_L K)

    (the pre-sliding bristles of the guideway and of the motor/screw bearings at the chirp's
    um / sub-mrad amplitudes act as springs and dampers, Canudas de Wit et al. 1995: nuisances
    of the fit, absent in sliding motion). All of them zero gives the plain two-mass form
    (ds + k)/(m_M m_L s^2 + m_tot (ds + k))."""
    m_m, m_l = beta * m_tot, (1.0 - beta) * m_tot
    kk = k + d * s
    zl = m_l * s * s + b_l * s + k_l
    zm = m_m * s * s + b_m * s + k_m
    return np.asarray(s * s * kk / (zm * (kk + zl) + zl * kk), np.complex128)


def rigid_accel_per_force(s: ComplexArray, m_tot: float, k_l: float, b_l: float
                          ) -> ComplexArray:
    """a_L / F_m of the rigid axis with the same load-side friction: s^2 / (m s^2 + b s + k)."""
    return np.asarray(s * s / (m_tot * s * s + b_l * s + k_l), np.complex128)


def fit_frf(f: FloatArray, h: ComplexArray, coh: FloatArray, total_mass: float,
            band_hz: tuple[float, float], motor_share: float | None = None) -> FrfFit:
    """Fit the rigid and the two-mass model (:func:`two_mass_accel_per_force`) to the measured
    FRF on ``band_hz`` (bins with coherence >= FRF_MIN_COHERENCE) and select one.
    ``motor_share``: beta = m_M / m_tot known (e.g. rotor and screw inertia from data sheets)
    and held; else fitted (weakly determined, module doc).

    Misfit: relative complex error |H - H_model| / |H_model| weighted by the coherence's
    signal-to-noise ratio coh / (1 - coh) (the variance of a Welch FRF estimate scales as
    (1 - coh) / coh, Bendat & Piersol 2010, eq. 9.90), mean over the bins. The total mass is
    held at ``total_mass`` (the rigid-body inertia from the moves, better determined than any
    FRF level). Two-mass parameters beta, k, d and the friction nuisances k_L, b_L, k_M, b_M
    (>= 0 but k_L) by bounded least squares from a grid of starts (f_z 0.2 ... 6 f_hi, beta
    0.2/0.5/0.8). Coherence capped at FRF_COHERENCE_CAP in the weight (a few near-1 bins
    would otherwise decide the fit). Selection: the
    two-mass model where its misfit is <= TWO_MASS_COST_RATIO of the rigid one AND its resonance
    f_0 lies inside the band below TWO_MASS_RESONANCE_SHARE f_hi; rigid otherwise."""
    sel = (f >= band_hz[0]) & (f <= band_hz[1]) & (coh >= FRF_MIN_COHERENCE) & np.isfinite(h)
    n = int(sel.sum())
    nan = float("nan")
    if n < 8:
        return FrfFit("rigid", total_mass, 0.0, 0.0, nan, nan, 0.0, band_hz, nan, nan,
                      f"only {n} coherent FRF bins in {band_hz[0]:.0f}-{band_hz[1]:.0f} Hz "
                      "(need 8): no compliance test, rigid")
    fb, hb = f[sel], h[sel]
    c = np.clip(coh[sel], 0.0, FRF_COHERENCE_CAP)
    w = np.sqrt(c / (1.0 - c))
    s = np.asarray(2j * np.pi * fb, np.complex128)
    m = total_mass
    wref = 2.0 * np.pi * band_hz[1]

    def resid(hm: ComplexArray) -> FloatArray:
        r = (hb - hm) / np.abs(hm) * w
        return np.concatenate([r.real, r.imag])

    # friction nuisance scaled to the mass: k_L = m (2 pi f_hi)^2 q_k, b_L = m 2 pi f_hi q_b
    def r_rigid(x: FloatArray) -> FloatArray:
        return resid(rigid_accel_per_force(s, m, m * wref ** 2 * x[0], m * wref * x[1]))

    sr = least_squares(r_rigid, np.array([0.01, 0.1]), bounds=([-1.0, 0.0], [10.0, 10.0]),
                       x_scale="jac")
    cost_r = float(2.0 * sr.cost / n)

    def r_two(x: FloatArray) -> FloatArray:
        b = x[0] if motor_share is None else motor_share
        y = x if motor_share is None else np.concatenate([[b], x])
        k = float(np.exp(y[1])) * m * wref ** 2
        return resid(two_mass_accel_per_force(s, m, b, k, y[2] * k / wref,
                                              m * wref ** 2 * y[3], m * wref * y[4],
                                              m * wref ** 2 * y[5], m * wref * y[6]))

    lo = np.array([0.02, np.log(1e-3), 0.0, -1.0, 0.0, 0.0, 0.0])
    hi = np.array([0.98, np.log(1e4), 10.0, 10.0, 10.0, 10.0, 10.0])
    free = slice(0, 7) if motor_share is None else slice(1, 7)
    best = None
    for fz_share in (0.2, 0.4, 0.75, 1.5, 3.0, 6.0):
        for beta in ((0.2, 0.5, 0.8) if motor_share is None else (motor_share,)):
            k0 = beta * (fz_share * 2.0 * np.pi * band_hz[1]) ** 2 / wref ** 2
            x0 = np.array([beta, np.log(k0), 0.01, 0.01, 0.1, 0.0, 0.0])
            sol = least_squares(r_two, x0[free], bounds=(lo[free], hi[free]), x_scale="jac")
            if best is None or sol.cost < best.cost:
                best = sol
    assert best is not None
    bx = best.x if motor_share is None else np.concatenate([[motor_share], best.x])
    beta, k = float(bx[0]), float(np.exp(bx[1])) * m * wref ** 2
    d = float(bx[2]) * k / wref
    m_m, m_l = beta * m, (1.0 - beta) * m
    fz = float(np.sqrt(k / m_m) / (2.0 * np.pi))
    f0 = float(np.sqrt(k * (1.0 / m_m + 1.0 / m_l)) / (2.0 * np.pi))
    zeta = float(d / (2.0 * np.sqrt(k * m_m)))
    cost_2 = float(2.0 * best.cost / n)
    f_hi = band_hz[1] / FRF_BAND_HIGH_SHARE
    band_txt = f"{band_hz[0]:.0f}-{band_hz[1]:.0f} Hz"
    if cost_2 > TWO_MASS_COST_RATIO * cost_r:
        why = (f"two-mass misfit {cost_2:.3g} not below {TWO_MASS_COST_RATIO:g} x the rigid "
               f"{cost_r:.3g} on {band_txt}: rigid")
    elif not band_hz[0] <= f0 <= TWO_MASS_RESONANCE_SHARE * f_hi:
        why = (f"two-mass resonance {f0:.0f} Hz outside the excited band {band_txt} (f_hi "
               f"{f_hi:.0f} Hz): rigid (record a chirp beyond the resonance to resolve it)")
    else:
        return FrfFit("two-mass", m, beta, fz, f0, zeta, d / k, band_hz, cost_r, cost_2,
                      f"two-mass misfit {cost_2:.3g} against rigid {cost_r:.3g} on {band_txt}, "
                      f"resonance {f0:.0f} Hz inside it")
    return FrfFit("rigid", m, 0.0, 0.0, f0, zeta, 0.0, band_hz, cost_r, cost_2, why)


def identify_frf(pos_set_mm: FloatArray, pos_mm: FloatArray, force: FloatArray, fs: float,
                 total_mass: float, motor_share: float | None = None) -> FrfFit | None:
    """Closed-loop FRF of the axis from its chirp segment (:func:`excitation_window`) and the
    rigid / two-mass selection (:func:`fit_frf`); None when the trace has no test signal.

    pos_set_mm, pos_mm : setpoint and actual load position [mm]; motor_share : m_M / m_tot if
    known (held in the fit), else None (fitted); force : motor force or torque
    (raw, friction included: the fit carries it as the nuisances); total_mass : the
    rigid inertia in the same force units per mm/s^2. Accelerations: central second
    differences, the load's divided by their gain (sin(wT/2) / (wT/2))^2 (the instrument's own
    filter cancels in the ratio). Welch segments of 2^ceil(log2(fs / 5 Hz)) samples (at most
    an eighth of the window): ~5 Hz resolution. The fit band runs from
    max(FRF_MIN_HZ, 0.3 f_hi) to 0.95 f_hi, f_hi the top of the contiguous excited band
    (instrument PSD >= FRF_MIN_EXCITATION of its maximum above FRF_MIN_HZ)."""
    win = excitation_window(pos_set_mm, fs)
    if win is None:
        return None
    xs = np.asarray(pos_set_mm, np.float64)[win]
    xl = np.asarray(pos_mm, np.float64)[win]
    fr = np.asarray(force, np.float64)[win]

    def acc2(x: FloatArray) -> FloatArray:
        a = np.zeros_like(x)
        a[1:-1] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) * fs * fs
        return a

    n = xs.size
    nper = int(2 ** np.ceil(np.log2(fs / 5.0)))
    while nper > 64 and nper > n // 8:
        nper //= 2
    f, h, coh, srr = closed_loop_frf(acc2(xs), fr, acc2(xl), fs, nper)
    half = np.pi * f / fs
    sinc2 = np.where(half > 0, (np.sin(half) / np.where(half > 0, half, 1.0)) ** 2, 1.0)
    h = h / sinc2
    above = f >= FRF_MIN_HZ
    if not above.any():
        return None
    exc = above & (srr >= FRF_MIN_EXCITATION * float(np.max(srr[above])))
    idx = np.flatnonzero(above)
    top = None
    for i in idx:  # the contiguous excited run from FRF_MIN_HZ up (a 1-bin dip tolerated)
        if exc[i] or (i + 1 < f.size and exc[i + 1]):
            top = i
        else:
            break
    if top is None:
        return None
    f_hi = float(f[top])
    band = (max(FRF_MIN_HZ, FRF_BAND_LOW_SHARE * f_hi), FRF_BAND_HIGH_SHARE * f_hi)
    return fit_frf(f, h, coh, total_mass, band, motor_share)
