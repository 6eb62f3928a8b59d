"""Friction torque: Coulomb + Stribeck + viscous (seed 001 eq. 6) plus a position-dependent term.

Model, with v the actual axis speed [mm/s] and x the actual position [mm]::

    tau_f = s(v) * (c1 + c2 * exp(-|v| / v_s) + g(x)) + c4 * v        [N*m at the motor]

- seed 001 eq. 6: mu(v) = sgn(v) (c1 + c2 exp(-c3 |v|)) + c4 v, here with c3 = 1/v_s and the
  friction expressed directly as motor torque (the normal force of light cuts is constant, seed 001:
  "reduces to Coulomb for light machining < 1 kN").
- g(x): a piecewise-linear, smooth, zero-mean position dependence (kept only where it lowers
  the residual by >= 5 %) of the friction level (seed 000
  §2.1: "in the case of linear axes, may be extended by a position-dependent term"), e.g. a guide or
  screw preload that varies along the travel.
- s(v) = tanh(v / v_eps): the sign function, smoothed over the speed noise v_eps of the actual
  speed at standstill (identified: 3x its standard deviation), so that position noise at rest does
  not toggle the Coulomb term; a rest without a single quantum step (a load standing in a
  backlash gap) gives the speed resolution q fs instead (:func:`sign_speed_from_noise`).

Identification: least squares on the moving samples of an air cut, linear in (c1, c2, c4, g) for a
fixed v_s, v_s by a log grid and a bounded scalar refinement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np
from scipy.optimize import minimize_scalar

from spindlewatch.drive.effects.base import (
    ChainContext,
    FitContext,
    Fitted,
    FloatArray,
    lstsq,
    rms,
)
from spindlewatch.drive.signals import AxisSignals, settled_rest

MM_S_PER_M_MIN = 1000.0 / 60.0


@dataclass(frozen=True)
class FrictionParams:
    """Fitted friction (symbols as in the module doc).

    coulomb_nm : c1 [N*m]; stribeck_nm : c2 [N*m]; stribeck_speed_mm_s : v_s = 1/c3 [mm/s]
    viscous_nm_s_per_mm : c4 [N*m per mm/s]; sign_speed_mm_s : v_eps [mm/s]
    pos_knots_mm, pos_values_nm : knots and values of g(x) (empty: no position term)
    """

    name: ClassVar[str] = "friction"
    warmup_s: ClassVar[float] = 0.0

    coulomb_nm: float
    stribeck_nm: float = 0.0
    stribeck_speed_mm_s: float = 1.0
    viscous_nm_s_per_mm: float = 0.0
    sign_speed_mm_s: float = 1e-3
    pos_knots_mm: tuple[float, ...] = ()
    pos_values_nm: tuple[float, ...] = ()

    def curve(self, v: FloatArray) -> FloatArray:
        """Speed-dependent part only (no position term) at axis speed ``v`` [mm/s] -> [N*m]."""
        v1 = np.atleast_1d(np.asarray(v, dtype=np.float64))
        return self._curve(v1, self._sign(v1)).reshape(np.shape(v))

    def _sign(self, v: FloatArray) -> FloatArray:
        """s(v) = tanh(v / v_eps) [-]."""
        s = np.divide(v, self.sign_speed_mm_s)
        return np.asarray(np.tanh(s, out=s), dtype=np.float64)

    def _curve(self, v: FloatArray, s: FloatArray, g: FloatArray | None = None) -> FloatArray:
        """c1 s + c4 v + c2 s exp(-|v| / v_s) [+ s g] with s = s(v) given: exp and tanh by
        numpy (vectorised), the algebra fused in one compiled pass with the operations and
        their order of the plain formula, so the same numbers."""
        if self.stribeck_nm != 0.0:
            e = _neg_abs_over(v, self.stribeck_speed_mm_s, np.empty_like(v))
            np.exp(e, out=e)
        else:
            e = np.zeros(0)
        gg = np.zeros(0) if g is None else np.ascontiguousarray(g, dtype=np.float64)
        return _combine(v, s, e, gg, self.coulomb_nm, self.viscous_nm_s_per_mm,
                        self.stribeck_nm, self.stribeck_nm != 0.0, g is not None,
                        np.empty_like(v))

    def predict(self, sig: AxisSignals, ctx: ChainContext | None = None) -> FloatArray:
        """Friction torque [N*m] from the actual speed and position."""
        v = np.ascontiguousarray(sig.v_act, dtype=np.float64)
        s = self._sign(v)
        g = (np.interp(sig.pos_mm, self.pos_knots_mm, self.pos_values_nm)
             if self.pos_knots_mm else None)
        return self._curve(v, s, g)


@numba.njit(cache=True, nogil=True)
def _neg_abs_over(v: FloatArray, vs: float, out: FloatArray) -> FloatArray:
    """out = -|v| / v_s per sample (out allocated by numpy: huge pages)."""
    for i in range(v.shape[0]):
        out[i] = -abs(v[i]) / vs
    return out


@numba.njit(cache=True, nogil=True)
def _combine(v: FloatArray, s: FloatArray, e: FloatArray, g: FloatArray, c1: float, c4: float,
             c2: float, stribeck: bool, pos: bool, out: FloatArray) -> FloatArray:
    """out = ((s c1 + v c4) + (s c2) e) + s g per sample (terms present as flagged)."""
    for i in range(v.shape[0]):
        o = s[i] * c1 + v[i] * c4
        if stribeck:
            o += (s[i] * c2) * e[i]
        if pos:
            o += s[i] * g[i]
        out[i] = o
    return out


def _hat_basis(x: FloatArray, knots: FloatArray) -> FloatArray:
    """(n, k) matrix of piecewise-linear hat functions on ``knots`` (clamped outside)."""
    k = knots.shape[0]
    xc = np.clip(x, knots[0], knots[-1])
    j = np.clip(np.searchsorted(knots, xc, side="right") - 1, 0, k - 2)
    w = (xc - knots[j]) / (knots[j + 1] - knots[j])
    B = np.zeros((x.shape[0], k))
    rows = np.arange(x.shape[0])
    B[rows, j] = 1.0 - w
    B[rows, j + 1] = w
    return B


def _settled_constant_speed(sig: AxisSignals, settle_s: float) -> np.ndarray:
    """True where the speed setpoint has been constant (|a_set| < 1 mm/s^2) for settle_s [s]."""
    c = np.abs(sig.a_set) < 1.0
    idx = np.arange(sig.n)
    starts = c & ~np.concatenate([[False], c[:-1]])
    run_start = np.maximum.accumulate(np.where(starts, idx, 0))
    return np.asarray(c & (idx - run_start >= int(settle_s * sig.fs)))


def position_quantum(pos_mm: FloatArray) -> float:
    """Quantum q [mm] of a recorded position, 0.0 if the positions are not quantised.

    q is the smallest non-zero increment |x[n] - x[n-1]| that RECURS (>= 3 increments within
    0.1 % of it; a single odd step, e.g. a float round-off of a resampled trace, is not a
    quantum), accepted only if >= 99 % of all non-zero increments are integer multiples of it
    (within 0.01 q), and only if two neighbouring multiples k q, (k+1) q both recur (the step is
    the spacing of the increments, not just a common divisor). Increments below 1e-9 of the
    position magnitude are float noise (x = k q in float64 differs from its grid by ~1e-16 |x|)
    and count as zero. Continuous
    (float) positions fail the multiple test (their fractional parts are spread) -> 0.0.
    """
    x = np.asarray(pos_mm, dtype=np.float64)
    if x.shape[0] < 3:
        return 0.0
    dx = np.abs(np.diff(x))
    scale = float(np.max(np.abs(x)))
    nz = np.sort(dx[dx > 1e-9 * max(scale, 1.0)])
    if nz.shape[0] < 3:
        return 0.0
    # number of increments within [nz_i, nz_i (1 + 1e-3)] for every i; the first with >= 3
    cnt = np.searchsorted(nz, nz * (1.0 + 1e-3), side="right") - np.arange(nz.shape[0])
    rec = np.flatnonzero(cnt >= 3)
    if rec.size == 0:
        return 0.0
    i = int(rec[0])
    q = float(np.median(nz[i:i + int(cnt[i])]))
    r = nz / q
    if float(np.mean(np.abs(r - np.round(r)) <= 0.01)) < 0.99:
        return 0.0
    # a quantiser shows its step as the SPACING of the increments: a true increment between
    # k q and (k+1) q reads as both, so two neighbouring multiples recur (>= 3 each). A
    # noise-free synthetic line at a few constant speeds has one increment per speed, all
    # multiples of a common divisor (e.g. 0.002, 0.008, 0.032 mm) that is no resolution
    k, cnt_k = np.unique(np.round(r).astype(np.int64), return_counts=True)
    k = k[cnt_k >= 3]
    if not bool(np.any(np.diff(k) == 1)):
        return 0.0
    return q


def sign_speed_from_noise(sig: AxisSignals) -> float:
    """v_eps [mm/s] of the friction sign s(v) = tanh(v / v_eps): the speed below which the
    direction of motion is not resolved by the actual-speed signal.

    With R = settled_rest(v_set) (the setpoint at rest for >= 0.25 s), q the position quantum
    (:func:`position_quantum`, [mm]) and fs [Hz]::

        v_eps = max(3 sigma_rest, 1e-3)   if the load moved by >= 1 quantum somewhere in R
        v_eps = max(q fs, 1e-3)           if it never did (or R holds < 20 samples)

    - sigma_rest [mm/s]: std of the actual speed on R, the speed jitter of a standstill under
      position control; 3 sigma so that this jitter does not toggle the Coulomb term.
    - q fs [mm/s]: the speed resolution of the differenced position (v = Delta x fs takes only
      the values k q fs). A rest that reads exactly constant says only that the jitter is below
      one quantum per sample, not that it is zero: the load of an axis with BACKLASH stands
      still in the gap at rest (decoupled from the dithering motor), sigma_rest is 0 there and
      v_eps collapsed to 1e-3 (clean plant ~0.05 mm/s), so the friction sign jumped on
      single-quantum steps. Rests that do show quantum steps keep the measured 3 sigma (even
      below q fs: the rare steps are the measurement), so coupled axes are unchanged.
    - 1e-3 mm/s: the floor for unquantised (float) positions (q = 0), as before.
    """
    q = position_quantum(sig.pos_mm)
    resolution = max(q * sig.fs, 1e-3) if q > 0.0 else 1e-3
    rest = settled_rest(sig.v_set, sig.fs)
    if int(rest.sum()) < 20:
        return resolution
    v_rest = sig.v_act[rest]
    if q > 0.0 and not bool(np.any(np.abs(v_rest) >= 0.5 * q * sig.fs)):
        return resolution
    return max(3.0 * float(np.std(v_rest)), 1e-3)


def fit_friction(sig: AxisSignals, target: FloatArray, fctx: FitContext) -> Fitted:
    """Fit :class:`FrictionParams` to ``target`` torque [N*m] on the moving samples.

    Options (``fctx.options``): ``position_dependent`` (bool, default True for linear axes),
    ``n_knots`` (int, default 12), ``stribeck`` (bool, default True), ``sign_speed_mm_s``
    (float > 0 [mm/s], default None: :func:`sign_speed_from_noise`): a sign width v_eps
    determined elsewhere, e.g. profiled on the residual by the diagnosis' backlash module, which
    models the reversal region where s(v) acts (opt-in; the default is unchanged).
    Notes name what the trace did not cover (low-speed or high-speed constant-velocity motion,
    position range).
    """
    opts = fctx.options
    notes: list[str] = []
    v_given = opts.get("sign_speed_mm_s")
    if v_given is not None and not (math.isfinite(float(v_given)) and float(v_given) > 0.0):
        raise ValueError(f"axis {fctx.axis}: friction option sign_speed_mm_s = {v_given!r}; "
                         "give a finite sign width > 0 mm/s or leave it out (estimated from "
                         "the standstill speed noise)")
    v_eps = float(v_given) if v_given is not None else sign_speed_from_noise(sig)
    v = sig.v_act
    usable = np.ones(sig.n, bool) if fctx.usable is None else fctx.usable
    moving = usable & (np.abs(v) > 3.0 * v_eps) & (np.abs(sig.v_set) > 1e-9)
    # prefer settled constant-velocity samples (the setpoint speed constant for >= 0.1 s: loop
    # transients, inertia errors and the speed lag of the causal difference are gone there);
    # a trace without them (e.g. only circles) falls back to the low-acceleration samples
    const_run = _settled_constant_speed(sig, 0.1)
    a_abs = np.abs(sig.a_set)
    calm = moving & (a_abs <= 0.1 * float(a_abs[moving].max() if moving.any() else 0.0))
    if int((moving & const_run).sum()) >= 200:
        moving = moving & const_run
    elif int(calm.sum()) >= 0.3 * int(moving.sum()) and int(calm.sum()) >= 50:
        notes.append(f"few constant-velocity segments on {fctx.axis.upper()}: friction fitted on "
                     "low-acceleration samples")
        moving = calm
    n_mov = int(moving.sum())
    if n_mov < 50:
        raise ValueError(f"axis {fctx.axis}: only {n_mov} moving samples; friction needs an air "
                         "cut with constant-velocity moves in both directions")
    vm, ym, xm = v[moving], target[moving], sig.pos_mm[moving]
    s = np.tanh(vm / v_eps)
    av = np.abs(vm)
    # constant-velocity coverage (|a_set| small) for the notes
    const = moving & (np.abs(sig.a_set) < 1.0)
    vc = np.abs(sig.v_set[const])
    axis = fctx.axis.upper()
    for sgn, word in ((1.0, "positive"), (-1.0, "negative")):
        if int(np.sum(np.sign(sig.v_set[const]) == sgn)) < 20:
            notes.append(f"no constant-velocity motion in the {word} direction on {axis}: "
                         "Coulomb/Stribeck asymmetry cannot be checked")
    vmax_const = float(vc.max()) if vc.size else 0.0
    if vmax_const < 5.0 * MM_S_PER_M_MIN:
        notes.append(f"no constant-velocity segment above 5 m/min on {axis} (highest "
                     f"{vmax_const / MM_S_PER_M_MIN:.2f} m/min): Stribeck tail / viscous term "
                     "extrapolated beyond it")

    use_pos = bool(opts.get("position_dependent", True))
    knots = np.empty(0)
    span = float(np.ptp(xm)) if xm.size else 0.0
    if use_pos:
        if span < 20.0:
            notes.append(f"travel on {axis} spans only {span:.1f} mm: position-dependent friction "
                         "unidentified")
            use_pos = False
        else:
            n_knots = int(opts.get("n_knots", 12))
            knots = np.linspace(float(xm.min()), float(xm.max()), n_knots)
    B = _hat_basis(xm, knots) * s[:, None] if use_pos else np.zeros((n_mov, 0))
    nk = B.shape[1]
    # smoothness (2nd difference) and zero-mean rows for g, scaled to the data
    if nk:
        lam = 0.05 * math.sqrt(n_mov / nk)
        D = np.diff(np.eye(nk), 2, axis=0) * lam
        M = np.ones((1, nk)) * lam * 10.0 / nk
        pen = np.vstack([D, M])
    else:
        pen = np.zeros((0, 0))

    def solve(vs: float | None) -> tuple[float, FloatArray]:
        cols = [s, vm]
        if vs is not None:
            cols.append(s * np.exp(-av / vs))
        A = np.column_stack([*cols, B]) if nk else np.column_stack(cols)
        yy = ym
        if nk:
            P = np.zeros((pen.shape[0], A.shape[1]))
            P[:, len(cols):] = pen
            A = np.vstack([A, P])
            yy = np.concatenate([ym, np.zeros(pen.shape[0])])
        c = lstsq(A, yy)
        r = A @ c - yy
        return float(r @ r), c

    sse0, c0 = solve(None)
    best: tuple[float, FloatArray, float | None] = (sse0, c0, None)
    want_stribeck = bool(opts.get("stribeck", True))
    low = av[np.abs(sig.a_set[moving]) < 1.0]
    if want_stribeck:
        grid = np.geomspace(0.05, 100.0, 25)
        sses = [solve(float(g))[0] for g in grid]
        i = int(np.argmin(sses))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        res = minimize_scalar(lambda lv: solve(float(np.exp(lv)))[0],
                              bounds=(math.log(lo), math.log(hi)), method="bounded",
                              options={"xatol": 1e-4})
        vs = float(np.exp(res.x))
        sse, c = solve(vs)
        # keep the hump only if it is physical (c2 > 0) and reduces the error by >= 1 %
        if c[2] > 0.0 and sse < 0.99 * sse0:
            best = (sse, c, vs)
            if low.size and float(np.min(low)) > vs:
                notes.append(f"no constant-velocity motion on {axis} below the Stribeck speed "
                             f"{vs:.2f} mm/s: the hump height is extrapolated")
        else:
            notes.append(f"no Stribeck hump identifiable on {axis} (lowest constant speed "
                         f"{float(np.min(low)) if low.size else float('nan'):.2f} mm/s): "
                         "Coulomb + viscous only")
    _, c, vs_best = best
    ncol = 2 if vs_best is None else 3
    g = c[ncol:]
    params = FrictionParams(
        coulomb_nm=float(c[0]),
        stribeck_nm=float(c[2]) if vs_best is not None else 0.0,
        stribeck_speed_mm_s=float(vs_best) if vs_best is not None else 1.0,
        viscous_nm_s_per_mm=float(c[1]),
        sign_speed_mm_s=v_eps,
        pos_knots_mm=tuple(float(k) for k in knots) if nk else (),
        pos_values_nm=tuple(float(x) for x in g) if nk else (),
    )
    pred = params.predict(sig)[moving]
    q = {"rms_before_nm": rms(ym), "rms_after_nm": rms(ym - pred), "n_samples": float(n_mov),
         "max_const_speed_mm_s": vmax_const}
    if nk:
        without = FrictionParams(params.coulomb_nm, params.stribeck_nm, params.stribeck_speed_mm_s,
                                 params.viscous_nm_s_per_mm, v_eps)
        r_without = rms(ym - without.predict(sig)[moving])
        q["rms_without_position_term_nm"] = r_without
        if r_without < 1.05 * q["rms_after_nm"]:
            params = without
            q["rms_after_nm"] = r_without
            notes.append(f"position-dependent friction on {axis} below 5 % of the residual: "
                         "left out")
    return Fitted(params, q, notes)
