"""Standstill: remove the torque the axis holds at rest, decided from the delayed speed SETPOINT.

At standstill the motor torque stays below breakaway at a value set by the integral part of the
speed controller and by the preceding motion and loads (seed 000 §2.1). The module subtracts an
offset on standstill samples only::

    standstill[n] = |PT1(v_set)[n]| < v_thr           (PT1: the speed loop, time constant T_n)

The decision uses the speed SETPOINT through a first-order delay representing the closed speed loop,
never the noisy actual speed (v_thr only separates "still" from the PT1's exponential tail:
0.05 mm/s = 3 mm/min by default; T_n is identified as the PT1 that best maps v_set to v_act).

Two modes, ``mode``:

- "capture" (default): at rest the process torque is what the measured torque carries beyond the
  weight and the offset it held when the axis came to rest::

      tau_p[n] = tau[n] - g - c * fade(age),   c = mean(tau - g) over the first capture_s of the run
                                                  minus the process load just before the stop

  (an expanding mean before capture_s has passed; the load before the stop is the chain's
  residual over capture_s up to the last feed-like sample (|a_set| < 100 mm/s^2), if within
  0.5 s of the stop: a load continues through the
  stop, so only the rest is held friction), i.e. the module's torque is
  ``r[n] - tau_p[n]`` (which also cancels what the motion effects predict from position noise at
  rest). c is kept for ``hold_s`` and faded linearly to 0 over ``fade_s`` (bounded memory for
  chunking, and the slow decline of the integral part). CHANGES of the torque at rest — a process
  load on a stalled, position-controlled axis — are kept. A load pushes the table through its
  presliding range and erases the held friction: the offset is scaled by
  ``clip(1 - max_{run so far} |tau - tau_stop| / B, 0, 1)``, B (``erase_nm``) the breakaway range,
  identified as the largest median |tau - g| of a settled rest of the air cut; c is clipped to +-B
  (a held friction cannot exceed it).
- "moving_average" (seed 000's method): ``mean(r[m .. n])``, m = max(n - W + 1, run start):
  removes the offset and, with it, any quasi-static process force at rest.

Why "capture" is the default: a position loop with integral action carries a static process
load in the torque even at rest; the moving average deletes it (measured on the simulator: Y in a
face-milling step with Y stalled, filtered mean deviation 95 % with the moving average, 1-2 % with
capture and erasure). A model of the held torque as the friction at the moment of sticking was
tried and is worse: the held torque depends on how the axis came to rest (presliding) and
changes after a load episode at rest. Limit: a load that starts within capture_s of the stop is
taken for held friction (up to B) until it changes by more than B.

Chunking: PT1 is an IIR filter restarted from zero state (decays to 1e-12 in ln(1e12) T_n,
<= 2.8 s); the offset reaches back hold_s + fade_s from the run start, and the load before the
stop 0.5 s + capture_s before it (capture mode), or 2W (moving average, through cumulative sums
restarted on absolute-sample blocks: bit-identical across chunkings). ``warmup_s`` is this
memory for the instance's parameters (10 s + 5 s + 0.6 s = 15.6 s by default, 50.6 s with the
former 45 s hold); the class bound ``max_warmup_s`` holds for any admissible parameters.

Speed: the per-sample work of capture mode (the erasure's running maximum is sequential per run)
and the PT1 are compiled (numba, cached on disk) with the operations of the array formulation
(tests/drive/test_fast_paths.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np
import numpy.typing as npt

from spindlewatch.drive.effects.base import BoolArray, ChainContext, FitContext, Fitted, FloatArray
from spindlewatch.drive.signals import AxisSignals, settled_rest, true_runs

IntArray = npt.NDArray[np.int64]

HOLD_S = 10.0
"""Default hold of the captured offset [s] (was 45 s). Measured (``python -m benchmarks
standstill_hold``): X/Y force accuracy on both example machines unchanged to 0.01 points from
45 s down to 10 s (5 s: gantry X +0.05 points; 2 s: +0.6), while the memory, hence the streaming
warm-up, drops from 55 s to 20 s."""


def window_sum(r: FloatArray, t: FloatArray, fs: float, W: int, m: np.ndarray) -> FloatArray:
    """sum(r[m[n] .. n]) for every n, with n - m[n] < W, reproducible across chunkings.

    Cumulative sums restart at blocks of W samples anchored at the ABSOLUTE sample number
    round(t*fs), so a chunk that starts >= 2W samples earlier sums exactly the same numbers in the
    same order as the whole trace (bit-identical), and rounding never grows with trace length.
    """
    n = r.shape[0]
    k0 = round(float(t[0]) * fs)
    pad = k0 % W
    nb = -(-(n + pad) // W)
    buf = np.zeros(nb * W)
    buf[pad:pad + n] = r
    csl = np.cumsum(buf.reshape(nb, W), axis=1)
    tot = csl[:, -1]
    flat = csl.reshape(-1)
    idx = np.arange(n) + pad
    mm = m + pad
    bn, bm = idx // W, mm // W
    before_m = np.where(mm % W == 0, 0.0, flat[np.maximum(mm - 1, 0)])
    same = bn == bm
    out = np.where(same, flat[idx] - before_m, tot[bm] - before_m + flat[idx])
    return np.asarray(out, dtype=np.float64)


@numba.njit(cache=True, nogil=True)
def _capture_offsets(out: FloatArray, resid: FloatArray, tau: FloatArray, s0: IntArray,
                     e0: IntArray, cum: FloatArray, captured_run: FloatArray,
                     load_run: FloatArray, held_run: FloatArray, D: int, C: int, hold_n: float,
                     fade_n: float, erase: float, clip_held: bool, erasable: bool) -> None:
    """Capture-mode output on the standstill samples of every run r = [s0[r], e0[r]) (module
    doc), age = n - s0[r] [samples]::

        held = tau - L_r (age < D);  cum_r[q] / (q + 1) - L_r (age < D + C, q = age - D);
               held_run_r otherwise;  clipped to +-B
        fade = clip(1 - (age - hold_n) / fade_n, 0, 1) * clip(1 - max_{run so far} dev / B, 0, 1)
        dev  = 0 (age < D + C), |tau - captured_run_r| otherwise
        out[n] = resid[n] - (tau[n] - held * fade)

    Sequential over each run (the running maximum), hence compiled; the same floating-point
    operations as the array formulation it replaced (tests/drive/test_fast_paths.py)."""
    for r in range(s0.shape[0]):
        a = s0[r]
        runmax = 0.0
        for i in range(a, e0[r]):
            age = i - a
            if age < D:
                held = tau[i] - load_run[r]
            elif age < D + C:
                q = min(max(age - D, 0), C - 1)
                held = cum[r, q] / (q + 1) - load_run[r]
            else:
                held = held_run[r]
            if clip_held:
                held = min(max(held, -erase), erase)
            fade = min(max(1.0 - (age - hold_n) / fade_n, 0.0), 1.0)
            if erasable:
                if age >= D + C:
                    runmax = max(runmax, abs(tau[i] - captured_run[r]))
                fade = fade * min(max(1.0 - runmax / erase, 0.0), 1.0)
            out[i] = resid[i] - (tau[i] - held * fade)


@numba.njit(cache=True, nogil=True)
def _first_order(x: FloatArray, b0: float, p: float, y: FloatArray) -> FloatArray:
    """y[n] = b0 x[n] + p y[n-1], y[-1] = 0: the operations of scipy's lfilter([b0], [1, -p])
    (direct form II transposed: y = x b0 + z, z = x 0 - y (-p)), bit for bit; y: the output,
    allocated by numpy (huge pages)."""
    z = 0.0
    for i in range(x.shape[0]):
        yi = x[i] * b0 + z
        y[i] = yi
        z = p * yi
    return y


@numba.njit(cache=True, nogil=True)
def _first_order_below(x: FloatArray, b0: float, p: float, thr: float, out: BoolArray) -> None:
    """out[n] = |y[n]| < thr for y = :func:`_first_order` (same recursion, y not stored)."""
    z = 0.0
    for i in range(x.shape[0]):
        yi = x[i] * b0 + z
        out[i] = abs(yi) < thr
        z = p * yi


def pt1(x: FloatArray, time_constant_s: float, fs: float) -> FloatArray:
    """First-order delay y' = (x - y)/T_n, exact discretisation (step invariant), zero state:
    y[n] = (1 - p) x[n] + p y[n-1], p = exp(-1 / (fs T_n))."""
    p = math.exp(-1.0 / (fs * time_constant_s))
    x = np.ascontiguousarray(x, dtype=np.float64)
    return _first_order(x, 1.0 - p, p, np.empty_like(x))


@dataclass(frozen=True)
class StandstillParams:
    """speed_loop_time_constant_s : T_n [s] (<= 0.1); threshold_mm_s : v_thr [mm/s];
    mode : "capture" | "moving_average"; capture_delay_s, capture_s, hold_s, fade_s [s]
    (capture mode, sum <= 52 s); window_s : W/fs [s] (moving-average mode, <= 1 s);
    erase_nm : torque excursion [N*m] at rest that erases the held offset (inf: never).
    """

    name: ClassVar[str] = "standstill"
    max_warmup_s: ClassVar[float] = 2.8 + 52.0
    """Class-level bound on :attr:`warmup_s` [s] for any admissible parameters (T_n <= 0.1 s:
    PT1 settles in 27.7 T_n <= 2.8 s; capture_delay_s + capture_s + hold_s + fade_s <= 52 s)."""

    speed_loop_time_constant_s: float = 0.01
    threshold_mm_s: float = 0.05
    mode: str = "capture"
    capture_s: float = 0.1
    capture_delay_s: float = 0.0
    hold_s: float = HOLD_S
    fade_s: float = 5.0
    window_s: float = 0.5
    erase_nm: float = math.inf

    @property
    def warmup_s(self) -> float:
        """Memory of THIS parameter set [s] (<= ``max_warmup_s``), module doc "Chunking".

        L = ln(1e12) T_n: the zero-state PT1 of a chunk agrees with the whole trace's to 1e-12
        after L, so runs start at the same sample once L has passed. Capture mode: the offset at
        age alpha of a run needs the run start, the capture window (after it) and the load
        before the stop (the residual over 0.5 s + capture_s before it); from alpha >=
        hold_s + fade_s on fade = 0 and the output is r[n] - tau[n]::

            memory = hold_s + fade_s + max(L, 0.5 + capture_s)

        Moving-average mode: L + 2 W (window_sum is bit-identical from 2 W on)."""
        settle = math.log(1e12) * self.speed_loop_time_constant_s
        if self.mode == "moving_average":
            return settle + 2.0 * min(self.window_s, 1.0)
        return self.hold_s + self.fade_s + max(settle, 0.5 + self.capture_s)

    def mask(self, sig: AxisSignals) -> BoolArray:
        """True where the axis is at standstill (delayed speed setpoint below v_thr)."""
        p = math.exp(-1.0 / (sig.fs * self.speed_loop_time_constant_s))
        out = np.empty(sig.n, np.bool_)
        _first_order_below(np.ascontiguousarray(sig.v_set, dtype=np.float64), 1.0 - p, p,
                           float(self.threshold_mm_s), out)
        return out

    def predict(self, sig: AxisSignals, ctx: ChainContext | None = None) -> FloatArray:
        """Offset [N*m] subtracted on standstill samples (0 when moving), module doc."""
        if ctx is None:
            raise ValueError("standstill needs the chain's running residual (ChainContext)")
        if self.mode not in ("capture", "moving_average"):
            raise ValueError(f"standstill mode {self.mode!r}: use 'capture' or 'moving_average'")
        if self.capture_delay_s + self.capture_s + self.hold_s + self.fade_s > 52.0:
            raise ValueError("standstill capture_s + hold_s + fade_s must be <= 52 s (memory)")
        if self.warmup_s > self.max_warmup_s:
            raise ValueError(f"standstill memory {self.warmup_s:.3g} s exceeds its bound "
                             f"{self.max_warmup_s} s: speed_loop_time_constant_s must be <= 0.1 s")
        st = self.mask(sig)
        n = sig.n
        out = np.zeros(n)
        if not st.any():
            return out
        starts = st & ~np.concatenate([[False], st[:-1]])
        fs = sig.fs
        if self.mode == "moving_average":
            idx = np.arange(n)
            run_start = np.maximum.accumulate(np.where(starts, idx, 0))
            r = np.where(st, ctx.residual, 0.0)
            W = max(round(min(self.window_s, 1.0) * fs), 1)
            m = np.maximum(idx - W + 1, run_start)
            out[st] = (window_sum(r, sig.t, fs, W, m) / (idx + 1 - m))[st]
            return out
        g = ctx.components.get("gravity")
        tau = sig.torque_nm if g is None else sig.torque_nm - g
        C = max(round(self.capture_s * fs), 1)
        # per run (runs are few): small gathers of C samples, summed in a fixed order, so chunks
        # that contain the run start reproduce the whole-trace numbers bit for bit
        s0 = np.flatnonzero(starts)
        e0 = np.flatnonzero(st & ~np.concatenate([st[1:], [False]])) + 1  # run ends (excl.)
        D = max(round(self.capture_delay_s * fs), 0)
        k = np.arange(C)
        M0 = s0[:, None] + D + k[None, :]
        M = np.minimum(M0, n - 1)
        inrun = e0[:, None] > M0
        cum = np.cumsum(np.where(inrun, tau[M], 0.0), axis=1)
        full = np.clip(e0 - s0 - D, 0, C)
        captured_run = cum[np.arange(s0.size), np.maximum(full, 1) - 1] / np.maximum(full, 1)
        # process load just before the stop (continuity of the load through the stop): the
        # chain's residual over capture_s up to the last feed-like sample before the run
        # (|a_set| < 100 mm/s^2: contour and reversal motion yes, the ramps of rapids, which
        # carry inertia errors, no), if that is within 0.5 s of the stop (else no load)
        # (searched only in the 0.5 s before each run start: a farther one means no load)
        def moving(i: np.ndarray) -> BoolArray:
            return np.asarray((np.abs(sig.v_set[i]) > 1e-9) & (np.abs(sig.a_set[i]) < 100.0))

        Wn = max(math.floor(0.5 * fs), 1)  # s0 - j <= 0.5 fs  <=>  s0 - 1 - j < floor(0.5 fs)
        back = s0[:, None] - 1 - np.arange(Wn)[None, :]
        mvw = (back >= 0) & moving(np.maximum(back, 0))
        j = np.where(mvw.any(axis=1), s0 - 1 - np.argmax(mvw, axis=1), -1)
        J = j[:, None] - k[None, :]
        Jc = np.maximum(J, 0)
        use = (J >= 0) & moving(Jc)
        cnt = use.sum(axis=1)
        sums = np.where(use, ctx.residual[Jc], 0.0).sum(axis=1)
        ok = (j >= 0) & (cnt > 0) & (s0 - j <= 0.5 * fs)
        load_run = np.where(ok, sums / np.maximum(cnt, 1), 0.0)
        held_run = captured_run - load_run
        if math.isfinite(self.erase_nm):
            # a held friction cannot exceed the breakaway range
            held_run = np.clip(held_run, -self.erase_nm, self.erase_nm)
        # per standstill sample: one pass per run (the running max of the erasure is sequential)
        erase = float(self.erase_nm)
        _capture_offsets(out, np.ascontiguousarray(ctx.residual, dtype=np.float64),
                         np.ascontiguousarray(tau, dtype=np.float64), s0, e0, cum, captured_run,
                         load_run, held_run, D, C, float(self.hold_s * fs),
                         float(max(self.fade_s * fs, 1.0)), erase, math.isfinite(erase),
                         math.isfinite(erase) and erase > 0)
        return out


def _pt1_runs(sig: AxisSignals, T: float, thr: float) -> list[tuple[int, int]]:
    """(start, stop) of the standstill runs the PT1 decision gives."""
    starts, stops = true_runs(np.abs(pt1(sig.v_set, T, sig.fs)) < thr)
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def fit_standstill(sig: AxisSignals, target: FloatArray, fctx: FitContext) -> Fitted:
    """T_n from the speed tracking (grid 2..100 ms); the other fields from ``fctx.options``
    (names and defaults of :class:`StandstillParams`)."""
    moving_any = np.abs(sig.v_set) > 1e-9
    grid = np.geomspace(0.002, 0.1, 30)
    errs = [float(np.mean((pt1(sig.v_set, float(T), sig.fs) - sig.v_act) ** 2)) for T in grid]
    T = float(grid[int(np.argmin(errs))])
    o = fctx.options
    notes: list[str] = []
    # breakaway range: the typical torque the axis holds at a settled rest in the air cut
    g = fctx.components.get("gravity")
    rest = settled_rest(sig.v_set, sig.fs, 0.2)
    held_tau = sig.torque_nm - (0.0 if g is None else g)
    # per settled rest run its median held torque; B = the largest held (a run counts once,
    # however long it lasts)
    per_run = [float(np.median(held_tau[a:b])) for a, b in zip(*true_runs(rest), strict=True)
               if b - a >= 5]
    if per_run:
        erase = max(abs(h) for h in per_run)
    else:
        erase = math.inf
        notes.append(f"no settled rest on {fctx.axis.upper()}: the held offset is never erased "
                     "by load (breakaway range unknown)")
    # settling of the held torque after a stop: the smallest delay after which the capture
    # window's mean is within 5 % of B of the run's final value (air-cut rests >= 0.8 s)
    cap = float(o.get("capture_s", 0.1))
    delay = 0.0
    if "capture_delay_s" in o:
        delay = float(o["capture_delay_s"])
    elif per_run and math.isfinite(erase) and erase > 0:
        Cn = max(round(cap * sig.fs), 1)
        st_runs = _pt1_runs(sig, T, float(o.get("threshold_mm_s", 0.05)))
        cands = np.arange(0.0, 0.61, 0.04)
        for dly in cands:
            Dn = round(dly * sig.fs)
            errs = []
            for a, b in st_runs:
                if b - a < Dn + Cn + round(0.3 * sig.fs):
                    continue
                final = float(np.median(held_tau[b - round(0.2 * sig.fs):b]))
                errs.append(abs(float(np.mean(held_tau[a + Dn:a + Dn + Cn])) - final))
            if errs and float(np.median(errs)) <= 0.05 * erase:
                delay = float(dly)
                break
        else:
            delay = float(cands[-1])
    p = StandstillParams(T, float(o.get("threshold_mm_s", 0.05)), str(o.get("mode", "capture")),
                         cap, delay, float(o.get("hold_s", HOLD_S)),
                         float(o.get("fade_s", 5.0)), float(o.get("window_s", 0.5)),
                         float(o.get("erase_nm", erase)))
    st = p.mask(sig)
    if not (~moving_any).any():
        notes.append(f"no standstill on {fctx.axis.upper()} in the trace")
    return Fitted(p, {"speed_loop_time_constant_s": T, "standstill_fraction": float(st.mean()),
                      "erase_nm": p.erase_nm, "capture_delay_s": p.capture_delay_s}, notes)
