"""Transfer behaviour between tool and motor: the regularised inverse of the closed-loop response.

A process force F at the table reaches the motor torque through the closed control cascade: the
position/speed loops react to the deflection it causes, so the torque shows F low-pass filtered by
the disturbance response T_d(s) of the loop (seed 000 §2.1, module "transfer behaviour").
After the setpoint-driven inertia torque tau_a,set (inertia.py) the residual is
r = F/k_F * T_d + J (a - a_model), because the setpoint model cannot see the motion F causes.

Newton's law on the rigid axis, tau = J a + tau_f + F/k_F, inverts T_d without knowing the
controller: with the MEASURED load-side acceleration a_act the correction is

    tau_t = LP_fc( H(z) a_act  -  (1 - beta) tau_a,set )            [N*m]

Two-mass reasoning (motor J_m, load m_L, screw spring k; load-side position measured):
tau = J_m a_motor + m_L a_load + F exactly, the motor held close to the setpoint by the stiff
speed loop, the load vibrating against the spring. So beta tau_a,set stands for the motor-side
inertia (setpoint model) and H(z) a_act = sum_k h_k a_act[n-k] (k = 0..3) for the load side,
both identified jointly by least squares on the air cut — the chirp/PRBS part, where load and
motor motion differ, separates them (dmc850v simulator X: beta = 0.60 against the plant's
J_m/(J_m + m_L) = 0.52). Subtracting tau_t replaces the load-side share of the setpoint inertia
by the measured one below fc.
LP_fc: 2nd-order Butterworth (the regularisation). fc is the highest of {0.125, 0.06, 0.03} fs
(>= 6 Hz) at which the correction adds no more noise at standstill than the torque signal itself
carries (differentiating the position twice amplifies its noise by (2 fs)^2); never above
0.125 fs, where the second difference of sampled positions stops being an acceleration (gain
(sin(pi f/fs)/(pi f/fs))^2 < 0.95, and content above Nyquist aliases into it). Measured on the
simulator (dmc850v, tuning seed): fc = 0.4 fs made the raw deviation 17 % worse, 0.125 fs not.

What 250 Hz can identify (honest limits): the rigid inertia and the loop lag, yes; a transmission
resonance only below about fs/2.5 = 100 Hz and only as far as the load-side position shows it;
content above Nyquist (tooth passing of fast cutters) is aliased in the torque samples and cannot be
recovered by any inverse. The controller cascade is not modelled from its parameters: with the
motion measured, Newton's law needs neither the gains nor order-reduced models of the loops.

Time-aligned mode (``lookahead_samples = 2``). The causal second difference refers to t - T
(58 deg at 400 Hz at 2.5 kHz) and the Butterworth adds its own lag, so a disturbance-driven
motion is compensated late. With a LOOKAHEAD of l = 2 samples the acceleration at t_n itself is

    a_al[n] = fs^2 sum_{k=-2}^{6} g_k x[n-k]                                    [mm/s^2]

g (``aligned_accel_taps``) by least squares on the response -(w T)^2 over 0 <= f <= 0.168 fs
plus a noise penalty 0.03 |g|^2 (the position quantisation is white; its noise gain is |g|),
with sum g = 0, sum k g = 0, sum k^2 g = 2 exact (zero-phase second derivative at DC).
At 2.5 kHz: gain 1.00/1.03/1.00/0.90 and phase +2/+6/+2/-4 deg at 40/160/320/400 Hz against the
ideal -w^2, noise gain 0.56 (the plain second difference 2.45). Then

    tau_t = J_al a_al - (1 - beta) tau_a,set                                    [N*m]

J_al [N*m per mm/s^2] and beta by least squares on the air cut, the split kept by the same 5 %
rule. The mode is chosen by identification only where it explains the air cut's moving samples
>= 5 % better than the causal mode; it needs the next 2 samples (the chunking contract's
LOOKAHEAD_SAMPLES in drive/estimate.py); beyond a trace's end the position is continued by the
quadratic through its last three samples, so the last 2 samples get the causal acceleration.

Two-mass mode (``antiresonance_hz > 0``, with the time-aligned acceleration). A compliant screw
(motor side m_M, load m_L, spring k + d s; load position measured) obeys
F_m = m_M a_M + F_s and m_L a_L = F_s - F, so with x_M eliminated

    F_s = G^-1 (F_m - m_M a_L),   G^-1(s) = w_z^2 (1 + s tau) / (s^2 + 2 zeta_r w_z s + w_z^2),
    F   = F_s - m_L a_L,          w_z = sqrt(k / m_M), tau = d / k                     (*)

(drive/two_mass.py module doc, in time instead of per harmonic). In chain units: u = r +
tau_a,set is the motor torque net of friction, ripple and gravity (r the running residual),
J_M = beta_2 J_al, J_L = (1 - beta_2) J_al, and

    tau_p = G^-1 (u - J_M a_al) - J_L a_al,   tau_t = r - tau_p                      [N*m]

a_al here is the aligned FIR with two more constraints: exact (-w_z^2, no phase) at f_z
(``aligned_accel_taps(exact_at=f_z / fs)``; same taps, lookahead and memory, noise gain 0.57
against 0.56). Near f_z the inverse magnifies an acceleration error eps to ~(G^-1 m_M + m_L)
eps w^2 x_L / F ~ 15 eps of force at 80 Hz on the example plant (F_s ~ 4 F, G^-1 ~ 4): the
plain FIR's +4 deg / +1.1 % at 80-100 Hz cost the TRUE-parameter inverse 0.77 of an 80 Hz
process force on the linear cascade (exact acceleration: 0.99; pinned FIR 6.2 % error against
19.5 %, tests/drive/test_two_mass_frf.py); it was the second reason why an f_z below the
plant's did better (docs/drive.md). Above f_z the pinned FIR is 0.4 % / -0.8 deg off at 160 Hz
and 7 % / -8 deg at 320 Hz, where G^-1 is small and only m_L a_L counts. Pinned only where
f_z <= ALIGNED_BAND fs (420 Hz at 2.5 kHz; noise gain <= 0.58 up to 0.12 fs, 0.68 at 0.168 fs,
2.8 at 0.37 fs): above the design band the plain FIR (the stiff plant's f_z 921 Hz pinned
turned its TRUE-parameter row from 14.0 % to 65 %, all quantisation noise).

G^-1 is the motor mass resonating on the spring against the held load: causal, discretised by
Tustin prewarped at w_z (exact antiresonance frequency, no delay), started in the steady state
of its first input. Damping (``inverse_damping``): the identification sets zeta_r =
max(zeta_fit, ZETA_REG = 0.1), i.e. at most 1 / (2 zeta_r) = 5x amplification at w_z, where
the motor torque carries no information about the load force: f_z is known only to -27 ...
+16 % across air cuts with the split fitted (67-107 Hz, plant 92.1 Hz) and +5 % with it held
at the data-sheet inertia, and the fitted zeta (0.045-0.067, plant 0.035) would put a sharp
peak at a possibly wrong frequency (measured: zeta_fit instead of 0.1 gave 20.5 % instead of
20.0 % on air cut 202, 30.0 % against 30.1 % with the split held, docs/drive.md). Parameters
with a smaller zeta_z (known plant damping) are used as given down to ZETA_MIN = 0.02, which
only bounds the memory (ln(1e12) / (zeta_r w_z) <= 44 s at MIN_ANTIRESONANCE_HZ, inside
estimate.WARMUP_S). The price of the regularisation: a damping above the plant's biases the
inverse over +-zeta_r f_z around w_z, where the load-side spring force is several times the
process force (F_s ~ F / (1 - (f / f_z)^2) with the motor held: 4x at 80 Hz on the example
plant), so its gain loss and phase lag there are magnified: with the TRUE split and f_z,
zeta_r 0.1 instead of the plant's 0.035 gave 0.48 instead of 0.75 of the 80 Hz tooth harmonic
(floor 1: 0.76); and it is why an f_z below the plant's (a larger split on the valley of
equal f_0) did better: that raises |G^-1| below f_z again (docs/drive.md, "Why an f_z below
the plant's helps"). Where the tooth frequency lies above w_z the speed
loop holds the motor and only m_L a_L belongs to the load: (*) subtracts just that, where the
rigid inverse subtracted the whole mass (the over-correction at 120-160 Hz, docs/drive.md).
Identified only where the closed-loop FRF of the air cut's chirp selects the two-mass model
(``two_mass.identify_frf``: resonance inside the excited band, misfit <= 0.2 x the rigid
one), and only on top of the time-aligned mode (the phase of the load acceleration matters as
much as its size there). Measured (2.5 kHz, examples/dmc850v, identification seed 202): X f_z
90.4 Hz against the plant's 92.1 Hz, beta_2 0.57 against 0.50; Y 78.5 Hz against 90.6 Hz,
0.56 against 0.38 (the split rests on the pre-sliding friction nuisances, two_mass.fit_frf);
the 100x stiffer plant: rigid on every axis. At 250 Hz (chirp to 100 Hz) both example machines
come out rigid on every axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import ClassVar

import numpy as np
import numpy.typing as npt
from scipy.signal import bilinear, butter, filtfilt, lfilter, lfilter_zi

from spindlewatch.drive.effects.base import (
    ChainContext,
    FitContext,
    Fitted,
    FloatArray,
    lstsq,
    rms,
)
from spindlewatch.drive.signals import AxisSignals

N_TAPS = 4
LOOKAHEAD = 2
"""Future samples the time-aligned mode reads [-] (estimate.LOOKAHEAD_SAMPLES bounds it)."""
ALIGNED_PAST = 6
ALIGNED_BAND = 0.168
ALIGNED_NOISE_WEIGHT = 0.03
ZETA_MIN = 0.02
"""Least damping of the two-mass inverse G^-1 [-]: bounds its memory ln(1e12) / (zeta w_z)
(44 s at MIN_ANTIRESONANCE_HZ); not a regularisation (module doc)."""
ZETA_REG = 0.1
"""Least damping the identification gives G^-1 [-]: the regularisation against the weakly
determined f_z (module doc)."""
MIN_ANTIRESONANCE_HZ = 5.0
"""Lowest admissible antiresonance [Hz] (bounds the memory of G^-1)."""


@lru_cache(maxsize=8)
def aligned_accel_taps(lookahead: int = LOOKAHEAD, past: int = ALIGNED_PAST,
                       band: float = ALIGNED_BAND,
                       noise_weight: float = ALIGNED_NOISE_WEIGHT,
                       exact_at: float = 0.0) -> tuple[float, ...]:
    """g_k, k = -lookahead..past, of a[n] = fs^2 sum g_k x[n-k] (module doc) [-].

    Minimises mean over w in [0, 2 pi band] of |sum g_k e^{-j w k} + w^2|^2 + noise_weight |g|^2
    subject to sum g = 0, sum k g = 0, sum k^2 g = 2 (KKT system; w = 2 pi f / fs); with
    ``exact_at`` = f / fs > 0 also sum g_k e^{-j w_e k} = -w_e^2 there (the two-mass mode pins
    it at its antiresonance, module doc)."""
    ks = np.arange(-lookahead, past + 1, dtype=np.float64)
    w = np.linspace(0.0, 2.0 * math.pi * band, 400)
    e = np.exp(-1j * np.outer(w, ks))
    m = np.vstack([e.real, e.imag])
    y = np.concatenate([-(w ** 2), np.zeros_like(w)])
    q = m.T @ m / w.size + noise_weight * np.eye(ks.size)
    rows = [np.ones_like(ks), ks, ks ** 2]
    rhs = [0.0, 0.0, 2.0]
    if exact_at > 0.0:
        we = 2.0 * math.pi * exact_at
        rows += [np.cos(we * ks), np.sin(we * ks)]
        rhs += [-we * we, 0.0]
    c = np.vstack(rows)
    kkt = np.block([[q, c.T], [c, np.zeros((c.shape[0], c.shape[0]))]])
    sol = np.linalg.solve(kkt, np.concatenate([m.T @ y / w.size, rhs]))
    return tuple(float(v) for v in sol[: ks.size])


def _extrapolate(x: FloatArray, k: int) -> FloatArray:
    """x beyond its last sample by the quadratic through the last three (Newton backward:
    x[N-1+j] = x + j dx + j (j+1)/2 d2x), j = 1..k [unit of x]."""
    j = np.arange(1, k + 1, dtype=np.float64)
    if x.size < 3:
        return np.full(k, x[-1])
    d1 = x[-1] - x[-2]
    d2 = x[-1] - 2.0 * x[-2] + x[-3]
    return np.asarray(x[-1] + j * d1 + 0.5 * j * (j + 1.0) * d2, dtype=np.float64)


def aligned_accel(x: FloatArray, fs: float, lookahead: int = LOOKAHEAD,
                  exact_at_hz: float = 0.0) -> FloatArray:
    """a_al [unit of x per s^2] at each sample's own instant (module doc). Beyond the ends x is
    continued by the quadratic through its first / last three samples: the FIR is exact for
    quadratics, so the last ``lookahead`` samples get the plain second difference of the last
    three (the causal acceleration, one sample late) instead of a spike, and likewise the
    first ``ALIGNED_PAST`` samples (inside any warm-up). ``exact_at_hz`` > 0: the FIR exact at
    that frequency too (``aligned_accel_taps``' exact_at; the two-mass mode's f_z)."""
    g = np.asarray(aligned_accel_taps(lookahead, exact_at=exact_at_hz / fs if exact_at_hz > 0.0
                                      else 0.0), dtype=np.float64)
    if x.size == 0:
        return np.zeros(0)
    x0 = x[0]
    head = _extrapolate(x[: min(3, x.size)][::-1], ALIGNED_PAST)[::-1]
    xp = np.concatenate([head, x, _extrapolate(x, lookahead)]) - x0
    # y[n] = sum_i g[i] xp[n + len(g) - 1 - i], i = k + lookahead  ->  x[n - k]
    return np.asarray(np.convolve(xp, g, mode="valid") * (fs * fs), dtype=np.float64)


def _inverse_g_coeffs(wz: float, zeta: float, tau: float, fs: float
                      ) -> tuple[FloatArray, FloatArray]:
    """(b, a) of w_z^2 (1 + s tau) / (s^2 + 2 zeta w_z s + w_z^2) by Tustin prewarped at w_z:
    s = K (1 - z^-1) / (1 + z^-1), K = w_z / tan(w_z / (2 fs)) (scipy's bilinear with
    fs' = K / 2)."""
    k = wz / math.tan(wz / (2.0 * fs))
    b, a = bilinear([wz * wz * tau, wz * wz], [1.0, 2.0 * zeta * wz, wz * wz], fs=0.5 * k)
    return np.asarray(b, dtype=np.float64), np.asarray(a, dtype=np.float64)


def inverse_damping(zeta_fit: float) -> float:
    """zeta_r of G^-1 the identification sets [-] (module doc): the fitted damping of the
    spring, at least ZETA_REG (regularisation against a weakly determined f_z)."""
    return max(float(zeta_fit), ZETA_REG)


def _lagged(x: FloatArray, n_taps: int) -> FloatArray:
    cols = [x]
    for k in range(1, n_taps):
        cols.append(np.concatenate([np.full(k, x[0] if x.size else 0.0), x[:-k]]))
    return np.column_stack(cols)


def lowpass(x: FloatArray, cutoff_hz: float, fs: float) -> FloatArray:
    """2nd-order Butterworth low-pass, zero state (identity when cutoff >= 0.45 fs)."""
    if cutoff_hz >= 0.45 * fs:
        return x
    b, a = butter(2, cutoff_hz, fs=fs)
    return np.asarray(lfilter(b, a, x), dtype=np.float64)


@dataclass(frozen=True)
class TransferParams:
    """taps_nm_per_mm_s2 : h_k [N*m per mm/s^2], k = 0..3; cutoff_hz : fc [Hz] (>= 6);
    setpoint_share : beta, the part of the inertia torque that follows the setpoint model
    (the motor side, held by the speed loop) rather than the measured load motion [-];
    lookahead_samples : 0 the causal mode (H(z) on the backward second difference, LP_fc),
    2 the time-aligned mode (taps[0] = J_al on ``aligned_accel``, no LP) [-];
    two-mass mode (module doc, needs lookahead 2): antiresonance_hz f_z [Hz] (0: rigid, the
    default, so model files written before it load unchanged), motor_share beta_2 = m_M / m_tot
    [-], zeta_z : zeta_r of G^-1 [-] (identified >= ZETA_REG; used >= ZETA_MIN), tau_s :
    d / k [s]; zeta_calibrated : the spring's damping fitted on a known force
    (drive/calibrate.py; 0: not calibrated), used by the periodic stage's per-harmonic
    inverse (:meth:`inverse_g_response`) [-]."""

    name: ClassVar[str] = "transfer"
    # Butterworth at fc >= 6 Hz: decay rate 0.707*2*pi*6 = 26.7 1/s -> 1e-12 within 1.1 s;
    # G^-1 decays as exp(-zeta w_z t): ln(1e12) / (0.02 * 2 pi * 5 Hz) = 44.0 s at the bounds
    max_warmup_s: ClassVar[float] = 1.1 + 44.0

    taps_nm_per_mm_s2: tuple[float, ...]
    cutoff_hz: float
    setpoint_share: float = 0.0
    lookahead_samples: int = 0
    antiresonance_hz: float = 0.0
    motor_share: float = 0.0
    zeta_z: float = ZETA_REG
    tau_s: float = 0.0
    zeta_calibrated: float = 0.0

    @property
    def two_mass(self) -> bool:
        """True in the two-mass mode (module doc)."""
        return self.antiresonance_hz > 0.0 and self.lookahead_samples > 0

    @property
    def warmup_s(self) -> float:
        """Memory [s]: 1.1 (the causal mode's Butterworth; the aligned FIR needs 6 samples),
        plus ln(1e12) / (zeta_r w_z) for G^-1 in the two-mass mode (its zero-input decay)."""
        if not self.two_mass:
            return 1.1
        self._check_two_mass()
        zeta = max(self.zeta_z, ZETA_MIN)
        return 1.1 + math.log(1e12) / (zeta * 2.0 * math.pi * self.antiresonance_hz)

    def _check_two_mass(self) -> None:
        if self.antiresonance_hz < MIN_ANTIRESONANCE_HZ or not 0.0 < self.motor_share < 1.0:
            raise ValueError(f"transfer two-mass mode: antiresonance {self.antiresonance_hz:g} Hz "
                             f"(>= {MIN_ANTIRESONANCE_HZ:g}) and motor share "
                             f"{self.motor_share:g} (0 < beta < 1) out of range; re-identify")

    def inverse_g(self, x: FloatArray, fs: float) -> FloatArray:
        """G^-1 applied to ``x`` (module doc): Tustin prewarped at w_z, steady initial state
        for x[0] [unit of x]. Needs w_z < pi fs (below Nyquist)."""
        wz = 2.0 * math.pi * self.antiresonance_hz
        if wz >= math.pi * fs or x.size == 0:
            raise ValueError(f"transfer two-mass mode: antiresonance {self.antiresonance_hz:g} "
                             f"Hz is not below the Nyquist frequency {fs / 2:g} Hz")
        zeta = max(self.zeta_z, ZETA_MIN)
        b, a = _inverse_g_coeffs(wz, zeta, self.tau_s, fs)
        zi = lfilter_zi(b, a) * x[0]
        return np.asarray(lfilter(b, a, x, zi=zi)[0], dtype=np.float64)

    def fir_pin_hz(self, fs: float) -> float:
        """The frequency the aligned FIR is pinned exact at [Hz]: f_z in the two-mass mode where
        it lies inside the FIR's design band (ALIGNED_BAND fs, module doc), else 0 (unpinned)."""
        return self.antiresonance_hz if (self.two_mass and self.antiresonance_hz
                                         <= ALIGNED_BAND * fs) else 0.0

    def inverse_g_response(self, freqs_hz: FloatArray, fs: float, *,
                           analog: bool = False) -> npt.NDArray[np.complex128]:
        """G^-1 of (*) per frequency [-]: the chain's Tustin filter at z = e^{jwT}
        (``inverse_g``, regularised zeta_r), or with ``analog`` the continuous-time
        w_z^2 (1 + jw tau) / (w_z^2 - w^2 + 2j zeta w_z w) without frequency warping
        (prewarped at w_z, Tustin maps w to w_z tan(wT/2) / tan(w_z T/2), which at f_z 921 Hz
        and 2.5 kHz puts 320 Hz at 0.19 f_z instead of 0.35 f_z: |G^-1| 1.036 against 1.137),
        zeta = ``zeta_calibrated`` where a known-force calibration fitted the spring's damping
        (drive/calibrate.py: f_z is then known from the load side, so the regularisation
        against a misplaced f_z does not apply), else zeta_r (>= ZETA_MIN). Ones in the rigid
        mode."""
        f = np.asarray(freqs_hz, dtype=np.float64)
        if not self.two_mass:
            return np.ones(f.shape, np.complex128)
        self._check_two_mass()
        wz = 2.0 * math.pi * self.antiresonance_hz
        zeta = max(self.zeta_z, ZETA_MIN)
        if analog:
            if self.zeta_calibrated > 0.0:
                zeta = max(self.zeta_calibrated, ZETA_MIN)
            w = 2.0 * math.pi * f
            return np.asarray(wz * wz * (1.0 + 1j * w * self.tau_s)
                              / (wz * wz - w * w + 2j * zeta * wz * w), dtype=np.complex128)
        b, a = _inverse_g_coeffs(wz, zeta, self.tau_s, fs)
        zi = np.exp(-2j * math.pi * f / fs)
        return np.asarray(np.polyval(b[::-1], zi) / np.polyval(a[::-1], zi), dtype=np.complex128)

    def accel_sensitivity(self, freqs_hz: FloatArray, fs: float, *,
                          analog: bool = False) -> npt.NDArray[np.complex128]:
        """S(w) = -d tau_p / d a_al per frequency [N*m per mm/s^2]: J_al in the time-aligned
        rigid mode, G^-1 J_M + J_L in the two-mass mode (module doc, (*); G^-1 as
        :meth:`inverse_g_response`); zeros in the causal mode (it does not use a_al). Used by
        the periodic output stage (drive/periodic.py) to put the exact harmonic acceleration in
        place of a_al."""
        f = np.asarray(freqs_hz, dtype=np.float64)
        if not self.lookahead_samples:
            return np.zeros(f.shape, np.complex128)
        j = self.taps_nm_per_mm_s2[0]
        jm = self.motor_share * j if self.two_mass else 0.0
        g_inv = self.inverse_g_response(f, fs, analog=analog)
        return np.asarray(g_inv * jm + (j - jm), dtype=np.complex128)

    def measured_inertia_torque(self, sig: AxisSignals) -> FloatArray:
        """H(z) a_act, or J_al a_al in the time-aligned mode [N*m]."""
        h = self.taps_nm_per_mm_s2
        if self.lookahead_samples:
            return h[0] * aligned_accel(sig.pos_mm, sig.fs, self.lookahead_samples)
        a = sig.a_act
        y = h[0] * a
        for k in range(1, len(h)):  # k-sample delayed copies, the first k padded with a[0]
            if a.size > k:
                y[k:] += h[k] * a[:-k]
            y[: min(k, a.size)] += h[k] * (a[0] if a.size else 0.0)
        return np.asarray(y, dtype=np.float64)

    def predict(self, sig: AxisSignals, ctx: ChainContext | None = None) -> FloatArray:
        """tau_t [N*m] (module doc); tau_a,set from ``ctx.components['inertia']`` if present;
        the two-mass mode needs the running residual (``ctx``)."""
        set_inertia = np.zeros(sig.n)
        if ctx is not None and "inertia" in ctx.components:
            set_inertia = np.asarray(ctx.components["inertia"])
        if self.two_mass:
            if ctx is None:
                raise ValueError("transfer two-mass mode needs the chain's running residual "
                                 "(ChainContext)")
            self._check_two_mass()
            j = self.taps_nm_per_mm_s2[0]
            jm = self.motor_share * j
            # pinned exact at f_z inside the FIR's design band only (module doc)
            pin = self.fir_pin_hz(sig.fs)
            a = aligned_accel(sig.pos_mm, sig.fs, self.lookahead_samples, exact_at_hz=pin)
            r = np.asarray(ctx.residual, dtype=np.float64)
            u = r + set_inertia
            tau_p = self.inverse_g(u - jm * a, sig.fs) - (j - jm) * a
            return np.asarray(r - tau_p, dtype=np.float64)
        corr = self.measured_inertia_torque(sig) + (self.setpoint_share - 1.0) * set_inertia
        if self.lookahead_samples:
            return corr
        return lowpass(corr, self.cutoff_hz, sig.fs)

    @property
    def inertia_nm_per_mm_s2(self) -> float:
        """Static gain of H: the rigid inertia seen from the load [N*m per mm/s^2]."""
        return float(sum(self.taps_nm_per_mm_s2))


def fit_transfer(sig: AxisSignals, target: FloatArray, fctx: FitContext) -> Fitted:
    """Fit H on moving samples (target + setpoint inertia torque ~ H a_act), then choose fc."""
    usable = np.ones(sig.n, bool) if fctx.usable is None else fctx.usable
    set_inertia = np.asarray(fctx.components.get("inertia", np.zeros(sig.n)))
    moving = usable & (np.abs(sig.v_set) > 1e-9)
    axis = fctx.axis.upper()
    y = target + set_inertia
    X = _lagged(sig.a_act, N_TAPS)
    if int(moving.sum()) < 50:
        raise ValueError(f"axis {axis}: too little motion to identify the transfer behaviour")
    # y ~ beta * tau_a,set + H a_act: the motor-side inertia follows the (speed-loop held)
    # setpoint model, the load-side one the measured load motion; the chirp separates the two
    # (on a rigid axis motor and load move alike and the two columns are collinear: the split
    # is kept only where it explains the air cut clearly better, >= 5 % lower residual SSE,
    # else the whole inertia follows the measured motion, beta = 0)
    h0 = lstsq(X[moving], y[moving], ridge=1e-6)
    r0 = y[moving] - X[moving] @ h0
    beta = 0.0
    h = h0
    if np.any(set_inertia):
        A = np.column_stack([set_inertia[moving], X[moving]])
        c = lstsq(A, y[moving], ridge=1e-6)
        b = float(np.clip(c[0], 0.0, 1.0))
        hb = lstsq(X[moving], (y - b * set_inertia)[moving], ridge=1e-6)
        rb = (y - b * set_inertia)[moving] - X[moving] @ hb
        if float(rb @ rb) <= 0.95 * float(r0 @ r0):
            beta, h = b, hb
    notes: list[str] = []
    if float(np.sum(h)) <= 0:
        notes.append(f"measured-motion inertia on {axis} not positive: transfer stage disabled")
        h = np.zeros(N_TAPS)
    st = usable & (np.abs(sig.v_set) < 1e-9) & (np.abs(sig.a_set) < 1e-9)
    quiet = st if int(st.sum()) > 50 else moving
    tq = sig.torque_nm
    noise_tau = float(np.std(np.diff(tq[quiet]))) / math.sqrt(2.0) if quiet.any() else 0.0
    fs = sig.fs
    # the second difference of positions sampled at fs is within 5 % of the true acceleration
    # only below 0.125 fs (gain (sin(pi f/fs)/(pi f/fs))^2 >= 0.95): never trust it above
    cands = sorted({0.125 * fs, 0.06 * fs, max(0.03 * fs, 6.0), 6.0}, reverse=True)
    chosen = cands[-1]
    measured = X @ h
    for fc in cands:
        corr = lowpass(measured, fc, fs)
        hp = np.diff(corr[quiet]) / math.sqrt(2.0) if quiet.any() else np.zeros(1)
        if float(np.std(hp)) <= max(noise_tau, 1e-12):
            chosen = fc
            break
    else:
        notes.append(f"position noise on {axis} too high for the measured-motion inverse even at "
                     f"{chosen:.0f} Hz: transfer correction kept at that cutoff")
    p = TransferParams(tuple(float(x) for x in h), float(chosen), beta)
    ctx = ChainContext(residual=target, components={"inertia": set_inertia})
    after = target - p.predict(sig, ctx)
    pa = _fit_aligned(sig, y, set_inertia, moving, float(chosen))
    if pa is not None:
        after_a = target - pa.predict(sig, ctx)
        # the time-aligned mode only where it explains the moving air cut clearly better, judged
        # below 0.1 fs (zero phase) where the motion is: the white quantisation noise above it
        # would favour the causal mode's low-pass whatever the timing
        r_a, r_c = rms(_zp(after_a, sig.fs)[moving]), rms(_zp(after, sig.fs)[moving])
        if r_a <= 0.95 * r_c:
            notes.append(f"time-aligned acceleration on {axis} (lookahead {LOOKAHEAD} samples): "
                         f"moving residual below 0.1 fs {r_a:.4g} N*m against {r_c:.4g} N*m "
                         "causal")
            p, after, beta = pa, after_a, pa.setpoint_share
    frf_q: dict[str, float] = {}
    if p.lookahead_samples and fctx.options.get("two_mass", True):
        j_m = fctx.options.get("motor_inertia_kgm2", sig.config.motor_inertia_kgm2)
        p, frf_q = _fit_two_mass_mode(sig, p, notes, None if j_m is None else float(j_m))
    q = {"inertia_kgm2": p.inertia_nm_per_mm_s2 / sig.config.motor_rad_per_mm,
         "setpoint_share": beta, "cutoff_hz": float(chosen),
         "lookahead_samples": float(p.lookahead_samples), "torque_noise_nm": noise_tau,
         "rms_before_nm": rms(target[moving]), "rms_after_nm": rms(after[moving]),
         "n_samples": float(moving.sum()), **frf_q}
    if chosen < cands[0] and not p.lookahead_samples:
        notes.append(f"position noise on {axis}: measured-motion inverse regularised at "
                     f"{chosen:.0f} Hz (not {cands[0]:.0f} Hz); above it the setpoint inertia "
                     "model alone corrects acceleration")
    return Fitted(p, q, notes)


def _fit_two_mass_mode(sig: AxisSignals, p: TransferParams, notes: list[str],
                       motor_inertia_kgm2: float | None = None
                       ) -> tuple[TransferParams, dict[str, float]]:
    """The two-mass mode on top of the time-aligned one where the closed-loop FRF of the air
    cut's chirp selects it (``two_mass.identify_frf`` on the raw torque, total inertia J_al);
    else ``p`` unchanged. Returns the params and the FRF figures for the fit quality.

    motor_inertia_kgm2 (fit option of the same name, else the machine description's axis key
    ``motor_inertia_kgm2``): the motor-side inertia at the motor
    J_m + J_screw / i^2 [kg*m^2] from the data sheets, if known; it fixes the split
    beta_2 = J r / J_al (r = motor_rad_per_mm), which the air cut determines only weakly, and
    the FRF then gives f_z = f_0 sqrt(1 - beta_2)."""
    from spindlewatch.drive.two_mass import identify_frf

    axis = sig.axis.upper()
    j = p.taps_nm_per_mm_s2[0]
    share = None
    if motor_inertia_kgm2 is not None:
        share = motor_inertia_kgm2 * sig.config.motor_rad_per_mm / j
        if not 0.0 < share < 1.0:
            notes.append(f"motor_inertia_kgm2 {motor_inertia_kgm2:g} kg m^2 on {axis} is "
                         f"{share:.2f} of the moved inertia {j / sig.config.motor_rad_per_mm:.4g}"
                         " kg m^2 the air cut shows (must be a part of it: rotor + screw / i^2 "
                         "at the motor): ignored, split fitted")
            share = None
    fit = identify_frf(sig.pos_set_mm, sig.pos_mm, sig.torque_nm, sig.fs, j, share)
    if fit is None:
        notes.append(f"no chirp/PRBS segment on {axis} (setpoint content above 10 Hz for >= 2 s):"
                     " transmission compliance not tested, rigid inverse")
        return p, {}
    q = {"frf_two_mass": float(fit.model == "two-mass"),
         "frf_antiresonance_hz": fit.antiresonance_hz, "frf_resonance_hz": fit.resonance_hz,
         "frf_motor_share": fit.motor_share, "frf_zeta": fit.zeta_z,
         "frf_band_low_hz": fit.band_hz[0], "frf_band_high_hz": fit.band_hz[1],
         "frf_cost_rigid": fit.cost_rigid, "frf_cost_two_mass": fit.cost_two_mass}
    q = {k: v for k, v in q.items() if math.isfinite(v)}  # strict-JSON metrics (no NaN)
    if fit.model != "two-mass":
        notes.append(f"transmission on {axis}: {fit.reason}")
        return p, q
    if p.setpoint_share != 0.0:
        notes.append(f"transmission on {axis}: the FRF selects two-mass (f_z "
                     f"{fit.antiresonance_hz:.0f} Hz, f_0 {fit.resonance_hz:.0f} Hz) but the "
                     f"time-aligned mode splits the inertia (setpoint share "
                     f"{p.setpoint_share:.2f}), so J_al is not the whole moved mass: rigid "
                     "inverse kept")
        q["frf_two_mass"] = 0.0
        return p, q
    if fit.antiresonance_hz < MIN_ANTIRESONANCE_HZ or fit.antiresonance_hz >= 0.45 * sig.fs:
        notes.append(f"transmission on {axis}: two-mass antiresonance {fit.antiresonance_hz:.0f}"
                     f" Hz outside {MIN_ANTIRESONANCE_HZ:g} Hz ... 0.45 fs: rigid inverse kept")
        return p, q
    zeta_r = inverse_damping(fit.zeta_z)
    notes.append(f"two-mass transmission on {axis}: f_z {fit.antiresonance_hz:.1f} Hz, f_0 "
                 f"{fit.resonance_hz:.1f} Hz, motor share {fit.motor_share:.2f} ({fit.reason}); "
                 f"inverse regularised at zeta {zeta_r:.2f}")
    if share is None:
        # a_L / F_m = kappa / (s^2 + m_tot kappa), kappa = (k + d s) / (m_M m_L): the load-side
        # FRF fixes m_tot, f_0 and the damping, not the split, which the force inverse needs
        notes.append(f"two-mass split on {axis} UNIDENTIFIABLE from an air cut with the load "
                     f"position (only m_tot, f_0 {fit.resonance_hz:.0f} Hz and the damping are; "
                     f"f_z = f_0 sqrt(1 - share) moves with it): share {fit.motor_share:.2f} "
                     "rests on friction nuisances; give the data-sheet motor_inertia_kgm2 "
                     f"(rotor + screw / i^2) of axis {sig.axis} in the machine description")
    return replace(p, antiresonance_hz=fit.antiresonance_hz, motor_share=fit.motor_share,
                   zeta_z=zeta_r, tau_s=fit.tau_s), q


def _zp(x: FloatArray, fs: float) -> FloatArray:
    """4th-order Butterworth low-pass at 0.1 fs, forward-backward (zero phase) [unit of x]."""
    b, a = butter(4, 0.1 * fs, fs=fs)
    return np.asarray(filtfilt(b, a, x), dtype=np.float64)


def _fit_aligned(sig: AxisSignals, y: FloatArray, set_inertia: FloatArray,
                 moving: npt.NDArray[np.bool_], cutoff_hz: float) -> TransferParams | None:
    """The time-aligned mode fitted like the causal one: y ~ beta tau_a,set + J_al a_al on the
    moving samples, beta kept only if it lowers the SSE by >= 5 % (else 0); None when J_al <= 0.

    All three signals are first low-passed zero-phase (4th-order Butterworth, forward-backward,
    0.1 fs): the quantisation noise of a_al (white, rising with f^2) would otherwise bias the
    fit towards the noise-free setpoint column (errors in variables: on a rigid axis, where
    motor and load accelerate alike and beta must be 0, the raw fit split the inertia 57/43)."""
    # the last LOOKAHEAD samples see the last position repeated (no future): not fitted
    moving = moving.copy()
    moving[max(moving.size - LOOKAHEAD, 0):] = False

    def zp(x: FloatArray) -> FloatArray:
        return _zp(x, sig.fs)[moving]

    a = zp(aligned_accel(sig.pos_mm, sig.fs))
    ym = zp(y)
    si = zp(set_inertia)
    j0 = float(lstsq(a[:, None], ym, ridge=1e-6)[0])
    r0 = ym - j0 * a
    beta, j = 0.0, j0
    if np.any(set_inertia):
        c = lstsq(np.column_stack([si, a]), ym, ridge=1e-6)
        b = float(np.clip(c[0], 0.0, 1.0))
        jb = float(lstsq(a[:, None], ym - b * si, ridge=1e-6)[0])
        rb = ym - b * si - jb * a
        if float(rb @ rb) <= 0.95 * float(r0 @ r0):
            beta, j = b, jb
    if j <= 0:
        return None
    return TransferParams((j,), cutoff_hz, beta, LOOKAHEAD)
