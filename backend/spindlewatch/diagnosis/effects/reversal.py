"""Reversal hysteresis: backlash (lost motion in the transmission) or pre-sliding at a direction
change, as torque at the motor [N*m].

Two physical structures; the fit takes the one with the lower information criterion.

**backlash** (``mode = "backlash"``). With the position loop closed on the MOTOR encoder and the
trace's position measured on the LOAD (the simulator's and most machines' indirect measurement),
a reversal of the setpoint makes the motor cross the gap of width b while the load stands still:
the spring force through the nut is zero, so the motor torque is its own friction (and its own
inertia) only, ``tau = T_fm s_dir + J_m r a``. The basic model predicts the axis friction from the
LOAD speed, which is zero there: the gap shows as a box ``A s_dir`` over the gap traversal, A the
motor-side friction the gap exposes. The box is located on the trace itself: from the setpoint
reversal until the measured load has moved ``still_um`` in the new direction (the contact).
At the contact the motor side hits the standing load at the drive's speed v_c: the load's
momentum m v_c comes through the nut as a short impulse the speed loop answers (a torque spike of
about kp * dw, dw the speed the motor loses sharing its momentum with the load, then the
integrator's and the position loop's make-up). The loop is linear, so the torque is the contact
speed times an impulse response h(tau) of the closed loop, tau the time since the contact::

    tau_H = G(n) (A sgn(v_set) + r_m (J_g a_m[n] + J_l (a_m[n] - a_m[n-1])))
            + v_c h(tau_n),   h(tau) = sum_m h_m phi_m(tau)                            [N*m]

G the gap phase; v_c the contact speed: the drive's speed at the contact, v_m(t_c) = G(s) v_set
(the closed-loop model speed of the basic inertia module; with motor-side feedback the motor
follows the setpoint through the same G). In a catch at constant speed v_m = v_set; in a catch
during the acceleration (every reversal of a milling program) v_m < v_set, and the basic term
J a_m has already delivered J r v_m of the load's momentum, which the gap-phase term J_g a_m
takes back: with the setpoint speed the impulse v_c h was 2-4x too large there and cost 3-9 %
of the 1 Hz milling-force error. a_m the closed-loop model acceleration of the basic inertia module
(drive.effects.inertia: the setpoint acceleration through G(s), identified from the same speed
tracking, so the same a_m), r_m = 2 pi i / p [rad/mm]: the basic module's a_m is the LOAD's
speed response (identified from the load-side position), and in the gap the load stands still,
so the basic inertia torque J a_m is not there: J_g ~ -J of the basic module (J_l the same for
its lead term; the motor's own J_m a_set falls into the acceleration phases, not fitted);
phi_m piecewise-linear hats on the knots ``impact_knots_ms`` (0 ... 40 ms, the
loop's answer is over within ~2 integral times), h_m [N*m per mm/s] fitted linearly. The contact
falls between two samples: tau_n = k T + tau_c, tau_c = delta / |v_set| from the load travel
delta in the sample interval of the contact (the trace resolves the 1-4 ms spike only through
this sub-sample timing). The impulse ``I = integral h dtau`` [N*m*s per mm/s] times the
force-per-torque k_F is the mass the catch accelerates, reported as ``impact_mass_kg`` (about
the load mass when the catch is rigid). Outside G and the impact window the effect is zero.
Evidence reported besides: the lost motion from the position lag (setpoint minus load position
at constant speed, ``lag = s_dir (b/2 + F/k) + c v + e0``; ``gap_um`` = 2 x its direction part,
valid for motor-side feedback; F/k the elastic deflection, ~1 um here) and the median setpoint
travel from the reversal to the contact (``extent_mm``).

**Friction sign width, profiled with the gap model.** The friction's s(v) = tanh(v / v_eps)
acts in the same reversal region. With backlash the load stands in the gap at rest, its position
reads exactly constant, and the basic fit's v_eps falls to the speed resolution q fs
(drive.effects.friction.sign_speed_from_noise; 0.025 mm/s at 0.1 um / 250 Hz, plant 0.1): the
Coulomb term then turns far too sharply whenever the load passes zero speed, the main part of the
basic model's 1 Hz milling-force error on a backlash plant. The air-cut residual of the basic
model hardly sees v_eps (the gap-phase torque dominates the reversal region); once the gap model
takes that torque it does. In the backlash structure, with v_0 the friction's width (option
``friction_sign_speed_mm_s``, default the basic fit's estimate on this trace)::

    target ~ [D, N] + c_s (tanh(v/v_s) - tanh(v/v_0)),   c_s = level of the friction's own
                                                        torque on that change (~ c1)

v_s is chosen on the blocked cross-validated SSE of the fit rows (4 s blocks in 5 folds, as the
selection; log grid 0.005-0.5 mm/s, ratio 1.26, refined 7 points between the best's
neighbours), kept when it lowers that SSE by >= 1 %. ``diagnosis.augment.refit_axis`` then
re-identifies the chain with v_s written into the friction (``fit_friction`` option
``sign_speed_mm_s``) and the profile off; predict adds the correction itself only while the
friction still has v_0 (selection folds, a fixed given model). So the force improvement of a
diagnosed backlash model comes mainly THROUGH THE FRICTION'S SIGN WIDTH, which the backlash
model makes identifiable; the gap model's own share is a few per cent (docs/diagnosis.md).

**travel** (``mode = "travel"``): ``tau_H = A s_dir exp(-(d/d0)^q)``, d the setpoint travel since
the last reversal [mm]: q = 1 Dahl's pre-sliding law (friction builds up exponentially over the
pre-sliding distance d0, Dahl 1968 / LuGre's bristle deflection, Canudas de Wit et al. 1995),
q = 4 a near box of width ~d0 (lost motion where the load position does not show it, e.g. a
load-side feedback). A < 0 a deficit, A > 0 an excess (breakaway overshoot). Fit: linear in A for
every (d0, q) of a grid (d0 log 2 um .. 3 mm, 16 points, q in {1, 2, 4}), then a finer d0 grid.

Memory: zero once the load moves beyond W after the last reversal; the output depends on the last
reversal, so a chunk whose warm-up (``warmup_s`` = 60 s) holds no motion before a reversal misses
it (an axis standing still for more than a minute before reversing).
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from spindlewatch.diagnosis.effects._common import (
    constant_speed_rows,
    grid_lstsq,
    moving_rows,
    need_rows,
    nuisance_from,
    refine_log,
    reversal_anchor,
    reversal_distance,
    small_lstsq,
)
from spindlewatch.drive.effects.base import ChainContext, FitContext, Fitted, FloatArray, rms
from spindlewatch.drive.effects.friction import sign_speed_from_noise
from spindlewatch.drive.effects.inertia import closed_loop as closed_loop_filter
from spindlewatch.drive.effects.inertia import fit_closed_loop
from spindlewatch.drive.signals import AxisSignals

D0_GRID_MM = tuple(float(x) for x in np.geomspace(0.002, 3.0, 16))
SHAPES = (1.0, 2.0, 4.0)
IMPACT_KNOTS_MS = (0.0, 2.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 40.0)
"""Knots of h(tau) [ms]: 2 ms apart over the spike (the two-mass catch takes ~4 ms here; at 250 Hz
a catch samples h at one phase per 4 ms, so finer knots were pinned by too few catches and a
held-out fold could be 9 % worse), sparse over
the loop's make-up; the last knot ends the impact window."""
SIGN_SPEED_GRID_MM_S = tuple(float(x) for x in np.geomspace(0.005, 0.5, 21))
"""Grid of the friction sign width v_s profiled with the gap model [mm/s] (ratio 1.26 per step;
the held-out SSE is flat within +-25 % of its minimum): from below the speed resolution q fs of a
typical 0.1 um / 250 Hz trace (0.025 mm/s) to 0.5 mm/s, above which s(v) would reach into the
slowest constant-speed moves."""
SIGN_MIN_GAIN = 0.01
"""Smallest relative reduction of the cross-validated SSE for which the profiled sign width
replaces the friction's (below it the residual does not determine v_s)."""
CV_FOLDS = 5
CV_BLOCK_S = 4.0
MIN_STILL_UM = 0.5
MIN_GAP_UM = 5.0
"""Smallest lost motion (from the position lag) for which the backlash structure is offered: below
it the lag's direction part is the elastic deflection 2 F/k (~1.4 um on the example X axis) and
following errors, and a 'gap phase' of a sample or two would only re-fit the basic inertia
model's transient after a reversal (a spurious gain on clean traces)."""


@dataclass(frozen=True)
class ReversalParams:
    """amplitude_nm : A [N*m]; extent_mm : d0 [mm] (travel) / median setpoint travel to the
    contact [mm] (backlash); shape : q [-] (travel); mode : "travel" | "backlash";
    still_um : load travel marking the contact [um]; impact_knots_ms : knots of h [ms];
    impact_nm_s_per_mm : h_m [N*m per mm/s]; gap_inertia_kgm2 : (J_g, J_l) [kg*m^2];
    closed_loop : (w0 [rad/s], zeta, delay [samples]) of a_m; gap_um : lost motion from the
    position lag [um] (evidence, not used by predict); sign_speed_mm_s : v_s, the friction's
    sign width profiled jointly with the gap model [mm/s] (nan: not profiled);
    base_sign_speed_mm_s : v_0, the sign width of the friction it was fitted against [mm/s];
    sign_coef_nm : c_s [N*m] of the sign-width correction (about the Coulomb level c1)."""

    name: ClassVar[str] = "reversal_hysteresis"
    warmup_s: ClassVar[float] = 60.0

    amplitude_nm: float
    extent_mm: float
    shape: float = 1.0
    mode: str = "travel"
    still_um: float = MIN_STILL_UM
    impact_knots_ms: tuple[float, ...] = ()
    impact_nm_s_per_mm: tuple[float, ...] = ()
    gap_um: float = math.nan
    gap_inertia_kgm2: tuple[float, ...] = ()
    closed_loop: tuple[float, ...] = ()
    sign_speed_mm_s: float = math.nan
    base_sign_speed_mm_s: float = math.nan
    sign_coef_nm: float = 0.0

    def figures(self, force_per_torque: float) -> dict[str, float]:
        """The physical figures of the report (k_F = force_per_torque [N per N*m]):
        amplitude_nm / amplitude_n (A), extent_um, shape, backlash (1/0), and for backlash
        gap_um, impact_mass_kg (k_F I), impact_impulse_nm_s_per_mm, gap_inertia_kgm2, still_um."""
        out = {"amplitude_nm": self.amplitude_nm,
               "amplitude_n": self.amplitude_nm * force_per_torque,
               "extent_um": self.extent_mm * 1e3, "shape": self.shape,
               "backlash": 1.0 if self.mode == "backlash" else 0.0}
        if self.mode == "backlash":
            out.update({"gap_um": self.gap_um, "still_um": self.still_um,
                        "friction_sign_speed_mm_s": self.sign_speed_mm_s,
                        "friction_sign_speed_before_mm_s": self.base_sign_speed_mm_s,
                        "sign_coef_nm": self.sign_coef_nm,
                        "impact_impulse_nm_s_per_mm": self.impact_impulse_nm_s_per_mm,
                        "impact_mass_kg": self.impact_impulse_nm_s_per_mm * 1e3
                        * force_per_torque,
                        "gap_inertia_kgm2": (self.gap_inertia_kgm2[0]
                                             if self.gap_inertia_kgm2 else 0.0)})
        return out

    @property
    def impact_impulse_nm_s_per_mm(self) -> float:
        """I = integral of h over the window [N*m*s per mm/s] (trapezoid = exact for hats)."""
        if len(self.impact_knots_ms) < 2:
            return 0.0
        return float(np.trapezoid(self.impact_nm_s_per_mm,
                                  np.asarray(self.impact_knots_ms) * 1e-3))

    @property
    def has_sign_correction(self) -> bool:
        """True when the profiled sign width differs from the friction's (then predict adds
        c_s (tanh(v/v_s) - tanh(v/v_0)): the friction's sign term moved from v_0 to v_s)."""
        return (math.isfinite(self.sign_speed_mm_s) and math.isfinite(self.base_sign_speed_mm_s)
                and self.sign_speed_mm_s != self.base_sign_speed_mm_s and self.sign_coef_nm != 0.0)

    def predict(self, sig: AxisSignals, ctx: ChainContext | None = None) -> FloatArray:
        """Reversal torque [N*m]."""
        if self.mode == "backlash":
            knots = tuple(k * 1e-3 for k in self.impact_knots_ms)
            D = backlash_design(sig, self.still_um, knots, self.closed_loop)
            c = np.array([self.amplitude_nm, *self.gap_inertia_kgm2, *self.impact_nm_s_per_mm])
            out = np.asarray(D @ c, dtype=np.float64)
            if self.has_sign_correction:
                out += self.sign_coef_nm * sign_column(sig.v_act, self.sign_speed_mm_s,
                                                       self.base_sign_speed_mm_s)
            return out
        d, s = reversal_distance(sig.pos_set_mm, sig.v_set)
        return self.amplitude_nm * column(d, s, self.extent_mm, self.shape)


def sign_column(v: FloatArray, v_s: float, v_0: float) -> FloatArray:
    """tanh(v / v_s) - tanh(v / v_0): the change of the friction sign s(v) [-] when its width
    moves from v_0 to v_s [mm/s] (v the actual speed [mm/s])."""
    return np.asarray(np.tanh(v / v_s) - np.tanh(v / v_0), dtype=np.float64)


def cv_folds(sig: AxisSignals, rows: np.ndarray, folds: int = CV_FOLDS,
             block_s: float = CV_BLOCK_S) -> npt.NDArray[np.int64]:
    """Fold index of every fit row: blocks of ``block_s`` [s], block b in fold b mod ``folds``
    (as the diagnosis selection: neighbouring samples never sit on both sides of a split)."""
    b = np.floor((sig.t[rows] - sig.t[0]) / block_s).astype(np.int64)
    return np.asarray(b % folds, dtype=np.int64)


def _solve_gram(G: FloatArray, b: FloatArray) -> FloatArray:
    """argmin of c'Gc - 2 b'c by the column-scaled normal equations (as small_lstsq)."""
    sc = np.sqrt(np.maximum(np.diag(G), 0.0))
    sc[sc == 0.0] = 1.0
    c = np.linalg.lstsq(G / np.outer(sc, sc), b / sc, rcond=1e-12)[0]
    return np.asarray(c / sc, dtype=np.float64)


def _sign_level(F: FloatArray, v: FloatArray, v_s: float, v_0: float, col: FloatArray) -> float:
    """Least-squares level c of F (tanh(v/v_s)/tanh(v/v_0) - 1) ~ c col [N*m] (see
    :func:`profile_sign_speed`); 0 at v = 0, where both signs vanish."""
    t0 = np.tanh(v / v_0)
    ok = np.abs(t0) > 1e-12
    dF = np.where(ok, F * (np.tanh(v / v_s) / np.where(ok, t0, 1.0) - 1.0), 0.0)
    den = float(col @ col)
    return float(dF @ col) / den if den > 0.0 else 0.0


def profile_sign_speed(sig: AxisSignals, D: FloatArray, target: FloatArray, rows: np.ndarray,
                       N: FloatArray | None, v_0: float,
                       friction_nm: FloatArray | None = None,
                       grid: tuple[float, ...] = SIGN_SPEED_GRID_MM_S
                       ) -> tuple[float, float, float, float]:
    """(v_s, c_s, CV SSE at v_s, CV SSE at v_0): the friction's sign width profiled jointly
    with the backlash design ``D`` on the blocked cross-validated SSE of
    ``target ~ [D, N] + c_s (tanh(v/v_s) - tanh(v/v_0))`` over the fit ``rows`` (module doc).

    Both describe the reversal region: the gap phase (the load stands, the motor crosses the
    gap) and the load's passage through zero speed, where s(v) sets how fast the Coulomb
    friction turns. With the load standing in the gap at rest, the basic fit's v_0 comes from
    the speed resolution, not from the friction; the gap model takes the gap-phase torque, and
    what is left around the reversals fixes v_s. Per grid point one small Gram update per fold
    (the design's Gram matrices are formed once), so the profile costs ~ len(grid) passes over
    the rows.

    c_s [N*m] is the level the friction's sign multiplies, taken from the friction's own torque
    ``friction_nm`` (F, the chain's friction component on every sample): F = S tanh(v/v_0) +
    c4 v, and moving its width to v_s gives F (tanh(v/v_s)/tanh(v/v_0) - 1) more, so c_s is
    the least-squares level of that change on the column (= c1 for Coulomb + viscous friction,
    up to the viscous term's c4 v, < 0.1 % of c1 below 1 mm/s). A free c_s trades against v_s
    (a wider, weaker sign fits about as well: on a plant with v_eps = 0.05 mm/s the free fit
    chose 0.10 at c_s = 0.57 c1); fixed at the friction's level v_s is pinned. Without
    ``friction_nm`` c_s is fitted freely (one more linear coefficient)."""
    coulomb_nm: float | None = None
    X = D[rows] if N is None else np.column_stack([D[rows], N[rows]])
    y = target[rows]
    v = sig.v_act[rows]
    f = cv_folds(sig, rows)
    K = int(f.max()) + 1 if f.size else 0
    sel = [f == k for k in range(K)]
    Gk = [np.einsum("ij,ik->jk", X[m], X[m]) for m in sel]
    bk = [np.einsum("ij,i->j", X[m], y[m]) for m in sel]
    yyk = [float(np.einsum("i,i->", y[m], y[m])) for m in sel]
    # the column is exactly 0 where both tanh are +-1 in float64 (|v| > 19.1 width): only the
    # rows below that speed enter the per-grid-point updates, sliced per fold once
    v_max = max([*grid, v_0]) * (1.26 if grid else 1.0)
    act = np.abs(v) <= 19.1 * v_max
    fa = f[act]
    Xa = [X[act][fa == k] for k in range(K)]
    ya = [y[act][fa == k] for k in range(K)]
    va = v[act]
    Fa = None if friction_nm is None else np.asarray(friction_nm[rows][act], dtype=np.float64)

    def cv(col: FloatArray | None) -> tuple[float, FloatArray]:
        """CV SSE and the whole-row coefficients of [X, col] (col on the ``act`` rows, zero
        elsewhere; its coefficient fixed at ``coulomb_nm`` when given: then col moves to the
        target side)."""
        Gs, bs, yys = [], [], []
        for k in range(K):
            if col is None:
                Gs.append(Gk[k])
                bs.append(bk[k])
                yys.append(yyk[k])
                continue
            ck = col[fa == k]
            xc = np.einsum("ij,i->j", Xa[k], ck)
            cc, cy = float(ck @ ck), float(ck @ ya[k])
            if coulomb_nm is not None:
                Gs.append(Gk[k])
                bs.append(bk[k] - coulomb_nm * xc)
                yys.append(yyk[k] - 2.0 * coulomb_nm * cy + coulomb_nm ** 2 * cc)
                continue
            Gs.append(np.block([[Gk[k], xc[:, None]], [xc[None, :], np.array([[cc]])]]))
            bs.append(np.concatenate([bk[k], [cy]]))
            yys.append(yyk[k])
        Gt, bt = sum(Gs), sum(bs)
        sse = 0.0
        for k in range(K):
            c = _solve_gram(Gt - Gs[k], bt - bs[k])
            sse += yys[k] - 2.0 * float(c @ bs[k]) + float(c @ Gs[k] @ c)
        c = _solve_gram(Gt, bt)
        return sse, (c if coulomb_nm is None or col is None
                     else np.concatenate([c, [coulomb_nm]]))

    sse0, _ = cv(None)
    best = (v_0, 0.0, sse0)

    def scan(points: list[float]) -> None:
        nonlocal best, coulomb_nm
        for v_s in points:
            if v_s == v_0:
                continue
            col = sign_column(va, v_s, v_0)
            if Fa is not None:
                coulomb_nm = _sign_level(Fa, va, v_s, v_0, col)
            sse, c = cv(col)
            if sse < best[2] and c[-1] > 0.0:
                best = (float(v_s), float(c[-1]), sse)

    scan(list(grid))
    if best[0] in grid and len(grid) > 1:  # refine between the neighbours of the coarse best
        scan(refine_log(grid, best[0], 7))
    return best[0], best[1], best[2], sse0


def column(d: FloatArray, s: FloatArray, d0: float, q: float) -> FloatArray:
    """s_dir exp(-(d/d0)^q) (0 before the first reversal, where d = inf)."""
    with np.errstate(over="ignore", invalid="ignore"):
        h = np.exp(-np.power(d / d0, q))
    return np.asarray(np.where(np.isfinite(d), s * h, 0.0), dtype=np.float64)


def gap_phase(sig: AxisSignals, still_um: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(G, k, d_c): G the gap phase [bool as 0/1] (after a setpoint reversal, before the load
    has moved ``still_um`` in the new direction from its extreme since the reversal); k samples
    since the contact (-1 where none in the current direction); d_c the setpoint travel from the
    reversal to the contact [mm] at the contact sample (nan elsewhere). Causal, vectorised."""
    n = sig.n
    idx = np.arange(n)
    anchor, s = reversal_anchor(sig.pos_set_mm, sig.v_set)
    ok = anchor >= 0
    a = np.maximum(anchor, 0)
    x = sig.pos_mm
    u = s * x
    # running minimum of s x over [anchor, n] per segment (segments separated by a descending
    # offset larger than the travel range, so an earlier segment never sets a later minimum)
    seg = np.cumsum(np.concatenate([[0], (np.diff(anchor) != 0).astype(np.int64)]))
    big = 4.0 * float(np.max(np.abs(x))) + 1.0 if n else 1.0
    run = np.minimum.accumulate(u - seg * big) + seg * big
    run = np.minimum(run, s * x[a])
    moved = ok & (u - run >= still_um * 1e-3)
    last_moved = np.maximum.accumulate(np.where(moved, idx, -1))
    contacted = ok & (last_moved > anchor)
    G = ok & ~contacted
    prev = np.concatenate([[False], contacted[:-1]]) & (np.concatenate([[-2], anchor[:-1]])
                                                        == anchor)
    ev = contacted & ~prev
    last_ev = np.maximum.accumulate(np.where(ev, idx, -1))
    k = np.where(contacted & (last_ev > anchor), idx - last_ev, -1)
    d_c = np.where(ev, np.abs(sig.pos_set_mm - sig.pos_set_mm[a]), np.nan)
    return G.astype(np.float64), k.astype(np.float64), d_c


def hats(tau_s: FloatArray, knots_s: tuple[float, ...]) -> FloatArray:
    """(n, len(knots)) piecewise-linear (hat) basis on the knots at ``tau_s`` [s]; zero outside
    [knots[0], knots[-1]]."""
    kn = np.asarray(knots_s, dtype=np.float64)
    out = np.zeros((tau_s.shape[0], kn.size))
    for m in range(kn.size):
        lo = kn[m - 1] if m > 0 else kn[m]
        hi = kn[m + 1] if m + 1 < kn.size else kn[m]
        up = (tau_s >= lo) & (tau_s <= kn[m])
        dn = (tau_s > kn[m]) & (tau_s <= hi)
        if kn[m] > lo:
            out[up, m] = (tau_s[up] - lo) / (kn[m] - lo)
        else:
            out[up, m] = 1.0
        if hi > kn[m]:
            out[dn, m] = (hi - tau_s[dn]) / (hi - kn[m])
    return out


def contact_time(sig: AxisSignals, still_um: float, speed_mm_s: FloatArray | None = None
                 ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(G, tau, v_c): the gap phase (0/1), the time since the contact [s] (nan where no contact
    in the current direction) and the signed contact speed [mm/s] held until the next reversal:
    ``speed_mm_s`` at the contact sample (the drive's speed; the setpoint speed when None),
    its part in the new direction (>= 0).

    The contact falls inside the sample interval in which the load starts moving: tau at the
    contact sample = delta / |v_set|, delta the load travel from its extreme so far (the load
    moves at about the drive's speed right after the catch), clipped to one sample period."""
    G, k, _ = gap_phase(sig, still_um)
    _, s = reversal_anchor(sig.pos_set_mm, sig.v_set)
    n = sig.n
    idx = np.arange(n)
    ev = k == 0
    T = 1.0 / sig.fs
    vabs = np.abs(sig.v_set)
    u = s * sig.pos_mm
    # travel of the load in the sample of the contact: from the previous sample (still) on
    prev = np.concatenate([u[:1], u[:-1]])
    delta = np.clip(u - prev, 0.0, None)
    tc = np.where(ev & (vabs > 1e-9), np.clip(delta / np.maximum(vabs, 1e-9), 0.0, T), 0.0)
    last_ev = np.maximum.accumulate(np.where(ev, idx, -1))
    j = np.maximum(last_ev, 0)
    has = (k >= 0) & (last_ev >= 0)
    tau = np.where(has, k * T + tc[j], np.nan)
    sp = vabs if speed_mm_s is None else np.maximum(s * speed_mm_s, 0.0)
    v_c = np.where(has, s * sp[j], 0.0)
    return G, tau, v_c


def backlash_design(sig: AxisSignals, still_um: float, knots_s: tuple[float, ...],
                    closed_loop: tuple[float, ...] = ()) -> FloatArray:
    """(n, 1 [+ 2] + len(knots)) columns: sgn(v_set) G, [G r_m a_m, G r_m (a_m[n] - a_m[n-1])
    when ``closed_loop`` = (w0, zeta, delay) is given], then v_c h_m(tau) (module doc)."""
    cols: list[FloatArray] = []
    v_drive = None
    if closed_loop:
        w0, zeta, delay = closed_loop
        am = sig.config.motor_rad_per_mm * closed_loop_filter(sig.a_set, w0, zeta, int(delay),
                                                              sig.fs)
        prev = np.concatenate([am[:1], am[:-1]])
        cols += [am, am - prev]
        v_drive = closed_loop_filter(sig.v_set, w0, zeta, int(delay), sig.fs)
    G, tau, v_c = contact_time(sig, still_um, v_drive)
    t = np.where(np.isfinite(tau), tau, -1.0)
    H = hats(t, knots_s) if knots_s else np.zeros((sig.n, 0))
    return np.column_stack([np.sign(sig.v_set) * G, *(G * c for c in cols), v_c[:, None] * H])


def still_threshold_um(sig: AxisSignals) -> float:
    """Load travel that marks the contact [um], in two passes. First a safe threshold: 5 position
    quanta (smallest non-zero step of the recorded position) or 6x the robust noise of the
    position increments at standstill, at least 0.5 um. Then, inside the gap phases that threshold
    finds (the load is decoupled there, so their increments are the position MEASUREMENT noise,
    not the load jitter of a standstill under position control): 1.5 quanta or 4x that noise.
    The catch starts with the first quantum of load motion; a coarse threshold counted that
    sample to the gap phase and biased the motor friction A low (-10 ... -20 % on gaps of
    30-50 um, where the gap phase holds few samples)."""
    dx = np.abs(np.diff(sig.pos_mm))
    nz = dx[dx > 0]
    q = float(nz.min()) if nz.size else 0.0
    still = np.abs(sig.v_set[1:]) < 1e-9
    noise = 1.4826 * float(np.median(dx[still])) if np.any(still) else 0.0
    first = max(5.0 * q * 1e3, 6.0 * noise * 1e3, MIN_STILL_UM)
    G, _, _ = gap_phase(sig, first)
    inner = (G[1:] > 0) & (G[:-1] > 0)
    if int(inner.sum()) < 20 or q <= 0.0:
        return first
    noise_gap = 1.4826 * float(np.median(dx[inner]))
    return max(1.5 * q * 1e3, 4.0 * noise_gap * 1e3)


def lag_gap_um(sig: AxisSignals, rows: np.ndarray, k: FloatArray, K: int) -> float:
    """Lost motion b [um] from the position lag x_set - x at constant speed after the impact
    window: lag = s_dir (b/2 + F/k) + c v_set + e0 (module doc); nan without both directions."""
    _, s = reversal_anchor(sig.pos_set_mm, sig.v_set)
    m = rows & constant_speed_rows(sig) & (k >= 2 * K)
    if int(np.sum(m & (s > 0))) < 20 or int(np.sum(m & (s < 0))) < 20:
        return math.nan
    lag = sig.pos_set_mm - sig.pos_mm
    A = np.column_stack([s, sig.v_set, np.ones(sig.n)])[m]
    c = small_lstsq(A, lag[m])
    return float(2.0 * c[0] * 1e3)


_SETUP_CACHE: dict[bytes, tuple[tuple[float, ...], FloatArray]] = {}


def _backlash_setup(sig: AxisSignals, still: float) -> tuple[tuple[float, ...], FloatArray]:
    """(closed loop (w0, zeta, delay), backlash design) of ``sig``, memoised on the signals'
    content: the selection fits the candidate on five folds and the whole record and the chain
    refit once per backfitting sweep, all on the same signals (the closed-loop identification
    alone takes ~0.2 s)."""
    h = hashlib.blake2b(digest_size=16)
    for a in (sig.pos_mm, sig.pos_set_mm, sig.t[:2]):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr((still, sig.fs, sig.config)).encode())
    key = h.digest()
    hit = _SETUP_CACHE.get(key)
    if hit is not None:
        return hit
    moving = (np.abs(sig.v_set) > 1e-9) | (np.abs(sig.a_set) > 1e-9)
    w0, zeta, delay, _ = fit_closed_loop(sig, moving)  # as the basic inertia module's G
    cl = (float(w0), float(zeta), float(delay))
    D = backlash_design(sig, still, tuple(k * 1e-3 for k in IMPACT_KNOTS_MS), cl)
    if len(_SETUP_CACHE) >= 4:
        _SETUP_CACHE.pop(next(iter(_SETUP_CACHE)))
    _SETUP_CACHE[key] = (cl, D)
    return cl, D


def _bic(sse: float, n: int, k: int) -> float:
    return n * math.log(max(sse, 1e-300) / max(n, 1)) + k * math.log(max(n, 2))


def fit_reversal_hysteresis(sig: AxisSignals, target: FloatArray, fctx: FitContext) -> Fitted:
    """Fit both structures of the module doc to ``target`` [N*m] (options: ``nuisance``) and
    keep the one with the lower BIC."""
    rows = moving_rows(sig, fctx)
    need_rows(rows, "reversal_hysteresis", fctx.axis)
    d, s = reversal_distance(sig.pos_set_mm, sig.v_set)
    notes: list[str] = []
    n_rev = int(np.sum(np.diff(np.isfinite(d) & (d == 0.0)).astype(int) > 0))
    if not np.any(np.isfinite(d[rows])):
        raise ValueError(f"axis {fctx.axis}: no direction reversal in the trace; "
                         "reversal_hysteresis needs moves in both directions")
    N = nuisance_from(fctx)
    n = int(rows.sum())
    grid = list(itertools.product(D0_GRID_MM, SHAPES))
    (d0, q), c, sse_t = grid_lstsq(grid, lambda g: column(d, s, g[0], g[1])[:, None], target,
                                   rows, N)
    d0, c, sse_t = grid_lstsq(refine_log(D0_GRID_MM, d0, 7),
                              lambda g: column(d, s, g, q)[:, None], target, rows, N)
    best = ReversalParams(float(c[0]), float(d0), float(q))
    sse = sse_t
    still = still_threshold_um(sig)
    cl, D = _backlash_setup(sig, still)
    report = {"n_reversals": float(n_rev)}
    nk = len(IMPACT_KNOTS_MS)
    G, k, d_c = gap_phase(sig, still)
    K = math.ceil(IMPACT_KNOTS_MS[-1] * 1e-3 * sig.fs)
    gap = lag_gap_um(sig, moving_rows(sig), k, K)
    report["gap_um"] = gap
    if not gap >= MIN_GAP_UM:
        notes.append(f"no lost motion on {fctx.axis.upper()} in the position lag ({gap:.1f} um "
                     f"< {MIN_GAP_UM:g} um): backlash structure not offered")
    elif np.any(D[rows] != 0.0):
        _, cb, sse_b = grid_lstsq([0], lambda g: D, target, rows, N)
        if _bic(sse_b, n, 3 + nk) < _bic(sse_t, n, 3):
            dc = d_c[np.isfinite(d_c) & (np.abs(sig.v_set) > 1e-9)]
            v_0 = float(fctx.options.get("friction_sign_speed_mm_s")
                        or sign_speed_from_noise(sig))
            v_s, c_s = math.nan, 0.0
            if bool(fctx.options.get("profile_sign_speed", True)):
                F = fctx.components.get("friction")
                # judged on the constant-speed rows, as every friction-like candidate (the
                # given rows of a fixed model's refit hold the acceleration transients too)
                rows_p = rows & constant_speed_rows(sig)
                if int(rows_p.sum()) < 50:
                    rows_p = rows
                v_s, c_s, cv_s, cv_0 = profile_sign_speed(sig, D, target, rows_p, N, v_0,
                                                          None if F is None else
                                                          np.asarray(F, dtype=np.float64))
                report.update({"sign_speed_mm_s": v_s, "sign_speed_before_mm_s": v_0,
                               "sign_cv_gain": 1.0 - cv_s / cv_0 if cv_0 > 0 else 0.0})
                if v_s != v_0 and cv_s <= (1.0 - SIGN_MIN_GAIN) * cv_0:
                    y_s = target - c_s * sign_column(sig.v_act, v_s, v_0)
                    _, cb, sse_b = grid_lstsq([0], lambda g: D, y_s, rows, N)
                    notes.append(f"friction sign width on {fctx.axis.upper()}: {v_s:.3g} mm/s "
                                 f"(was {v_0:.3g}; held-out SSE {100 * (1 - cv_s / cv_0):.1f} % "
                                 "lower with the gap modelled)")
                else:
                    v_s, c_s = v_0, 0.0
            else:  # the friction carries the profiled width already (diagnosis.augment)
                v_s = v_0
                v_0 = float(fctx.options.get("sign_speed_before_mm_s") or v_0)
            best = ReversalParams(float(cb[0]), float(np.median(dc)) if dc.size else math.nan,
                                  4.0, "backlash", still, IMPACT_KNOTS_MS,
                                  tuple(float(x) for x in cb[3:3 + nk]), gap,
                                  (float(cb[1]), float(cb[2])), cl, v_s, v_0, c_s)
            sse = sse_b
            m_imp = best.impact_impulse_nm_s_per_mm * 1e3 * sig.config.force_per_torque
            report.update({"gap_um": gap, "gap_inertia_kgm2": float(cb[1]),
                           "contact_travel_um": best.extent_mm * 1e3,
                           "impact_mass_kg": m_imp,
                           "gap_phase_samples": float(np.sum(G[rows] > 0))})
            notes.append(f"backlash on {fctx.axis.upper()}: motor friction {cb[0]:.3g} N*m "
                         f"exposed while the motor crosses the gap; lost motion from the "
                         f"position lag {gap:.0f} um (motor-side feedback assumed); the catch "
                         f"accelerates {m_imp:.0f} kg")
    report.update({"rms_before_nm": rms(target[rows]),
                   "rms_after_nm": float(np.sqrt(sse / max(n, 1)))})
    return Fitted(best, report, notes)
