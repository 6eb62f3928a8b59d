"""Cross-axis effects in the chain (ChainContext.other_force_n, drive.estimate's recurrent
decoupling): friction growing with the OTHER axes' process force (seed 001 eq. 5-6,
F_f = mu F_N) on a synthetic two-axis plant with known truth; chunking stays exact; a model
without cross-axis effects runs one pass, unchanged."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import spindlewatch.diagnosis  # noqa: F401  (registers load_dependent_friction)
from spindlewatch.diagnosis.effects.load_friction import LoadFrictionParams
from spindlewatch.drive import estimate as est_mod
from spindlewatch.drive.effects.base import ChainContext
from spindlewatch.drive.estimate import WARMUP_SAMPLES, estimate, run_chain, trace_fs
from spindlewatch.drive.identify import identify
from spindlewatch.drive.metrics import lowpass_zero_phase
from spindlewatch.drive.model import AxisModel, DriveModel
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import MachineDescription
from spindlewatch.traces.trace import AxisTrace, Trace

FS = 250.0
J, C1, C4 = 0.01, 0.6, 1.5e-3
MU_X, MU_Y = 0.08, 0.06


def _plant(cfg: Any, own: np.ndarray | None = None, other: np.ndarray | None = None,
           mu: float = 0.0) -> Any:
    """Motor torque: inertia (one-cycle delay), Coulomb + viscous friction, the process force
    along the axis and mu s(v) |F_other| / k_F (the normal force of the other axis' process
    force on the guideway)."""
    kF = cfg.force_per_torque

    def torque(a: str, x: np.ndarray, v: np.ndarray, acc: np.ndarray, t: np.ndarray) -> Any:
        r = cfg.motor_rad_per_mm
        a_late = np.concatenate([acc[:1], acc[:-1]])
        s = np.tanh(v / 0.02)
        tau = J * r * a_late + s * C1 + C4 * v
        if own is not None:
            tau = tau + cfg.tool_force_sign * own / kF
        if other is not None:
            tau = tau + mu * s * np.abs(other) / kF
        return tau

    return torque


def _machine(synth: Any) -> MachineDescription:
    return synth.machine(FS, x=synth.CFG, y=synth.CFG)


def _model(synth: Any) -> DriveModel:
    xs = synth.speed_profile([0.5, 1, 2, 4, 8, 16, 32, 64, 100], FS)
    tx = synth.make_trace({"x": xs}, _plant(synth.CFG), FS)
    ty = synth.make_trace({"y": xs * 0.8}, _plant(synth.CFG), FS)
    tr = Trace(time_s=tx.time_s, axes={"x": tx.axes["x"], "y": ty.axes["y"]},
               spindle_rpm=tx.spindle_rpm)
    return identify(tr, _machine(synth)).model


def _forces(n: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / FS
    fx = np.where((t > 2) & (t < 20), 400 + 150 * np.sin(2 * np.pi * 0.3 * t), 0.0)
    fy = np.where((t > 3) & (t < 22), 500 + 200 * np.cos(2 * np.pi * 0.2 * t), 0.0)
    return fx, fy


def _process(synth: Any, mu_x: float, mu_y: float) -> tuple[Trace, np.ndarray, np.ndarray]:
    """Both axes move (different speeds, same timing) while both forces act."""
    xs = synth.speed_profile([5, 12, 40], FS, hold_s=3.0, rest_s=1.0)
    ys = synth.speed_profile([8, 20, 30], FS, hold_s=3.0, rest_s=1.0)
    fx, fy = _forces(xs.size)
    tx = synth.make_trace({"x": xs}, _plant(synth.CFG, fx, fy, mu_x), FS)
    ty = synth.make_trace({"y": ys}, _plant(synth.CFG, fy, fx, mu_y), FS)
    tr = Trace(time_s=tx.time_s, axes={"x": tx.axes["x"], "y": ty.axes["y"]},
               spindle_rpm=np.full(xs.size, 1000.0), ref_force_n={"x": fx, "y": fy})
    return tr, fx, fy


def _with(model: DriveModel, **mu: float) -> DriveModel:
    axes = dict(model.axes)
    for a, m in mu.items():
        eff = {**axes[a].effects, "load_dependent_friction": LoadFrictionParams(m, 1e-3)}
        axes[a] = AxisModel(eff, axes[a].metrics, axes[a].notes)
    return DriveModel(axes, model.fs_hz, model.trace_sha256, machine=model.machine)


_CACHE: dict[str, Any] = {}


def _base(synth: Any) -> DriveModel:
    if "m" not in _CACHE:
        _CACHE["m"] = _model(synth)
    return _CACHE["m"]


def _err(est: np.ndarray, ref: np.ndarray, moving: np.ndarray) -> float:
    d = lowpass_zero_phase(est - ref, FS)
    return float(np.sqrt(np.mean(d[moving] ** 2)))


def test_cross_axis_friction_recovers_the_force(synth: Any) -> None:
    """X friction grows with |Fy| (mu 0.08): with the module the X force comes back to within
    the base chain's own error on a plant without the effect (+2 N: the module reads the
    ESTIMATED Fy, whose few-N error times mu is < 1 N); without it the error is ~mu |Fy|."""
    m = _machine(synth)
    base = _base(synth)
    tr, fx, fy = _process(synth, MU_X, 0.0)
    tr0, _, _ = _process(synth, 0.0, 0.0)
    sig = AxisSignals.from_trace(tr, "x", synth.CFG, fs=FS)
    moving = np.abs(sig.v_set) > 1.0
    e_clean = _err(estimate(tr0, m, base).force_n["x"], fx, moving)
    e_without = _err(estimate(tr, m, base).force_n["x"], fx, moving)
    e_with = _err(estimate(tr, m, _with(base, x=MU_X)).force_n["x"], fx, moving)
    mu_fy = float(np.sqrt(np.mean((MU_X * np.abs(fy[moving])) ** 2)))
    assert e_without > 0.7 * mu_fy  # the hidden effect is there (the model lacks it)
    assert e_with <= e_clean + 2.0
    assert e_with < 0.2 * e_without  # the base chain alone errs by ~4 N here


def test_single_cross_axis_is_one_exact_rerun(synth: Any) -> None:
    """Only X has the effect: one re-run of X with Y's final force, equal (bit for bit) to the
    chain run by hand with that force; Y is untouched."""
    m = _machine(synth)
    model = _with(_base(synth), x=MU_X)
    tr, _, _ = _process(synth, MU_X, 0.0)
    got = estimate(tr, m, model)
    y_only = estimate(tr, m, _base(synth)).force_n["y"]
    np.testing.assert_array_equal(got.force_n["y"], y_only)
    sig = AxisSignals.from_trace(tr, "x", synth.CFG, fs=trace_fs(tr))
    tau, _ = run_chain(sig, model.axes["x"].effects, {"y": y_only})
    k = synth.CFG.force_per_torque * synth.CFG.tool_force_sign
    np.testing.assert_array_equal(got.force_n["x"], tau * k)


def test_two_cross_axes_converge(synth: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """Both axes carry the effect (X on |Fy| 0.08, Y on |Fx| 0.06): Jacobi re-runs contract by
    ~mu per step; after the default 2 the change to a 3rd is < 10 % of the change from the 1st
    to the 2nd (closed form: mu_x mu_y ~ 0.005 per two steps) and both forces are recovered."""
    m = _machine(synth)
    model = _with(_base(synth), x=MU_X, y=MU_Y)
    tr, fx, fy = _process(synth, MU_X, MU_Y)
    out = {}
    for k in (1, 2, 3):
        monkeypatch.setattr(est_mod, "CROSS_AXIS_ITERATIONS", k)
        out[k] = estimate(tr, m, model).force_n
    for a in ("x", "y"):
        d12 = float(np.max(np.abs(out[2][a] - out[1][a])))
        d23 = float(np.max(np.abs(out[3][a] - out[2][a])))
        assert d12 > 0.1  # the second iteration does change something
        assert d23 < 0.1 * d12
    sig = AxisSignals.from_trace(tr, "x", synth.CFG, fs=FS)
    moving = np.abs(sig.v_set) > 1.0
    tr0, _, _ = _process(synth, 0.0, 0.0)
    for a, f in (("x", fx), ("y", fy)):
        e_clean = _err(estimate(tr0, m, _base(synth)).force_n[a], f, moving)
        assert _err(out[2][a], f, moving) <= e_clean + 2.0


def test_no_cross_effect_runs_one_pass(synth: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """A model without cross-axis effects: run_chain once per axis, result as before."""
    m = _machine(synth)
    base = _base(synth)
    tr, _, _ = _process(synth, 0.0, 0.0)
    calls: list[int] = []
    real = est_mod.run_chain

    def counting(sig: AxisSignals, effects: Any, other: Any = None) -> Any:
        calls.append(1)
        return real(sig, effects, other)

    monkeypatch.setattr(est_mod, "run_chain", counting)
    got = estimate(tr, m, base, stalled=None)
    assert len(calls) == 2
    for a in ("x", "y"):
        sig = AxisSignals.from_trace(tr, a, synth.CFG, fs=trace_fs(tr))
        tau, _ = real(sig, base.axes[a].effects)
        np.testing.assert_array_equal(got.force_n[a],
                                      tau * synth.CFG.force_per_torque
                                      * synth.CFG.tool_force_sign)


@dataclass(frozen=True)
class _SlowCross:
    """A cross-axis effect with a long memory (moving mean of the other force): refused."""

    name: ClassVar[str] = "slow_cross"
    warmup_s: ClassVar[float] = 50.0
    cross_axis: ClassVar[bool] = True
    k: float = 0.0

    def predict(self, sig: AxisSignals, ctx: ChainContext | None = None) -> np.ndarray:
        return np.zeros(sig.n)


def test_cross_effect_with_long_memory_refused(synth: Any) -> None:
    base = _base(synth)
    y_mem = max(e.warmup_s for e in base.axes["y"].effects.values())
    assert y_mem + _SlowCross.warmup_s > est_mod.WARMUP_S  # the case is a real overflow
    ax = base.axes["x"]
    model = DriveModel({**base.axes, "x": dataclasses.replace(
        ax, effects={**ax.effects, "slow_cross": _SlowCross()})}, base.fs_hz, base.trace_sha256)
    tr, _, _ = _process(synth, 0.0, 0.0)
    with pytest.raises(ValueError, match="WARMUP_S"):
        estimate(tr, _machine(synth), model)


def _long(synth: Any) -> tuple[DriveModel, Trace, Any]:
    if "long" not in _CACHE:
        model = _with(_base(synth), x=MU_X, y=MU_Y)
        tr, _, _ = _process(synth, MU_X, MU_Y)
        reps = 3  # > 60 s so chunks start mid-rest and mid-cut
        n = tr.n
        cat = {a: AxisTrace(np.tile(ax.torque_nm, reps), np.tile(ax.pos_mm, reps),
                            np.tile(ax.pos_set_mm, reps)) for a, ax in tr.axes.items()}
        assert tr.ref_force_n is not None
        big = Trace(time_s=np.arange(n * reps) / FS, axes=cat, spindle_rpm=np.zeros(n * reps),
                    ref_force_n={a: np.tile(f, reps) for a, f in tr.ref_force_n.items()})
        _CACHE["long"] = (model, big, estimate(big, _machine(synth), model))
    out: tuple[DriveModel, Trace, Any] = _CACHE["long"]
    return out


@settings(max_examples=5, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.02, 0.4))
def test_chunked_estimate_with_cross_axis_effects(synth: Any, start: float,
                                                  length: float) -> None:
    """The chunking contract with cross-axis effects on both axes (two Jacobi re-runs): a chunk
    with WARMUP_SAMPLES prepended equals the whole trace to 1e-9 of the force scale."""
    model, big, whole = _long(synth)
    w = WARMUP_SAMPLES(FS)
    a = w + int(start * (big.n - w - 10))
    b = min(big.n, a + max(int(length * big.n), 5))
    part = estimate(big.slice(a - w, b), _machine(synth), model)
    for ax in whole.force_n:
        scale = max(1.0, float(np.max(np.abs(whole.force_n[ax]))))
        assert np.max(np.abs(part.force_n[ax][w:] - whole.force_n[ax][a:b])) <= 1e-9 * scale
