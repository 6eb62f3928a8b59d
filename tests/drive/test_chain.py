"""The whole chain on a synthetic multi-effect plant: identification, estimation, chunking."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spindlewatch.drive.estimate import (
    LOOKAHEAD_SAMPLES,
    WARMUP_SAMPLES,
    direct_motor_force,
    estimate,
    model_lookahead_samples,
    model_warmup_samples,
)
from spindlewatch.drive.identify import IdentificationError, identify
from spindlewatch.drive.metrics import lowpass_zero_phase
from spindlewatch.drive.model import DriveModel, trace_checksum
from spindlewatch.machine import MachineDescription
from spindlewatch.traces.trace import AxisTrace, Trace

FS = 250.0
J, C1, C2, VS, C4, G = 0.01, 0.6, 0.2, 2.0, 1.5e-3, 3.0


def _plant(cfg: Any, force: np.ndarray | None = None) -> Any:
    kF = cfg.force_per_torque

    def torque(a: str, x: np.ndarray, v: np.ndarray, acc: np.ndarray, t: np.ndarray) -> Any:
        r = cfg.motor_rad_per_mm
        a_late = np.concatenate([acc[:1], acc[:-1]])  # one-cycle transport delay of the drive
        s = np.tanh(v / 0.02)
        tau = J * r * a_late + s * (C1 + C2 * np.exp(-np.abs(v) / VS)) + C4 * v
        tau += 0.03 * np.cos(24 * x * r)
        if cfg.vertical:
            tau += G
        if force is not None:
            tau += cfg.tool_force_sign * force / kF
        return tau

    return torque


def _machine(synth: Any) -> MachineDescription:
    return synth.machine(FS, x=synth.CFG, z=synth.CFG_Z)


def _ident_trace(synth: Any) -> Trace:
    xs = synth.speed_profile([0.5, 1, 2, 4, 8, 16, 32, 64, 100], FS)
    tx = synth.make_trace({"x": xs}, _plant(synth.CFG), FS)
    tz = synth.make_trace({"z": xs * 0.5}, _plant(synth.CFG_Z), FS)
    return Trace(time_s=tx.time_s, axes={"x": tx.axes["x"], "z": tz.axes["z"]},
                 spindle_rpm=tx.spindle_rpm)


def _process_trace(synth: Any, seed: int = 0) -> tuple[Trace, dict[str, np.ndarray]]:
    xs = synth.speed_profile([5, 12, 40], FS, hold_s=3.0, rest_s=1.0)
    n = xs.size
    t = np.arange(n) / FS
    rng = np.random.default_rng(seed)
    fx = np.where((t > 2) & (t < 9), 400 + 150 * np.sin(2 * np.pi * 0.7 * t), 0.0)
    fz = np.where((t > 4) & (t < 12), -300 + 50 * rng.standard_normal(n).cumsum() / 50, 0.0)
    tx = synth.make_trace({"x": xs}, _plant(synth.CFG, fx), FS)
    tz = synth.make_trace({"z": xs * 0.5}, _plant(synth.CFG_Z, fz), FS)
    ref = {"x": fx, "z": fz}
    return Trace(time_s=t, axes={"x": tx.axes["x"], "z": tz.axes["z"]},
                 spindle_rpm=np.full(n, 1000.0), ref_force_n=ref), ref


def _identified(synth: Any) -> tuple[DriveModel, Any]:
    res = identify(_ident_trace(synth), _machine(synth))
    return res.model, res


def test_identify_recovers_plant(synth: Any) -> None:
    model, _ = _identified(synth)
    fx = model.axes["x"].effects["friction"]
    # transient-free constant-velocity segments: Coulomb/Stribeck within 3 %, v_s within 5 %
    assert fx.coulomb_nm == pytest.approx(C1, rel=0.03)
    assert fx.stribeck_nm == pytest.approx(C2, rel=0.03)
    assert fx.stribeck_speed_mm_s == pytest.approx(VS, rel=0.05)
    assert model.axes["x"].effects["inertia"].inertia_kgm2 == pytest.approx(J, rel=0.02)
    assert model.axes["z"].effects["gravity"].weight_torque_nm == pytest.approx(G, rel=1e-3)
    assert "gravity" not in model.axes["x"].effects  # chosen from the axis configuration
    rip = model.axes["x"].effects["ripple"]
    assert 24 in rip.motor_harmonics
    # the whole chain explains the air-cut torque to < 3 % of its RMS (what remains: the plant's
    # smooth presliding sign tanh(v/0.02) near reversals vs the model's sharper one)
    m = model.axes["x"].metrics["axis"]
    assert m["rms_residual_nm"] < 0.03 * m["rms_torque_nm"]


def test_identify_refuses_trace_without_motion(synth: Any) -> None:
    n = 2000
    still = AxisTrace(np.full(n, 0.3), np.full(n, 12.0), np.full(n, 12.0))
    tr = Trace(time_s=np.arange(n) / FS, axes={"x": still}, spindle_rpm=np.zeros(n))
    with pytest.raises(IdentificationError, match="no axis of the trace moves"):
        identify(tr, _machine(synth))


def test_estimate_recovers_process_force_and_sign(synth: Any) -> None:
    model, _ = _identified(synth)
    tr, ref = _process_trace(synth)
    m = _machine(synth)
    est = estimate(tr, m, model, components=True)
    for a in ("x", "z"):
        err = lowpass_zero_phase(est.force_n[a] - ref[a], FS)
        # 1 Hz filtered error (seed 000's filtered figure) < 8 % of the force RMS; what remains
        # is the plant's smooth presliding sign near stops (outside the model class) and loads
        # acting at the moment an axis stops (taken for held offset up to the breakaway range)
        assert np.sqrt(np.mean(err**2)) < 0.08 * np.sqrt(np.mean(ref[a] ** 2)), a
    # z moves the tool: F_tool = -F_drive (the plant adds +F_drive/k_F to the torque); the
    # naive force uses the same sign rule, so its change at load onset has the load's sign
    on = np.abs(ref["z"]) > 0
    assert np.corrcoef(est.force_n["z"], ref["z"])[0, 1] > 0.95
    d = direct_motor_force(tr, m)["z"]
    k = int(np.argmax(on))
    assert np.sign(d[k + 5] - d[k - 5]) == np.sign(ref["z"][k + 5])
    # components: process torque + every effect torque == measured torque (exact identity)
    for a in ("x", "z"):
        c = est.components[a]
        total = sum(v for k, v in c.items())
        assert np.allclose(total, tr.axes[a].torque_nm, atol=1e-9)


def test_model_json_round_trip_same_estimate(synth: Any) -> None:
    model, _ = _identified(synth)
    back = DriveModel.from_json(model.to_json())
    tr, _ = _process_trace(synth)
    e1 = estimate(tr, _machine(synth), model)
    e2 = estimate(tr, _machine(synth), back)
    for a in e1.force_n:
        assert np.array_equal(e1.force_n[a], e2.force_n[a])
    assert back.trace_sha256 == trace_checksum(_ident_trace(synth))
    assert len(back.trace_sha256) == 64


def test_model_rejects_unknown_effect(synth: Any) -> None:
    model, _ = _identified(synth)
    d = model.to_dict()
    d["axes"]["x"]["chain"].append({"name": "warp_drive", "params": {}})
    with pytest.raises(ValueError, match="not registered"):
        DriveModel.from_dict(d)


_CHUNK_CACHE: dict[str, Any] = {}


def _chunk_setup(synth: Any) -> Any:
    if "m" not in _CHUNK_CACHE:
        model, _ = _identified(synth)
        tr, _ = _process_trace(synth, seed=1)
        # a long trace (several standstills, > 60 s) so chunks start mid-rest and mid-move
        reps = 4
        n = tr.n
        cat = {a: AxisTrace(np.tile(ax.torque_nm, reps),
                            np.concatenate([ax.pos_mm + 0.0 * k for k in range(reps)]),
                            np.concatenate([ax.pos_set_mm for _ in range(reps)]))
               for a, ax in tr.axes.items()}
        big = Trace(time_s=np.arange(n * reps) / FS, axes=cat,
                    spindle_rpm=np.zeros(n * reps))
        # the transfer stage in its time-aligned mode (reads 2 future samples), so the chunk
        # property below also covers the lookahead part of the contract
        eff = dict(model.axes["x"].effects)
        tp = eff["transfer"]
        # (the synthetic plant is rigid: the measured acceleration carries the whole inertia)
        eff["transfer"] = replace(tp, taps_nm_per_mm_s2=(J * synth.CFG.motor_rad_per_mm,),
                                  setpoint_share=0.0, lookahead_samples=2)
        model = replace(model, axes={**model.axes, "x": replace(model.axes["x"], effects=eff)})
        whole = estimate(big, _machine(synth), model)
        _CHUNK_CACHE.update(m=model, big=big, whole=whole)
    return _CHUNK_CACHE["m"], _CHUNK_CACHE["big"], _CHUNK_CACHE["whole"]


@settings(max_examples=8, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.02, 0.4))
def test_chunked_estimate_equals_whole_trace(synth: Any, start: float, length: float) -> None:
    model, big, whole = _chunk_setup(synth)
    # the per-model warm-up (what the streaming service prepends), not the global bound
    w = model_warmup_samples(model, FS)
    assert w < WARMUP_SAMPLES(FS)
    la = model_lookahead_samples(model)
    assert la == LOOKAHEAD_SAMPLES(FS) == 2
    a = w + int(start * (big.n - w - 10))
    b = min(big.n, a + max(int(length * big.n), 5))
    # contract: estimate(slice(a - w, b + l)), first w and last l samples dropped (at the
    # trace's end fewer than l exist: the whole trace sees the same end there)
    e = min(big.n, b + la)
    part = estimate(big.slice(a - w, e), _machine(synth), model)
    for ax in whole.force_n:
        got = part.force_n[ax][w:w + (b - a)]
        ref = whole.force_n[ax][a:b]
        scale = max(1.0, float(np.max(np.abs(whole.force_n[ax]))))
        # contract: equal to 1e-9 relative to the trace's force scale (here ~2 kN; the process
        # force is a difference of effect torques of that size): only float rounding differs
        assert np.max(np.abs(got - ref)) <= 1e-9 * scale


def test_lookahead_is_needed(synth: Any) -> None:
    """Without the 2 appended samples the last ones of a chunk differ: the lookahead is real."""
    model, big, whole = _chunk_setup(synth)
    w = model_warmup_samples(model, FS)
    # a chunk ending where the axis accelerates hardest (beyond the warm-up of the first rep)
    acc = np.abs(np.diff(big.axes["x"].pos_mm, 2))
    b = 2 * w + 1 + int(np.argmax(acc[2 * w:]))
    part = estimate(big.slice(b - 2 * w, b), _machine(synth), model)
    d = np.abs(part.force_n["x"][-2:] - whole.force_n["x"][b - 2:b])
    assert float(np.max(d)) > 1e-6


def test_warmup_is_needed(synth: Any) -> None:
    """Without warm-up the chunk start differs: the property above is not vacuous."""
    model, big, whole = _chunk_setup(synth)
    # start 0.3 s into a rest of the second half: the standstill stage holds the torque it
    # captured after the stop, which a chunk without warm-up has not seen
    moving = np.abs(np.diff(big.axes["x"].pos_set_mm)) > 0
    stops = np.flatnonzero(moving[:-1] & ~moving[1:])
    a = int(stops[stops > big.n // 2][0]) + int(0.3 * FS)
    part = estimate(big.slice(a, big.n), _machine(synth), model)
    assert np.max(np.abs(part.force_n["x"] - whole.force_n["x"][a:])) > 1e-3
    assert math.isfinite(float(np.max(np.abs(part.force_n["x"]))))
