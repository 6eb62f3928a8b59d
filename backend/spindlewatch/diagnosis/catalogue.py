"""The catalogue of candidate effects: each a physical drive-chain module with its own parameters,
registered in the drive registry (``default=False``: ``identify`` fits them only when named).

| name | equation (torque at the motor) | revealing coordinate |
|---|---|---|
| stribeck_friction | s(v) c2 exp(-abs(v)/v_S) | speed |
| position_dependent_friction | s(v) g(x), g half-range Fourier series | position |
| position_periodic_ripple | w(abs(v)/lambda) A cos(2 pi x/lambda + phi) | position modulo lambda |
| reversal_hysteresis | gap box A sgn(v) + impact v_c h(t - t_c), or A s_dir exp(-(d/d0)^q) | d |
| thermal_drift | (A s(v) + B v)(1 - exp(-(t - t0)/T)) | elapsed time |
| load_dependent_friction | mu s(v) F_perp / k_F (F_perp: other axes' force) | F_perp |
| inertia_mismatch | dJ r a_model (base model's G) | setpoint acceleration |

Chain positions (registry ``order``): after friction (20) for the friction-like ones, after inertia
(30) for the mass, after the built-in ripple (40) for the periodic ripple, load-dependent friction
last as a post stage (it reads the running residual).
Importing this module registers them (idempotent); a model file that uses them is read back after
``import spindlewatch.diagnosis``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from spindlewatch.diagnosis.effects import (
    inertia_mismatch,
    load_friction,
    periodic_ripple,
    position_friction,
    reversal,
    stribeck,
    thermal,
)
from spindlewatch.diagnosis.effects._common import direction_sign, reversal_distance
from spindlewatch.drive.effects.base import FloatArray
from spindlewatch.drive.registry import REGISTRY, EffectSpec, FitFn, register_effect
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import AxisConfig

Summary = Callable[[Any, AxisConfig, Mapping[str, Any]], dict[str, float]]
Coordinate = Callable[[AxisSignals, Any, Mapping[str, Any]], tuple[str, FloatArray, bool]]


@dataclass(frozen=True)
class Candidate:
    """One catalogue entry.

    name : registry name; params_cls, fit, order, post : its drive-registry entry
    needs : "air" (any trace), "load" (a trace with process load and a reference force),
        "base_model" (a given model identified on another trace: an inertia to compare with)
    n_params : free parameters (for the information criterion)
    equation : the torque model in words/symbols; coordinate_label : axis title of its plot
    summary(params, config, base_effects) -> physical figures (always ``amplitude_nm``)
    coordinate(sig, params, extra) -> (label, x, signed): the revealing coordinate; ``signed``:
        residual and effect are multiplied by the direction sign before plotting
    rows : "const" (fitted and judged at constant setpoint speed, away from the acceleration
        transients the inertia module owns) or "moving" (every moving sample)
    """

    name: str
    params_cls: type[Any]
    fit: FitFn
    order: float
    post: bool
    needs: str
    n_params: int
    equation: str
    summary: Summary
    coordinate: Coordinate
    rows: str = "const"


def _kf(cfg: AxisConfig) -> float:
    return cfg.force_per_torque


def _sum_stribeck(p: Any, cfg: AxisConfig, base: Mapping[str, Any]) -> dict[str, float]:
    return {"amplitude_nm": p.stribeck_nm, "amplitude_n": p.stribeck_nm * _kf(cfg),
            "stribeck_speed_mm_s": p.stribeck_speed_mm_s}


def _sum_posfric(p: Any, cfg: AxisConfig, base: Mapping[str, Any]) -> dict[str, float]:
    x = np.linspace(p.x0_mm, p.x1_mm, 2001)
    g = p.profile(x)
    amp = 0.5 * float(g.max() - g.min())
    return {"amplitude_nm": amp, "amplitude_n": amp * _kf(cfg),
            "rms_nm": float(np.sqrt(np.mean(g * g))), "x_max_mm": float(x[np.argmax(g)]),
            "x_min_mm": float(x[np.argmin(g)]), "order": float(len(p.cos_nm))}


def _sum_ripple(p: Any, cfg: AxisConfig, base: Mapping[str, Any]) -> dict[str, float]:
    lam = p.period_mm
    return {"amplitude_nm": p.amplitude_nm, "period_mm": lam,
            "phase_rad": math.atan2(-p.sin_nm, p.cos_nm),
            "per_motor_rev": cfg.screw_lead_mm / (cfg.gear_ratio * lam),
            "per_screw_rev": cfg.screw_lead_mm / lam, "cutoff_hz": p.cutoff_hz}


def _sum_reversal(p: Any, cfg: AxisConfig, base: Mapping[str, Any]) -> dict[str, float]:
    return dict(p.figures(_kf(cfg)))


def _sum_thermal(p: Any, cfg: AxisConfig, base: Mapping[str, Any]) -> dict[str, float]:
    out = {"amplitude_nm": p.drift_over_record_nm, "coulomb_drift_nm": p.coulomb_drift_nm,
           "time_constant_s": p.time_constant_s}
    fr = base.get("friction")
    c1 = float(getattr(fr, "coulomb_nm", 0.0)) if fr is not None else 0.0
    if c1 != 0.0:
        out["drift_fraction_of_coulomb"] = p.drift_over_record_nm / c1
    return out


def _sum_load(p: Any, cfg: AxisConfig, base: Mapping[str, Any]) -> dict[str, float]:
    return {"amplitude_nm": float("nan"), "mu": p.mu, "mu_n": p.mu}


def _sum_inertia(p: Any, cfg: AxisConfig, base: Mapping[str, Any]) -> dict[str, float]:
    out = {"amplitude_nm": float("nan"), "added_inertia_kgm2": p.added_inertia_kgm2,
           "added_mass_kg": p.added_mass_kg(cfg)}
    j = base.get("inertia")
    if j is not None:
        out["added_fraction"] = p.added_inertia_kgm2 / j.inertia_kgm2
    return out


def _c_speed(sig: AxisSignals, p: Any, extra: Mapping[str, Any]) -> tuple[str, FloatArray, bool]:
    return "speed |v| [mm/s]", np.abs(sig.v_act), True


def _c_pos(sig: AxisSignals, p: Any, extra: Mapping[str, Any]) -> tuple[str, FloatArray, bool]:
    return "position x [mm]", sig.pos_mm, True


def _c_phase(sig: AxisSignals, p: Any, extra: Mapping[str, Any]) -> tuple[str, FloatArray, bool]:
    return (f"position modulo the period {p.period_mm:.4g} mm [mm]",
            np.mod(sig.pos_mm, p.period_mm), False)


def _c_rev(sig: AxisSignals, p: Any, extra: Mapping[str, Any]) -> tuple[str, FloatArray, bool]:
    d, _ = reversal_distance(sig.pos_set_mm, sig.v_set)
    return "setpoint travel since the last reversal [mm]", d, True


def _c_time(sig: AxisSignals, p: Any, extra: Mapping[str, Any]) -> tuple[str, FloatArray, bool]:
    return "elapsed time t [s]", sig.t, True


def _c_load(sig: AxisSignals, p: Any, extra: Mapping[str, Any]) -> tuple[str, FloatArray, bool]:
    fp = np.asarray(extra.get("perp_force_n", np.zeros(sig.n)), dtype=np.float64)
    return "process force perpendicular to the axis |F_perp| [N]", fp, True


def _c_acc(sig: AxisSignals, p: Any, extra: Mapping[str, Any]) -> tuple[str, FloatArray, bool]:
    return "setpoint acceleration [mm/s^2]", sig.a_set, False


CANDIDATES: dict[str, Candidate] = {c.name: c for c in (
    Candidate("stribeck_friction", stribeck.StribeckParams, stribeck.fit_stribeck_friction, 21.0,
              False, "air", 2, "s(v) c2 exp(-|v|/v_S)", _sum_stribeck, _c_speed),
    Candidate("position_dependent_friction", position_friction.PositionFrictionParams,
              position_friction.fit_position_dependent_friction, 22.0, False, "air", 6,
              "s(v) g(x), g = sum_k a_k cos(k pi u) + b_k sin(k pi u)", _sum_posfric, _c_pos),
    Candidate("reversal_hysteresis", reversal.ReversalParams, reversal.fit_reversal_hysteresis,
              25.0, False, "air", 3, "backlash: A sgn(v) over the gap + v_c h(t - t_contact) "
              "(impact); pre-sliding: A s_dir exp(-(d/d0)^q), d = travel since reversal",
              _sum_reversal, _c_rev),
    Candidate("thermal_drift", thermal.ThermalDriftParams, thermal.fit_thermal_drift, 26.0, False,
              "air", 3, "(A s(v) + B v)(1 - exp(-(t - t0)/T))", _sum_thermal, _c_time),
    Candidate("inertia_mismatch", inertia_mismatch.InertiaMismatchParams,
              inertia_mismatch.fit_inertia_mismatch, 31.0, False, "base_model", 1,
              "dJ r a_model (base model's closed-loop G)", _sum_inertia, _c_acc, "moving"),
    Candidate("position_periodic_ripple", periodic_ripple.PeriodicRippleParams,
              periodic_ripple.fit_position_periodic_ripple, 41.0, False, "air", 4,
              "w(|v|/lambda) (a cos(2 pi x/lambda) + b sin(2 pi x/lambda))", _sum_ripple,
              _c_phase),
    Candidate("load_dependent_friction", load_friction.LoadFrictionParams,
              load_friction.fit_load_dependent_friction, 95.0, True, "load", 1,
              "mu s(v) F_perp / k_F (F_perp: the other axes' process force)", _sum_load,
              _c_load, "moving"),
)}


def _any_axis(c: AxisConfig) -> bool:
    return True


def register_all() -> None:
    """Register every candidate in the drive registry (idempotent)."""
    for c in CANDIDATES.values():
        if c.name in REGISTRY and REGISTRY[c.name].params_cls is c.params_cls:
            continue
        register_effect(c.name, EffectSpec(c.params_cls, c.fit, c.order, _any_axis, default=False,
                                           post=c.post), replace=True)


register_all()

__all__ = ["CANDIDATES", "Candidate", "direction_sign", "register_all"]
