"""Process force on the tool from a trace and an identified drive model.

Chain (per axis, effects in registry order; seed 000 Figure 1)::

    r_0 = tau_motor;   r_k = r_{k-1} - effect_k.predict(sig, ChainContext(r_{k-1}, torques so far))
    tau_p = r_K                                        process torque at the motor [N*m]
    F_drive = k_F tau_p,  k_F = 2 pi eta i / p         axial force on the axis [N]
    F_tool = s F_drive,   s = +1 (axis moves the workpiece) / -1 (moves the tool)     [N]

Cross-axis effects (``cross_axis = True``, e.g. friction growing with the normal force the OTHER
axes' process force puts on the guideways) read the other axes' force estimates
(``ChainContext.other_force_n``). Recurrent decoupling (Dolen, seed 001 Fig. 2): a first pass runs
every chain with no cross-axis input; then only the chains of axes with a cross-axis effect are
re-run with the other axes' forces of the previous pass, once when one axis has such effects (the
others do not depend on it: exact), ``CROSS_AXIS_ITERATIONS`` times (Jacobi) when several have
(the error contracts by the friction coefficient mu per iteration: ~mu^3 after two). Models
without such effects run one pass, unchanged.

Chunkable: every effect has bounded memory (<= WARMUP_S s) and reads at most 2 future samples, so
``estimate(trace.slice(a - w, b + l))`` with the first ``w >= WARMUP_SAMPLES(fs)`` and the last
``l >= LOOKAHEAD_SAMPLES(fs)`` (2) samples dropped equals the whole-trace result on [a, b) to
rounding (tests/drive/test_chunking.py).

Methods: "chain" (this module) and, from seed 001, "dolen" and "observer": those live in
``drive.dolen`` / ``drive.observer`` and expose ``estimate_force(trace, machine, model) ->
{axis: force on the tool [N]}``; they are imported only when asked for.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from spindlewatch.drive.effects.base import ChainContext, FloatArray
from spindlewatch.drive.model import DriveModel
from spindlewatch.drive.periodic import PeriodicOptions, apply_periodic
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.drive.stalled import StalledAxisOptions, reconstruct
from spindlewatch.machine import MachineDescription
from spindlewatch.traces.trace import Trace

WARMUP_S = 60.0
"""Longest memory any effect may have [s] (each effect's ``warmup_s`` is checked against it)."""

METHODS: dict[str, str] = {
    "dolen": "spindlewatch.drive.dolen:estimate_force",
    "observer": "spindlewatch.drive.observer:estimate_force",
}


def WARMUP_SAMPLES(fs: float) -> int:
    """Samples to prepend to a chunk so its estimate equals the whole-trace one [-]."""
    return math.ceil(WARMUP_S * fs) + 4


LOOKAHEAD = 2
"""Most future samples any effect may read (the transfer stage's time-aligned acceleration)."""


def LOOKAHEAD_SAMPLES(fs: float) -> int:
    """Samples to append to a chunk [-]: ``estimate(trace.slice(a - w, b + l))`` with the first
    ``w >= WARMUP_SAMPLES(fs)`` and the last ``l >= LOOKAHEAD_SAMPLES(fs)`` samples dropped equals
    the whole-trace result on [a, b) to 1e-9 of the force scale. A fixed number of samples (2,
    independent of fs); the last l samples of a whole trace get the causal acceleration (the
    position continued by the quadratic through its last three samples; transfer.py)."""
    return LOOKAHEAD


def model_lookahead_samples(model: DriveModel) -> int:
    """Future samples ``estimate`` reads with THIS model [-] (0 for a causal chain): the largest
    ``lookahead_samples`` of its effects; no stage filters another's output non-causally, so
    lookaheads do not add up (a cross-axis pass reads the other axes' forces at the same n)."""
    la = [int(getattr(e, "lookahead_samples", 0)) for m in model.axes.values()
          for e in m.effects.values()]
    return max(la, default=0)


@dataclass
class ForceEstimate:
    """time_s [s]; force_n : axis -> process force ON THE TOOL [N]; components : axis ->
    effect -> torque [N*m] (plus "process" torque) when asked for; method : which estimator."""

    time_s: FloatArray
    force_n: dict[str, FloatArray]
    components: dict[str, dict[str, FloatArray]] = field(default_factory=dict)
    method: str = "chain"
    crossref: dict[str, npt.NDArray[np.bool_]] = field(default_factory=dict)
    """axis -> samples where the axis is stalled while the other XY axis cuts (chain only;
    ``drive.stalled``), for display."""
    crossref_force_n: dict[str, FloatArray] = field(default_factory=dict)
    """axis -> the cross-reference force on the tool on those samples [N] (0 elsewhere); with
    ``StalledAxisOptions.replace`` it is in ``force_n`` too and its torque equivalent
    (chain process torque minus the replaced one) is components[axis]["crossref"]."""


def trace_fs(trace: Trace) -> float:
    """The trace's sample rate [Hz], rounded to 1e-6 Hz so chunks and whole traces agree."""
    return float(np.round(trace.fs, 6))


CROSS_AXIS_ITERATIONS = 2
"""Re-runs of the cross-axis chains when more than one axis has a cross-axis effect [-]."""


def is_cross_axis(effects: Mapping[str, Any]) -> bool:
    """True when an effect of the chain reads the other axes' forces (``cross_axis = True``)."""
    return any(bool(getattr(e, "cross_axis", False)) for e in effects.values())


def run_chain(sig: AxisSignals, effects: Mapping[str, Any],
              other_force_n: Mapping[str, FloatArray] | None = None
              ) -> tuple[FloatArray, dict[str, FloatArray]]:
    """(process torque [N*m], effect torques by name) of one axis; ``other_force_n``: the other
    axes' process forces on the tool [N] for cross-axis effects (ChainContext.other_force_n)."""
    r = sig.torque_nm.copy()
    comps: dict[str, FloatArray] = {}
    others: Mapping[str, FloatArray] = {} if other_force_n is None else other_force_n
    for name, eff in effects.items():
        if eff.warmup_s > WARMUP_S:
            raise ValueError(f"effect {name!r} has memory {eff.warmup_s} s > WARMUP_S = "
                             f"{WARMUP_S} s; chunked estimation would not be exact")
        tau = eff.predict(sig, ChainContext(r, comps, others))
        r -= tau
        comps[name] = tau
    return r, comps


def check_compatible(trace: Trace, machine: MachineDescription, model: DriveModel) -> None:
    """Raise ValueError (what, how to fix) when trace, machine and model do not fit together."""
    fs = trace_fs(trace)
    if abs(fs - model.fs_hz) > 0.01 * model.fs_hz:
        raise ValueError(f"the trace is sampled at {fs:g} Hz but the drive model was identified at "
                         f"{model.fs_hz:g} Hz; identify a model from an air cut at {fs:g} Hz")
    missing = [a for a in trace.axis_names if a not in model.axes]
    if missing:
        raise ValueError(f"the drive model has no chain for axis/axes {missing} of the trace; "
                         "identify from an air cut that moves them")
    nocfg = [a for a in trace.axis_names if a not in machine.axes]
    if nocfg:
        raise ValueError(f"machine {machine.name!r} describes no axis {nocfg} present in the "
                         "trace; add [axes.<name>] to the machine description")


DEFAULT_STALLED = StalledAxisOptions()


def model_warmup_s(model: DriveModel, stalled: StalledAxisOptions | None = DEFAULT_STALLED, *,
                   crossref: bool = False) -> float:
    """Memory of ``estimate(trace, machine, model, stalled=stalled)`` [s] for THIS model.

    w = DriveModel.warmup_s (max over axes of the sum of the effects' ``warmup_s`` given their
    fitted parameters; e.g. the standstill's hold_s + fade_s + settling), plus per cross-axis
    chain (an effect with ``cross_axis = True``) its re-runs times the memory from that effect
    to the chain's end, plus, when the stalled-axis stage changes what is asked for
    (``stalled.replace``, or ``crossref=True`` for ``ForceEstimate.crossref`` /
    ``crossref_force_n``), that stage's mean_window_s + ln(1e12) (memory_s + speed_loop_s).
    With the default (flag-only) stage ``force_n`` and ``components`` do not depend on it."""
    w = model.warmup_s
    cross = [m for m in model.axes.values()
             if any(getattr(e, "cross_axis", False) for e in m.effects.values())]
    reruns = 1 if len(cross) == 1 else 2  # estimate's cross-axis pass (CROSS_AXIS_ITERATIONS)
    for m in cross:
        effs = list(m.effects.values())
        k = next(i for i, e in enumerate(effs) if getattr(e, "cross_axis", False))
        w = max(w, model.warmup_s + reruns * sum(float(e.warmup_s) for e in effs[k:]))
    if (stalled is not None and (stalled.replace or crossref)
            and "x" in model.axes and "y" in model.axes):
        w += stalled.mean_window_s + math.log(1e12) * (stalled.memory_s + stalled.speed_loop_s)
    return float(w)


def model_warmup_samples(model: DriveModel, fs: float,
                         stalled: StalledAxisOptions | None = DEFAULT_STALLED, *,
                         crossref: bool = False) -> int:
    """Samples to prepend to a chunk estimated with ``model`` [-]: ``ceil(model_warmup_s * fs)
    + 4`` (the +4: causal differences and rounding). ``estimate(trace.slice(a - w, b))`` with
    the first w samples dropped equals the whole-trace ``force_n`` (and components) on [a, b)
    to 1e-9 of the force scale; never more than needed for this model's parameters, usually
    far less than ``WARMUP_SAMPLES(fs)`` (the bound for any model)."""
    return math.ceil(model_warmup_s(model, stalled, crossref=crossref) * fs) + 4


def estimate(trace: Trace, machine: MachineDescription, model: DriveModel, *,
             method: str = "chain", components: bool = False,
             stalled: StalledAxisOptions | None = DEFAULT_STALLED,
             periodic: PeriodicOptions | None = None) -> ForceEstimate:
    """Process force on the tool [N] per axis (module doc); ``components`` adds effect torques.

    ``periodic`` (chain only, whole traces): the periodic output stage (``drive.periodic``):
    while the spindle turns at a constant speed the force is kept at the spindle harmonics only,
    with the exact harmonic acceleration in place of the transfer stage's FIR; the components
    get the change as "periodic" (torque equivalent) and "process" follows the new force.
    Not part of the chunking contract (its memory is one window, ``PeriodicOptions``).

    ``stalled`` (chain only): options of the stalled-axis stage (``drive.stalled``): an X/Y axis
    at standstill while the other one cuts is detected, flagged in ``ForceEstimate.crossref`` and
    its cross-reference force given in ``crossref_force_n`` (with ``replace=True`` also put into
    ``force_n``); None switches the stage off."""
    check_compatible(trace, machine, model)
    if method != "chain":
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; choose chain, {', '.join(METHODS)}")
        mod, fn = METHODS[method].split(":")
        try:
            f: Callable[..., Mapping[str, FloatArray]] = getattr(importlib.import_module(mod), fn)
        except (ImportError, AttributeError) as e:
            raise ValueError(f"method {method!r} is not available ({METHODS[method]}: {e})") from e
        forces = {a: np.asarray(v, dtype=np.float64) for a, v in f(trace, machine, model).items()}
        return ForceEstimate(trace.time_s, forces, {}, method)
    fs = trace_fs(trace)
    out: dict[str, FloatArray] = {}
    comps_out: dict[str, dict[str, FloatArray]] = {}
    sigs: dict[str, AxisSignals] = {}
    for a in trace.axis_names:
        cfg = machine.axes[a]
        sig = sigs[a] = AxisSignals.from_trace(trace, a, cfg, fs=fs)
        tau_p, comps = run_chain(sig, model.axes[a].effects)
        out[a] = tau_p * (cfg.force_per_torque * cfg.tool_force_sign)
        if components:
            comps_out[a] = {**comps, "process": tau_p}
    cross = [a for a in trace.axis_names if is_cross_axis(model.axes[a].effects)]
    if cross:
        iters = 1 if len(cross) == 1 else CROSS_AXIS_ITERATIONS
        _check_cross_memory(model, trace.axis_names, cross, iters)
        for _ in range(iters):
            prev = dict(out)
            for a in cross:
                cfg = machine.axes[a]
                tau_p, comps = run_chain(sigs[a], model.axes[a].effects,
                                         {b: f for b, f in prev.items() if b != a})
                out[a] = tau_p * (cfg.force_per_torque * cfg.tool_force_sign)
                if components:
                    comps_out[a] = {**comps, "process": tau_p}
    flags: dict[str, npt.NDArray[np.bool_]] = {}
    cr_force: dict[str, FloatArray] = {}
    if stalled is not None and "x" in sigs and "y" in sigs:
        st = {a: _standstill_mask(sigs[a], model.axes[a].effects, stalled) for a in ("x", "y")}
        for p, q in (("x", "y"), ("y", "x")):
            cand = st[q] & ~st[p]
            if not cand.any():
                continue
            res = reconstruct(out[p], known_axis=p, stalled_q=st[q], running_p=~st[p],
                              own_force_n=out[q],
                              breakaway_n=_breakaway_n(model.axes[q].effects, machine.axes[q]),
                              spindle_rpm=trace.spindle_rpm, vx_mm_s=sigs["x"].v_set,
                              vy_mm_s=sigs["y"].v_set, fs=fs,
                              options=stalled)
            if not res.window.any():
                continue
            flags[q] = res.window
            cr_force[q] = res.force_n
            if not stalled.replace:
                continue
            new = np.where(res.window, res.force_n, out[q])
            if components:
                k = machine.axes[q].force_per_torque * machine.axes[q].tool_force_sign
                tau_new = new / k
                comps_out[q]["crossref"] = comps_out[q]["process"] - tau_new
                comps_out[q]["process"] = tau_new
            out[q] = new
    if periodic is not None:
        ks = {a: machine.axes[a].force_per_torque * machine.axes[a].tool_force_sign
              for a in out}
        new_f = apply_periodic(out, {a: sigs[a].pos_mm for a in out},
                               {a: sigs[a].pos_set_mm for a in out}, trace.spindle_rpm, fs,
                               periodic, {a: model.axes[a].effects.get("transfer") for a in out},
                               ks)
        if components:
            for a in out:
                comps_out[a]["periodic"] = (out[a] - new_f[a]) / ks[a]
                comps_out[a]["process"] = new_f[a] / ks[a]
        out = new_f
    return ForceEstimate(trace.time_s, out, comps_out, "chain", flags, cr_force)


def _check_cross_memory(model: DriveModel, axes: Sequence[str], cross: Sequence[str],
                        iters: int) -> None:
    """Refuse a model whose cross-axis re-runs would make chunked estimation inexact.

    Memory of a chain: M_a = the largest ``warmup_s`` of its effects (the single-pass contract).
    A re-run of axis a reads the other axes' previous-pass forces through the part of its chain
    from the first cross-axis effect on (tail_a = sum of those effects' ``warmup_s``), so
    M_a^(k) = max(M_a, tail_a + max_{b != a} M_b^(k-1)), M^(0) = M; every M_a^(iters) must stay
    <= WARMUP_S."""
    mem = {a: max((float(e.warmup_s) for e in model.axes[a].effects.values()), default=0.0)
           for a in axes}
    tail: dict[str, float] = {}
    first: dict[str, str] = {}
    for a in cross:
        effs = list(model.axes[a].effects.items())
        k = next(i for i, (_, e) in enumerate(effs) if getattr(e, "cross_axis", False))
        first[a] = effs[k][0]
        tail[a] = sum(float(e.warmup_s) for _, e in effs[k:])
    cur = dict(mem)
    for _ in range(iters):
        cur = {a: (max(mem[a], tail[a] + max((cur[b] for b in axes if b != a), default=0.0))
                   if a in tail else cur[a]) for a in axes}
    for a in cross:
        if cur[a] > WARMUP_S:
            raise ValueError(
                f"axis {a}: cross-axis effect {first[a]!r} (memory {tail[a]:g} s with the "
                f"modules after it) reads the other axes' forces, whose chains remember "
                f"{max(mem[b] for b in axes if b != a):g} s: {cur[a]:g} s after {iters} "
                f"re-run(s) exceeds WARMUP_S = {WARMUP_S} s, so chunked estimation would not "
                "be exact; give the cross-axis effect a shorter memory or place it last")


def _breakaway_n(effects: Mapping[str, Any], cfg: Any) -> float:
    """F_B = k_F (c1 + c2) [N]: the friction model at zero speed (inf without a friction stage)."""
    fr = effects.get("friction")
    if fr is None or not hasattr(fr, "coulomb_nm"):
        return math.inf
    return float(cfg.force_per_torque * (fr.coulomb_nm + max(fr.stribeck_nm, 0.0)))


def _standstill_mask(sig: AxisSignals, effects: Mapping[str, Any],
                     opts: StalledAxisOptions) -> npt.NDArray[np.bool_]:
    """Standstill from the SETPOINT speed through the chain's PT1 (its own standstill stage when
    the model has one, else ``opts.speed_loop_s`` / ``opts.threshold_mm_s``)."""
    eff = effects.get("standstill")
    if eff is not None and hasattr(eff, "mask"):
        return np.asarray(eff.mask(sig), np.bool_)
    from spindlewatch.drive.effects.standstill import pt1

    vf = pt1(sig.v_set, opts.speed_loop_s, sig.fs)
    return np.asarray(np.abs(vf) < opts.threshold_mm_s, np.bool_)


def direct_motor_force(trace: Trace, machine: MachineDescription) -> dict[str, FloatArray]:
    """The naive estimate: motor torque converted with lead, ratio, efficiency, sign [N]."""
    return {a: trace.axes[a].torque_nm * (machine.axes[a].force_per_torque
                                          * machine.axes[a].tool_force_sign)
            for a in trace.axis_names if a in machine.axes}
