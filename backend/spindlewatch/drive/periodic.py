"""Periodic output stage of the chain: the force at the spindle harmonics (seed 001 §3).

Milling forces are periodic in the spindle revolution, so while the spindle turns at a constant
speed every part of the estimate that is not a harmonic of the spindle frequency f_0 is noise
(position quantisation twice differentiated, torque noise, content above Nyquist aliased into
the samples). Seed 001's estimator is built of RDFT units for that reason; this stage gives the
chain the same output: per run of constant spindle speed (``dolen.speed_segments``), a bank of
sliding-window D0 units (``rdft.harmonic_bank``, window an integer number of spindle periods of
at least ``min_window_s``) at the orders kept, and

    F_per(n) = sum_k Re( c_k (g_F(w_k) R^F_k(n) + C(w_k) R^e_k(n)) ),   c_0 = 1/N, c_k = 2/N  [N]

R^F_k the sliding phasor of the chain's force, R^e_k that of the following error e = x - x_set
[mm] (the setpoint of a constant feed carries no harmonics; e has no ramp to leak).

Exact harmonic acceleration. The chain's transfer stage (time-aligned modes) subtracts
S(w) a_al, a_al the 9-tap FIR acceleration with response H(w) = fs^2 sum g_k e^{-j w k T} (gain
1.03 and +6 deg at 160 Hz at 2.5 kHz: its design trades accuracy for noise gain). At a harmonic
the second derivative is exactly -w^2 times the component. Rigid mode (S = J_al): g_F = 1 and

    C(w) = -s k_F J_al (-w^2 - H(w))          [N per mm]

(s the tool-force sign, k_F the force per torque). Two-mass mode: the chain's force also went
through G^-1 as a Tustin filter G_d (prewarped at f_z: the frequencies below it are compressed,
1.036 instead of 1.137 at 320 Hz for f_z 921 Hz at 2.5 kHz); at the harmonic the stage puts the
continuous-time G_a of the same parameters in its place (``TransferParams.inverse_g_response``).
From F_chain = G_d s k_F (u - J_M a_al) - s k_F J_L a_al and the wanted
G_a s k_F (u - J_M a) - s k_F J_L a with a = -w^2 e:

    g_F = G_a / G_d,   C(w) = s k_F ( g_F S_d(w) H(w) + w^2 S_a(w) ),   S = G^-1 J_M + J_L

(``TransferParams.accel_sensitivity``, S_d with G_d, S_a with G_a; G = 1 gives the rigid
case). Only up to the FIR's design band (ALIGNED_BAND fs) and not in the causal mode (g_F = 1,
C = 0 there): above it the exact -w^2 multiplies the quantisation noise of each bin by up to
(pi fs)^2 (measured on a 10 Hz fundamental with white position noise of 1e-4 mm: with every
order up to 0.4 fs the correction alone carried 52 mm/s^2 RMS of noise).

Orders: with the tool's tooth count z, DC, spindle, tooth passing and its 2nd harmonic
(``dolen.harmonic_orders``, seed 001); without it, the orders up to ``max_harmonic_hz`` whose
line stands out of the noise over the run (:func:`detect_orders`), or with ``detect=False``
every order (a synchronous average over the window: keeps every periodic force, and more bins
of noise). Where the window is not yet filled with one spindle speed (the first N samples after
a speed change or a trace start), or the spindle stands or turns too fast for 4 samples per
revolution, the chain's own force is kept. Memory: one window (``rdft.choose_window``: at least
``min_window_s``, whole revolutions); the detection reads the whole run, so whole traces only
(the streaming path does not use this stage).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from spindlewatch.drive.dolen import harmonic_orders, speed_segments
from spindlewatch.drive.effects.base import FloatArray
from spindlewatch.drive.effects.transfer import ALIGNED_BAND, TransferParams, aligned_accel_taps
from spindlewatch.drive.rdft import ComplexArray, RDFTBank, harmonic_bank

MIN_SAMPLES_PER_REV = 4.0
"""Fewest samples per spindle revolution for the stage to act [-]."""


@dataclass(frozen=True)
class PeriodicOptions:
    """teeth : the tool's tooth count z; orders : explicit orders (override teeth); neither:
    the orders are detected per run (``detect``: every order whose line stands out of the
    noise, :func:`detect_orders`; ``detect=False``: every order); max_harmonic_hz : highest
    harmonic kept [Hz] (None: 0.4 fs); min_window_s : least window length [s] (longer: less
    noise per bin, a longer transient after a change); exact_acceleration : apply C(w)
    (module doc); detect_ratio : the detection threshold (power over the median noise power
    of the neighbouring bins) [-]."""

    teeth: int | None = None
    orders: tuple[int, ...] | None = None
    max_harmonic_hz: float | None = None
    min_window_s: float = 0.25
    exact_acceleration: bool = True
    detect: bool = True
    detect_ratio: float = 20.0

    def __post_init__(self) -> None:
        if self.teeth is not None and self.teeth < 1:
            raise ValueError(f"periodic stage: teeth must be >= 1, got {self.teeth}")
        if self.orders is not None and (not self.orders or min(self.orders) < 0):
            raise ValueError(f"periodic stage: orders must be non-negative, got {self.orders}")
        if self.min_window_s <= 0.0:
            raise ValueError(f"periodic stage: min_window_s must be > 0, got {self.min_window_s}")
        if self.detect_ratio <= 1.0:
            raise ValueError(f"periodic stage: detect_ratio must be > 1, got {self.detect_ratio}")

    @property
    def detects(self) -> bool:
        """True when the orders are detected from the data (no teeth, no orders given)."""
        return self.detect and self.teeth is None and self.orders is None

    def orders_for(self, f0: float, fs: float) -> tuple[int, ...]:
        """Orders kept at spindle frequency ``f0`` [Hz] (below max_harmonic_hz and Nyquist)."""
        fmax = min(0.4 * fs if self.max_harmonic_hz is None else self.max_harmonic_hz,
                   0.49 * fs)
        if self.orders is not None:
            cand: tuple[int, ...] = self.orders
        elif self.teeth is not None:
            cand = harmonic_orders(self.teeth)
        else:
            cand = tuple(range(int(fmax // f0) + 1))
        return tuple(k for k in sorted(set(cand)) if k * f0 <= fmax)





def detect_orders(x: FloatArray, f0: float, fs: float, orders: tuple[int, ...],
                  ratio: float) -> tuple[int, ...]:
    """The orders of ``orders`` whose spindle harmonic stands out of the noise in ``x`` [-].

    DFT over the last whole number M of revolutions of the run (bin k M is order k);
    the noise power near order k is the median power of the bins within +-M/2 of it that are
    not orders. Kept: DC always, order k where |X_kM|^2 > ratio * that median. For white
    noise the bin power is exponential with median ln 2 times its mean, so a noise line passes
    ratio 20 with probability exp(-20 ln 2) ~ 1e-6 per order."""
    per = fs / f0
    m = int(x.size // per)
    if m < 2:
        return tuple(k for k in orders if k == 0)
    n = round(m * per)
    spec = np.abs(np.fft.rfft(np.asarray(x[x.size - n:], dtype=np.float64))) ** 2
    idx = np.arange(spec.size)
    is_order = (idx % m) == 0
    keep = []
    half = max(m // 2, 2)
    for k in orders:
        b = k * m
        if k == 0:
            keep.append(0)
            continue
        if b >= spec.size:
            continue
        lo, hi = max(b - half, 1), min(b + half + 1, spec.size)
        nb = spec[lo:hi][~is_order[lo:hi]]
        if nb.size and spec[b] > ratio * float(np.median(nb)):
            keep.append(k)
    return tuple(keep)


def fir_response(freqs_hz: FloatArray, fs: float, lookahead: int,
                 exact_at_hz: float = 0.0) -> ComplexArray:
    """H(w) of ``transfer.aligned_accel`` [1/s^2]: fs^2 sum_k g_k e^{-j w k / fs}."""
    g = np.asarray(aligned_accel_taps(lookahead, exact_at=exact_at_hz / fs if exact_at_hz > 0.0
                                      else 0.0), dtype=np.float64)
    ks = np.arange(-lookahead, g.size - lookahead, dtype=np.float64)
    w = 2.0 * np.pi * np.asarray(freqs_hz, dtype=np.float64) / fs
    return np.asarray(fs * fs * (np.exp(-1j * np.outer(w, ks)) @ g))


def harmonic_gains(transfer: TransferParams | None, freqs_hz: FloatArray, fs: float,
                   force_per_torque_sign: float) -> tuple[ComplexArray, ComplexArray]:
    """(g_F(w), C(w)) per harmonic (module doc): the gain on the chain's force [-] and on the
    following error [N per mm]; (1, 0) where not applicable (causal mode, outside the band)."""
    f = np.asarray(freqs_hz, dtype=np.float64)
    g_f = np.ones(f.shape, np.complex128)
    c_e = np.zeros(f.shape, np.complex128)
    if transfer is None or not transfer.lookahead_samples:
        return g_f, c_e
    pin = transfer.fir_pin_hz(fs)
    h = fir_response(f, fs, transfer.lookahead_samples, pin)
    w2 = (2.0 * np.pi * f) ** 2
    ratio = (transfer.inverse_g_response(f, fs, analog=True)
             / transfer.inverse_g_response(f, fs))
    c = force_per_torque_sign * (ratio * transfer.accel_sensitivity(f, fs) * h
                                 + w2 * transfer.accel_sensitivity(f, fs, analog=True))
    band = (f > 0.0) & (f <= ALIGNED_BAND * fs)
    g_f[band] = ratio[band]
    c_e[band] = c[band]
    return g_f, c_e


def _harmonic_sum(bank: RDFTBank, x: FloatArray, gains: ComplexArray) -> FloatArray:
    """sum_k Re(g_k c_k R_k(n)) [unit of x times gain]: D0 units (g = 1) or the components
    filtered by complex gains g_k."""
    R, _, _ = bank.phasors(x)
    scale = np.where(bank.omegas == 0.0, 1.0 / bank.window, 2.0 / bank.window)
    return np.asarray(np.real(R @ (scale * gains)), dtype=np.float64)


def periodic_force(force_n: FloatArray, following_error_mm: FloatArray, spindle_rpm: FloatArray,
                   fs: float, options: PeriodicOptions, transfer: TransferParams | None = None,
                   force_per_torque_sign: float = 1.0) -> FloatArray:
    """The force on the tool at the spindle harmonics [N] (module doc); the chain's force
    ``force_n`` where the stage does not act. ``force_per_torque_sign`` = s k_F [N per N*m]."""
    force = np.asarray(force_n, dtype=np.float64)
    e = np.asarray(following_error_mm, dtype=np.float64)
    out = force.copy()
    exact = options.exact_acceleration and isinstance(transfer, TransferParams)
    for s0, s1, f0 in speed_segments(np.asarray(spindle_rpm, dtype=np.float64)):
        if np.abs(spindle_rpm[s0]) <= 1.0 or fs / f0 < MIN_SAMPLES_PER_REV:
            continue
        ords = options.orders_for(f0, fs)
        if options.detects:
            ords = detect_orders(force[s0:s1], f0, fs, ords, options.detect_ratio)
        if not ords:
            continue
        bank = harmonic_bank(fs, f0, ords, min_window_s=options.min_window_s)
        first = s0 + bank.window - 1  # first sample whose window lies inside the run
        if first >= s1:
            continue
        g_f = np.ones(len(bank.freqs_hz), np.complex128)
        c_e = np.zeros(len(bank.freqs_hz), np.complex128)
        if exact:
            g_f, c_e = harmonic_gains(transfer, np.asarray(bank.freqs_hz), fs,
                                      force_per_torque_sign)
        y = _harmonic_sum(bank, force[s0:s1], g_f)
        if np.any(c_e != 0.0):
            y = y + _harmonic_sum(bank, e[s0:s1], c_e)
        out[first:s1] = y[first - s0:]
    return out


def apply_periodic(force_n: Mapping[str, FloatArray], pos_mm: Mapping[str, FloatArray],
                   pos_set_mm: Mapping[str, FloatArray], spindle_rpm: FloatArray, fs: float,
                   options: PeriodicOptions, transfers: Mapping[str, object],
                   force_per_torque_sign: Mapping[str, float]) -> dict[str, FloatArray]:
    """:func:`periodic_force` per axis [N]; ``transfers``: each axis' transfer stage (anything
    but :class:`TransferParams`, e.g. a plug-in, gets no exact-acceleration correction)."""
    out = {}
    for a, f in force_n.items():
        t = transfers.get(a)
        out[a] = periodic_force(f, np.asarray(pos_mm[a]) - np.asarray(pos_set_mm[a]),
                                spindle_rpm, fs, options,
                                t if isinstance(t, TransferParams) else None,
                                force_per_torque_sign[a])
    return out
