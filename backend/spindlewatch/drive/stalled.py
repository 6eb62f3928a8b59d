"""Stalled-axis stage of the main chain: the cross-reference model (seed 001 §5, Fig. 7) applied
where one XY axis stands still while the other one cuts.

Why: at standstill the stalled drive's static (Coulomb/presliding) friction carries part of the
process force, and its torque shows only the rest (stalled-axis scenario, DMC 850 V: chain and
direct motor force both ~27 % RMS error on Y). The running axis' chain estimate is good (it moves,
friction is known), and an end-milling model ties the two in-plane components together.

Window (per pair p running, q stalled; decided causally so chunks agree)::

    stalled_q[n] = |PT1_q(v_set,q)|[n] < v_thr        (the chain's standstill rule, T_n of q)
    running_p[n] = |PT1_p(v_set,p)|[n] >= v_thr,  |n_spindle| > 1 1/min
    F_p,m[n]     = (1/M) sum_{k=n-M+1..n} F_p[k]       trailing mean over M = T_m fs samples
    window[n]    = all of (stalled_q & running_p & spindle) over those M samples, |F_p,m| > F_min

Model (scale reduction of ``drive.crossref``, spindle angle unknown -> revolution mean): the
revolution-mean regressors Phi_bar(c, alpha) = R(alpha) [c m_tc, c m_rc, m_te, m_re] (feed frame
means over the spindle angle, computed once from ``drive.cutting_model.milling_regressors``; exact,
independent of where a chunk starts), c the feed per tooth from the setpoint speeds. With
B = Phi_bar_p W0 (trailing mean over the same M samples), the intensity s is the exponentially
forgetting least-squares fit of F_p,m = s B (RLS with forgetting in closed form, memory T_f
seconds, i.e. lambda = exp(-1/(T_f fs)) per sample; seed 001 uses lambda 0.95-0.99 at its rate)
combined with the prior s = 1 by information weights (as ``crossref._combine_with_prior``)::

    I_d[n] = EW_lambda(B^2 [window]) / sigma_F^2,   q[n] = EW(B F_p,m [window]) / EW(B^2 [window])
    s[n]   = (I_d q + 1/sigma_p^2) / (I_d + 1/sigma_p^2)
    F_q,cr[n] = s[n] Phi_bar_q(c[n], alpha[n]) W0        revolution-mean cross-reference [N]

Combination with the stalled axis' own chain estimate F_q,ch (force ON THE TOOL [N])::

    F_q = clip(F_q,cr, F_q,ch,m - F_B, F_q,ch,m + F_B) + (F_q,ch - F_q,ch,m)    on window samples

Static friction holds at most the breakaway force F_B = k_F (c1 + c2) (the chain's friction at
zero speed), so the truth lies within F_B of the drive's own mean: the clip bounds what a wrong
geometry or prior can do. The fluctuation about the trailing mean (tooth passing, aliased at
250 Hz) is taken from the stalled drive itself: the held friction carries the slow part of the
load, the servo still reacts to the fast one (measured: the chain's own Y error on a stalled slot
is ~11 % raw, mostly the mean).

Geometry: the trace carries no cut geometry, so ``StalledAxisOptions`` holds it (default: a full
slot with a 4-flute cutter and steel's rough coefficients). In scale mode and mean prediction the
ratio F_q / F_p depends only on the immersion, the tooth count (edge terms) and W0's ratios -- not
on the diameter, the axial depth or the helix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numba
import numpy as np
import numpy.typing as npt

from spindlewatch.drive.crossref import ROUGH_COEFFICIENTS
from spindlewatch.drive.cutting_model import MillingGeometry, milling_regressors
from spindlewatch.drive.signals import true_runs

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]



@dataclass(frozen=True)
class StalledAxisOptions:
    """geometry : the cut (default full slot, 4 teeth, D16, ap 1 mm: only immersion and tooth
    count matter, module doc); prior : W0 = (Ktc, Krc, Kte, Kre) [N/mm^2, N/mm];
    mean_window_s : T_m [s]; memory_s : T_f forgetting time constant [s]; min_force_n : F_min,
    process force of the running axis (trailing mean) above which a cut is present [N];
    threshold_mm_s : v_thr when the model has no standstill stage [mm/s]; speed_loop_s : its
    T_n then [s]; force_sigma_n, prior_sigma : sigma_F [N], sigma_p [-] (module doc). The
    default sigma_p = inf puts no prior on the intensity s: without the pass' axial depth the
    prior's absolute level means nothing (s absorbs ap); only W0's ratios are used.
    replace : False (default) detects and flags the windows and returns the cross-reference
    force beside the chain's (``ForceEstimate.crossref_force_n``); True puts it into the force
    (measured on ``stalled-axis``: the chain's own Y is better on slots and down milling, the
    cross-reference only on up milling with the geometry known -- docs/drive.md)."""

    geometry: MillingGeometry = field(
        default_factory=lambda: MillingGeometry.slot(4, 16.0, 1.0, 0.0))
    prior: tuple[float, float, float, float] = ROUGH_COEFFICIENTS["steel"]
    mean_window_s: float = 0.5
    memory_s: float = 1.0
    min_force_n: float = 50.0
    threshold_mm_s: float = 0.05
    speed_loop_s: float = 0.01
    force_sigma_n: float = 50.0
    prior_sigma: float = math.inf
    replace: bool = False


@lru_cache(maxsize=32)
def feed_frame_means(geometry: MillingGeometry) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Revolution means over the spindle angle of the feed-frame regressors at c = 1 mm:
    (mean Phi_x_f, mean Phi_y_f), the cutting columns scale with c, the edge columns do not."""
    th = np.linspace(0.0, 2.0 * np.pi, 3600, endpoint=False)
    px, py = milling_regressors(th, np.ones_like(th), np.zeros_like(th), geometry, n_disc=1)
    return tuple(float(v) for v in px.mean(axis=0)), tuple(float(v) for v in py.mean(axis=0))


def mean_regressors(c: FloatArray, alpha: FloatArray, geometry: MillingGeometry
                    ) -> tuple[FloatArray, FloatArray]:
    """(Phi_bar_x, Phi_bar_y), each (n, 4), machine frame, 0 where c = 0 (module doc)."""
    mx, my = (np.asarray(m) for m in feed_frame_means(geometry))
    cut = (c > 0).astype(np.float64)[:, None]
    scale = np.column_stack([c, c, np.ones_like(c), np.ones_like(c)]) * cut
    fx, fy = scale * mx[None, :], scale * my[None, :]
    ca, sa = np.cos(alpha)[:, None], np.sin(alpha)[:, None]
    return fx * ca - fy * sa, fx * sa + fy * ca


def trailing_mean(x: FloatArray, m: int) -> FloatArray:
    """(1/m) sum of the last m samples [units of x] (the first m - 1: mean of those so far).
    Cumulative sums restart with every run (``reconstruct``), so rounding stays at
    ~1e-16 x run length x |x| -- far below the 1e-9 chunking tolerance."""
    cs = np.cumsum(np.asarray(x, np.float64))
    out = cs / np.arange(1, cs.shape[0] + 1)
    if cs.shape[0] > m:
        out[m:] = (cs[m:] - cs[:-m]) / m
    return np.asarray(out, np.float64)


@dataclass(frozen=True)
class StalledResult:
    """force_n : reconstructed force on the tool of the stalled axis [N] (0 outside);
    window : samples where it replaces the chain; scale : s[n] [-]."""

    force_n: FloatArray
    window: BoolArray
    scale: FloatArray


def reconstruct(known_force_n: FloatArray, *, known_axis: str, stalled_q: BoolArray,
                own_force_n: FloatArray, breakaway_n: float,
                running_p: BoolArray, spindle_rpm: FloatArray, vx_mm_s: FloatArray,
                vy_mm_s: FloatArray, fs: float,
                options: StalledAxisOptions) -> StalledResult:
    """The stalled component (y if known_axis is "x", else x) on its window (module doc).

    known_force_n : running axis' chain force on the tool [N]; stalled_q, running_p : standstill
    decisions (PT1 of the setpoint speeds); vx, vy : setpoint speeds [mm/s] (tool relative to the
    workpiece); spindle_rpm [1/min]; fs [Hz]; own_force_n : the
    stalled axis' own chain force [N]; breakaway_n : its breakaway friction force F_B [N]
    (inf: no bound).
    """
    o = options
    n = known_force_n.shape[0]
    m = max(round(o.mean_window_s * fs), 1)
    rev = np.abs(np.asarray(spindle_rpm, np.float64)) / 60.0
    cond = stalled_q & running_p & (rev > 1.0 / 60.0)
    force = np.zeros(n)
    window = np.zeros(n, np.bool_)
    scale = np.ones(n)
    # runs of the condition at least one averaging window long, each processed on its own
    # (every quantity is causal within the run; the forgetting restarts at the run's start);
    # all runs at once on the concatenation of their samples, the running sums restarted per run
    starts, stops = true_runs(cond)
    keep = stops - starts >= m
    starts, stops = starts[keep], stops[keep]
    if starts.size == 0:
        return StalledResult(force, window, scale)
    lengths = stops - starts
    seg = np.cumsum(lengths) - lengths  # run starts in the concatenation
    idx = np.arange(int(lengths.sum())) + np.repeat(starts - seg, lengths)
    f, w, sc = _run(np.asarray(known_force_n, np.float64)[idx],
                    np.asarray(own_force_n, np.float64)[idx], known_axis, breakaway_n,
                    rev[idx], np.asarray(vx_mm_s, np.float64)[idx],
                    np.asarray(vy_mm_s, np.float64)[idx], fs, m, o, seg)
    force[idx], window[idx], scale[idx] = f, w, sc
    return StalledResult(force, window, scale)


def _run(fp: FloatArray, fq: FloatArray, known_axis: str, breakaway_n: float, rev: FloatArray,
         vx: FloatArray, vy: FloatArray, fs: float, m: int,
         o: StalledAxisOptions, seg: IntArray | None = None
         ) -> tuple[FloatArray, BoolArray, FloatArray]:
    """Runs of the stall condition, concatenated, starting at ``seg`` (default: one run):
    (force, window, s), module doc; one compiled pass (:func:`_runs_kernel`)."""
    n = fp.shape[0]
    seg = np.zeros(1, np.int64) if seg is None else np.asarray(seg, np.int64)
    mx, my = (np.asarray(v) for v in feed_frame_means(o.geometry))
    w0 = np.asarray(o.prior, np.float64)
    # feed-frame means times W0: cutting part scales with c, edge part does not
    kx = (float(mx[0] * w0[0] + mx[1] * w0[1]), float(mx[2] * w0[2] + mx[3] * w0[3]))
    ky = (float(my[0] * w0[0] + my[1] * w0[1]), float(my[2] * w0[2] + my[3] * w0[3]))
    i_p = 0.0 if math.isinf(o.prior_sigma) else 1.0 / o.prior_sigma ** 2
    force, s = np.empty(n), np.empty(n)
    window = np.empty(n, np.bool_)
    c64 = np.ascontiguousarray
    _runs_kernel(c64(fp, np.float64), c64(fq, np.float64), c64(rev, np.float64),
                 c64(vx, np.float64), c64(vy, np.float64), seg, m,
                 float(o.geometry.teeth), kx[0], kx[1], ky[0], ky[1], known_axis == "x",
                 math.exp(-1.0 / (o.memory_s * fs)), float(o.force_sigma_n ** 2), i_p,
                 float(breakaway_n), float(o.min_force_n), force, window, s,
                 np.empty(n), np.empty(n), np.empty(n))
    return force, window, s


@numba.njit(cache=True, nogil=True)
def _runs_kernel(fp: FloatArray, fq: FloatArray, rev: FloatArray, vx: FloatArray,
                 vy: FloatArray, seg: IntArray, m: int, teeth: float, kx1: float, kx2: float,
                 ky1: float, ky2: float, known_x: bool, lam: float, sig2: float, i_p: float,
                 fb: float, min_force: float, force: FloatArray, window: BoolArray,
                 scale: FloatArray, cs_p: FloatArray, cs_b: FloatArray, cs_q: FloatArray
                 ) -> None:
    """Per sample of the concatenated runs (restarting every running sum and the forgetting
    at each run start seg[r]), module doc::

        F_p,m, B, F_q,m  trailing means over m samples (expanding before m)
        window = age >= m - 1 and |F_p,m| > F_min
        c = |v| / (z max(rev, 1e-12)),  (cos, sin) alpha = (vx, vy) / |v|  ((1, 0) at rest)
        g = R(alpha) (c k1 + k2),  B = trailing mean of the running axis' component
        EW(x)[n] = (1 - lam) x[n] + lam EW[n-1]   of window B^2 and window B F_p,m
        s = (I_d q + I_p) / (I_d + I_p),  q = EW(B F) / EW(B^2),  I_d = EW(B^2) / sigma_F^2
        F_q = clip(s g_q, F_q,m - F_B, F_q,m + F_B) + (F_q - F_q,m)   (0 outside the window)

    The operations and their order are those of the array formulation (tests/drive/
    test_fast_paths.py compares against it); the outputs are allocated by numpy."""
    n = fp.shape[0]
    b0 = 1.0 - lam
    r = 0
    a = 0
    acc_p = acc_b = acc_q = 0.0
    z_bb = z_bf = 0.0
    for i in range(n):
        if r < seg.shape[0] and i == seg[r]:
            a = i
            acc_p = acc_b = acc_q = 0.0
            z_bb = z_bf = 0.0
            r += 1
        k = i - a
        acc_p += fp[i]
        cs_p[i] = acc_p
        fpm = (acc_p - cs_p[i - m]) / m if k >= m else acc_p / (k + 1)
        win = k >= m - 1 and abs(fpm) > min_force
        h = math.hypot(vx[i], vy[i])
        c = h / (teeth * max(rev[i], 1e-12))
        if h > 0:
            ca = vx[i] / h
            sa = vy[i] / h
        else:
            ca = 1.0
            sa = 0.0
        fx = c * kx1 + kx2
        fy = c * ky1 + ky2
        gx = fx * ca - fy * sa
        gy = fx * sa + fy * ca
        own = gx if known_x else gy
        other = gy if known_x else gx
        acc_b += own
        cs_b[i] = acc_b
        b = (acc_b - cs_b[i - m]) / m if k >= m else acc_b / (k + 1)
        wf = 1.0 if win else 0.0
        ew_bb = ((wf * b) * b) * b0 + z_bb
        z_bb = lam * ew_bb
        ew_bf = ((wf * b) * fpm) * b0 + z_bf
        z_bf = lam * ew_bf
        i_d = ew_bb / sig2
        q = ew_bf / ew_bb if ew_bb > 0 else 1.0
        s = (i_d * q + i_p) / (i_d + i_p) if (i_d + i_p) > 0 else 1.0
        acc_q += fq[i]
        cs_q[i] = acc_q
        fqm = (acc_q - cs_q[i - m]) / m if k >= m else acc_q / (k + 1)
        pred = min(max(s * other, fqm - fb), fqm + fb) + (fq[i] - fqm)
        force[i] = pred if win else 0.0
        window[i] = win
        scale[i] = s
