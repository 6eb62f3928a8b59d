"""Step 4, add: insert the named module into the chain, refit, write the new model version.

Two modes (chosen by ``diagnose``):

- ``refit`` (the base model was fitted to this trace, e.g. ``--base basic``): the whole axis chain
  (base effects + every effect added so far) is re-identified on the trace by
  :func:`spindlewatch.drive.identify.identify` (backfitting: the joint least-squares fit of all
  modules, each by its own fit function);
- ``fixed`` (a given model, identified on another trace): the given modules stay as they are (they
  are the model under test); the added modules are fitted to the gap, by backfitting among
  themselves (``sweeps`` passes, each module refitted on the gap the others leave).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from spindlewatch.diagnosis.catalogue import CANDIDATES
from spindlewatch.diagnosis.compare import AxisResidual, axis_residual
from spindlewatch.drive.effects.base import FitContext, FloatArray
from spindlewatch.drive.identify import identify
from spindlewatch.drive.registry import chain_order
from spindlewatch.machine import MachineDescription
from spindlewatch.traces.trace import Trace

BASIC_EFFECTS = ("gravity", "friction", "inertia")
"""The basic model: Coulomb + viscous friction, inertia (through the drive-control model),
gravity on vertical axes."""
BASIC_OPTIONS: dict[str, dict[str, Any]] = {
    "friction": {"stribeck": False, "position_dependent": False}}


REFIT_SWEEPS = 12
"""Backfitting sweeps of the refit: added friction-like modules are strongly correlated with the
Coulomb/viscous terms (a Stribeck hump vs the Coulomb level), and backfitting converges linearly
at a rate set by that correlation; 12 sweeps bring the joint fit to within 1e-3 of its optimum
on the test cases (3, identify's default, leave structure another candidate would pick up)."""


def axis_only(trace: Trace, axis: str) -> Trace:
    """The trace with only ``axis`` (same samples, no reference force)."""
    return Trace(time_s=trace.time_s, axes={axis: trace.axes[axis]},
                 spindle_rpm=trace.spindle_rpm, tool_length_mm=trace.tool_length_mm,
                 ref_force_n=None, meta={})


def basic_names(machine: MachineDescription, axis: str) -> list[str]:
    """The basic effects of an axis (gravity only on vertical axes), in chain order."""
    cfg = machine.axes[axis]
    return chain_order([n for n in BASIC_EFFECTS if n != "gravity" or cfg.vertical])


def refit_axis(trace: Trace, machine: MachineDescription, axis: str,
               names: list[str]) -> dict[str, Any]:
    """Re-identify the axis chain ``names`` on ``trace`` (mode ``refit``); name -> params.

    When the backlash module profiled the friction's sign width jointly with its gap model
    (``ReversalParams.has_sign_correction``), the chain is identified once more with that width
    written into the friction (option ``sign_speed_mm_s``) and the profile off, so the model
    carries it where it belongs (effects/reversal.py, ``profile_sign_speed``)."""
    res = identify(axis_only(trace, axis), machine, effects={axis: list(names)},
                   options=BASIC_OPTIONS, sweeps=REFIT_SWEEPS)
    chain = dict(res.model.axes[axis].effects)
    rh = chain.get("reversal_hysteresis")
    if rh is not None and "friction" in chain and getattr(rh, "has_sign_correction", False):
        v_s = float(rh.sign_speed_mm_s)
        opts = {**BASIC_OPTIONS, "friction": {**BASIC_OPTIONS["friction"], "sign_speed_mm_s": v_s},
                "reversal_hysteresis": {"friction_sign_speed_mm_s": v_s,
                                        "profile_sign_speed": False,
                                        "sign_speed_before_mm_s": rh.base_sign_speed_mm_s}}
        res = identify(axis_only(trace, axis), machine, effects={axis: list(names)},
                       options=opts, sweeps=REFIT_SWEEPS)
        chain = dict(res.model.axes[axis].effects)
    return chain


def fit_options(res: AxisResidual, base: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Per-candidate fit options derived from the gap and the base chain."""
    opts: dict[str, dict[str, Any]] = {"load_dependent_friction": {
        "other_force_n": res.other_force_n, "gap_lowpass": res.reference_torque is not None}}
    if "inertia" in base:
        opts["inertia_mismatch"] = {"base_inertia": base["inertia"]}
    fr = base.get("friction")
    if fr is not None and hasattr(fr, "sign_speed_mm_s"):
        # the width the backlash module's sign-width profile starts from (effects/reversal.py)
        opts["reversal_hysteresis"] = {"friction_sign_speed_mm_s": float(fr.sign_speed_mm_s)}
    return opts


def fit_added(trace: Trace, machine: MachineDescription, axis: str, fixed: Mapping[str, Any],
              added: Mapping[str, Any], sweeps: int = 2,
              other_force_n: Mapping[str, FloatArray] | None = None) -> dict[str, Any]:
    """Mode ``fixed``: refit the ``added`` modules (name -> params or None) on the gap the fixed
    chain leaves, by backfitting; returns the whole chain name -> params in chain order.
    ``other_force_n``: the other axes' forces on the tool [N] (cross-axis effects)."""
    cur = {k: v for k, v in added.items() if v is not None}
    todo = list(added)
    for _ in range(max(sweeps, 1)):
        for name in todo:
            chain = {**fixed, **{k: v for k, v in cur.items() if k != name}}
            chain = {k: chain[k] for k in chain_order(list(chain))}
            res = axis_residual(trace, machine, chain, axis, other_force_n=other_force_n)
            cand = CANDIDATES[name]
            fctx = FitContext(res.sig.config, axis, res.sig.fs, res.components, res.rows,
                              fit_options(res, fixed).get(name, {}))
            cur[name] = cand.fit(res.sig, res.residual, fctx).params
    full = {**fixed, **cur}
    return {k: full[k] for k in chain_order(list(full))}
