"""The compiled / in-place fast paths of the chain against straightforward array formulations.

Each reference below is the plain numpy (and scipy.signal.lfilter) formulation the fast path
replaced, written out independently here. Tolerances: bit-identical where the fast path does the
same floating-point operations in the same order (PT1, second difference, friction, ripple table);
1e-12 relative to the torque/force scale where only the summation order of a running maximum
(standstill erasure: the reference's offset trick rounds at rid * big * eps) or the SIMD/scalar
paths of numpy's transcendental functions (stalled stage) differ.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter

from spindlewatch.drive.effects.base import ChainContext
from spindlewatch.drive.effects.friction import FrictionParams
from spindlewatch.drive.effects.ripple import TABLE_N, RippleParams, _table
from spindlewatch.drive.effects.standstill import StandstillParams, pt1
from spindlewatch.drive.signals import AxisSignals, backward_diff, backward_diff2, speed_accel
from spindlewatch.drive.stalled import StalledAxisOptions, feed_frame_means, reconstruct
from spindlewatch.machine import AxisConfig

CFG = AxisConfig(screw_lead_mm=10.0, gear_ratio=1.5, moves="workpiece", vertical=False)
FS = 250.0


def _signals(seed: int, n: int) -> AxisSignals:
    """Random moves (speeds up to 200 mm/s) separated by rests of random length, noisy torque."""
    rng = np.random.default_rng(seed)
    v = np.zeros(n)
    i = 0
    while i < n:
        k = int(rng.integers(5, 400))
        v[i:i + k] = 0.0 if rng.random() < 0.5 else rng.uniform(-200, 200)
        i += k
    x_set = np.cumsum(v) / FS
    x = x_set + 1e-4 * rng.standard_normal(n)
    tau = rng.standard_normal(n)
    return AxisSignals.from_arrays(np.arange(n) / FS, x, x_set, tau, CFG, fs=FS)


def _ref_capture(p: StandstillParams, sig: AxisSignals, resid: np.ndarray) -> np.ndarray:
    """Capture mode as plain array code (the formulation before the compiled kernel)."""
    st_ = np.abs(lfilter([1 - math.exp(-1 / (FS * p.speed_loop_time_constant_s))],
                         [1, -math.exp(-1 / (FS * p.speed_loop_time_constant_s))],
                         sig.v_set)) < p.threshold_mm_s
    n = sig.n
    out = np.zeros(n)
    if not st_.any():
        return out
    tau = sig.torque_nm
    C = max(round(p.capture_s * FS), 1)
    D = max(round(p.capture_delay_s * FS), 0)
    s0 = np.flatnonzero(st_ & ~np.concatenate([[False], st_[:-1]]))
    e0 = np.flatnonzero(st_ & ~np.concatenate([st_[1:], [False]])) + 1
    k = np.arange(C)
    M0 = s0[:, None] + D + k[None, :]
    cum = np.cumsum(np.where(e0[:, None] > M0, tau[np.minimum(M0, n - 1)], 0.0), axis=1)
    full = np.clip(e0 - s0 - D, 0, C)
    captured_run = cum[np.arange(s0.size), np.maximum(full, 1) - 1] / np.maximum(full, 1)
    moving = (np.abs(sig.v_set) > 1e-9) & (np.abs(sig.a_set) < 100.0)
    mv = np.flatnonzero(moving)
    pos = np.searchsorted(mv, s0 - 1, side="right") - 1
    j = np.where(pos >= 0, mv[np.maximum(pos, 0)] if mv.size else -1, -1)
    J = j[:, None] - k[None, :]
    Jc = np.maximum(J, 0)
    use = (J >= 0) & moving[Jc]
    cnt = use.sum(axis=1)
    sums = np.where(use, resid[Jc], 0.0).sum(axis=1)
    ok = (j >= 0) & (cnt > 0) & (s0 - j <= 0.5 * FS)
    load_run = np.where(ok, sums / np.maximum(cnt, 1), 0.0)
    B = p.erase_nm
    held_run = captured_run - load_run
    if math.isfinite(B):
        held_run = np.clip(held_run, -B, B)
    lengths = e0 - s0
    rid = np.repeat(np.arange(s0.size), lengths)
    age = np.arange(rid.size) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    ii = s0[rid] + age
    early = age < D + C
    q = np.clip(age - D, 0, C - 1)
    captured = np.where(early, cum[rid, q] / (q + 1), captured_run[rid])
    held = np.where(age < D, tau[ii] - load_run[rid],
                    np.where(early, captured - load_run[rid], held_run[rid]))
    if math.isfinite(B):
        held = np.clip(held, -B, B)
    fade = np.clip(1.0 - (age - p.hold_s * FS) / max(p.fade_s * FS, 1.0), 0.0, 1.0)
    if math.isfinite(B) and B > 0:
        dev = np.where(early, 0.0, np.abs(tau[ii] - captured_run[rid]))
        runmax = np.zeros_like(dev)
        for r in range(s0.size):  # running maximum per run, plainly
            sel = rid == r
            runmax[sel] = np.maximum.accumulate(dev[sel])
        fade = fade * np.clip(1.0 - runmax / B, 0.0, 1.0)
    out[ii] = resid[ii] - (tau[ii] - held * fade)
    return out


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(50, 3000), st.floats(0.002, 0.1),
       st.floats(0.004, 0.4), st.floats(0.0, 0.3), st.floats(0.0, 3.0), st.floats(0.0, 2.0),
       st.sampled_from([0.3, 1.5, math.inf]))
def test_standstill_capture_equals_array_reference(seed: int, n: int, T: float, cap: float,
                                                   delay: float, hold: float, fade: float,
                                                   erase: float) -> None:
    sig = _signals(seed, n)
    resid = np.random.default_rng(seed + 1).standard_normal(n)
    p = StandstillParams(T, 0.05, "capture", cap, delay, hold, fade, 0.5, erase)
    got = p.predict(sig, ChainContext(resid, {}))
    ref = _ref_capture(p, sig, resid)
    assert np.max(np.abs(got - ref)) <= 1e-12 * max(1.0, float(np.max(np.abs(ref))))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 2000), st.floats(0.002, 0.1))
def test_pt1_is_scipy_lfilter_bit_for_bit(seed: int, n: int, T: float) -> None:
    x = np.random.default_rng(seed).standard_normal(n) * 100.0
    p = math.exp(-1.0 / (FS * T))
    y = lfilter([1.0 - p], [1.0, -p], x)
    assert np.array_equal(pt1(x, T, FS), y)
    # the standstill mask: the same PT1 and threshold without storing the filter output
    sig = AxisSignals.from_arrays(np.arange(n) / FS, np.cumsum(x) / FS, np.cumsum(x) / FS,
                                  x, CFG, fs=FS)
    thr = float(np.median(np.abs(y))) if n > 1 else 1.0
    mask = StandstillParams(T, thr).mask(sig)
    assert np.array_equal(mask, np.abs(lfilter([1.0 - p], [1.0, -p], sig.v_set)) < thr)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 2000))
def test_second_difference_bit_for_bit(seed: int, n: int) -> None:
    x = np.cumsum(np.random.default_rng(seed).standard_normal(n)) + 300.0
    ref = (x[2:] - 2.0 * x[1:-1] + x[:-2]) * (FS * FS)
    d = backward_diff2(x, FS)
    assert np.array_equal(d[2:], ref)
    assert d[0] == d[1] == ref[0]
    v, a = speed_accel(x, FS)
    assert np.array_equal(a, d)
    assert np.array_equal(v, backward_diff(x, FS))
    assert np.array_equal(v[1:], (x[1:] - x[:-1]) * FS)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(-2.0, 2.0), st.floats(0.0, 1.0), st.floats(0.1, 20.0),
       st.floats(0.0, 0.01), st.booleans())
def test_friction_equals_plain_formula(seed: int, c1: float, c2: float, vs: float, c4: float,
                                       pos_term: bool) -> None:
    sig = _signals(seed, 1500)
    knots = (-50.0, 0.0, 80.0) if pos_term else ()
    vals = (0.1, -0.2, 0.05) if pos_term else ()
    p = FrictionParams(c1, c2, vs, c4, 0.02, knots, vals)
    v = sig.v_act
    s = np.tanh(v / 0.02)
    ref = c1 * s + c4 * v
    if c2 != 0.0:
        ref = ref + c2 * s * np.exp(-np.abs(v) / vs)
    if pos_term:
        ref = ref + s * np.interp(sig.pos_mm, knots, vals)
    assert np.array_equal(p.predict(sig), ref)
    assert float(p.curve(np.float64(3.0))) == float(p.curve(np.array([3.0]))[0])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.lists(st.integers(1, 100), min_size=1, max_size=4,
                                         unique=True))
def test_ripple_table_equals_array_interpolation_and_harmonics(seed: int, harm: list[int]
                                                                ) -> None:
    rng = np.random.default_rng(seed)
    sig = _signals(seed, 1500)
    c = tuple(float(x) for x in rng.standard_normal(len(harm)))
    s = tuple(float(x) for x in rng.standard_normal(len(harm)))
    p = RippleParams(tuple(harm), c, s, (2,), (0.3,), (-0.1,))
    got = p.predict(sig)
    ref = np.zeros(sig.n)
    for th, tab in ((sig.motor_angle_rad, _table(tuple(harm), c, s)),
                    (sig.screw_angle_rad, _table((2,), (0.3,), (-0.1,)))):
        u = th * (TABLE_N / (2 * math.pi))
        fl = np.floor(u)
        i = fl.astype(np.int64) % TABLE_N
        ref += tab[i] + (u - fl) * (tab[i + 1] - tab[i])
    assert np.max(np.abs(got - ref)) <= 1e-12 * max(1.0, float(np.max(np.abs(ref))))
    # and the table itself: within 2e-4 of the amplitude sum for harmonics up to 100
    exact = sum(a * np.cos(k * sig.motor_angle_rad) + b * np.sin(k * sig.motor_angle_rad)
                for k, a, b in zip(harm, c, s, strict=True))
    exact = exact + 0.3 * np.cos(2 * sig.screw_angle_rad) - 0.1 * np.sin(2 * sig.screw_angle_rad)
    amp = sum(math.hypot(a, b) for a, b in zip(c, s, strict=True)) + math.hypot(0.3, 0.1)
    assert np.max(np.abs(got - exact)) <= 2e-4 * amp


def _ref_stalled(fp: np.ndarray, fq: np.ndarray, cond: np.ndarray, rev: np.ndarray,
                 vx: np.ndarray, vy: np.ndarray, fb: float, o: StalledAxisOptions
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per run: cumsum trailing means and lfilter forgetting restarted at the run start."""
    m = max(round(o.mean_window_s * FS), 1)

    def tmean(x: np.ndarray) -> np.ndarray:
        cs = np.cumsum(x)
        out = cs / np.arange(1, cs.size + 1)
        if cs.size > m:
            out[m:] = (cs[m:] - cs[:-m]) / m
        return out

    force, window = np.zeros(fp.size), np.zeros(fp.size, bool)
    d = np.diff(np.concatenate([[0], cond.astype(np.int8), [0]]))
    mx, my = (np.asarray(v) for v in feed_frame_means(o.geometry))
    w0 = np.asarray(o.prior)
    lam = math.exp(-1.0 / (o.memory_s * FS))
    for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
        if b - a < m:
            continue
        sl = slice(a, b)
        fpm = tmean(fp[sl])
        win = (np.arange(b - a) >= m - 1) & (np.abs(fpm) > o.min_force_n)
        c = np.hypot(vx[sl], vy[sl]) / (o.geometry.teeth * np.maximum(rev[sl], 1e-12))
        al = np.arctan2(vy[sl], vx[sl])
        fx = c * (mx[0] * w0[0] + mx[1] * w0[1]) + (mx[2] * w0[2] + mx[3] * w0[3])
        fy = c * (my[0] * w0[0] + my[1] * w0[1]) + (my[2] * w0[2] + my[3] * w0[3])
        gx = fx * np.cos(al) - fy * np.sin(al)
        gy = fx * np.sin(al) + fy * np.cos(al)
        bb = tmean(gx)
        wf = win.astype(float)
        ebb = lfilter([1 - lam], [1, -lam], wf * bb * bb)
        ebf = lfilter([1 - lam], [1, -lam], wf * bb * fpm)
        q = np.divide(ebf, ebb, out=np.ones_like(ebb), where=ebb > 0)
        s = np.where(ebb > 0, q, 1.0)  # prior_sigma = inf: s = q where there is information
        fqm = tmean(fq[sl])
        pred = np.clip(s * gy, fqm - fb, fqm + fb) + (fq[sl] - fqm)
        force[sl] = np.where(win, pred, 0.0)
        window[sl] = win
    return force, window


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.integers(200, 4000))
def test_stalled_stage_all_runs_at_once_equals_per_run_reference(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    cond_runs = np.repeat(rng.random(n // 50 + 1) < 0.6, 50)[:n]
    # runs of random length: flip some samples to cut runs shorter than the window too
    cond = cond_runs & (rng.random(n) > 0.002)
    fp = 800.0 + 300.0 * rng.standard_normal(n)
    fq = 200.0 + 100.0 * rng.standard_normal(n)
    vx = np.full(n, 20.0) + rng.standard_normal(n)
    vy = 0.1 * rng.standard_normal(n)
    rpm = np.full(n, 2400.0)
    o = StalledAxisOptions()
    res = reconstruct(fp, known_axis="x", stalled_q=cond, running_p=np.ones(n, bool),
                      own_force_n=fq, breakaway_n=150.0, spindle_rpm=rpm, vx_mm_s=vx,
                      vy_mm_s=vy, fs=FS, options=o)
    ref_f, ref_w = _ref_stalled(fp, fq, cond, rpm / 60.0, vx, vy, 150.0, o)
    assert np.array_equal(res.window, ref_w)
    assert np.max(np.abs(res.force_n - ref_f)) <= 1e-12 * float(np.max(np.abs(ref_f)) + 1.0)
