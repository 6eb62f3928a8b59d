"""Read plant parameters from TOML (``load_plant``) or a mapping (``plant_from_dict``).

Layout (every section and key optional; missing ones keep the :mod:`plant_params` defaults)::

    name = "dmc850v"
    max_step_s = 62.5e-6
    [axes.x.mechanics]         # Mechanics
    [axes.x.control]           # Control
    [axes.x.friction]          # LoadFriction (guideway, seed 001 eq. 6 / LuGre)
    [axes.x.friction.position] # PositionFriction
    [axes.x.friction.normal_load]
    [axes.x.friction.thermal]
    [axes.x.motor_friction]    # MotorFriction
    [axes.x.gravity]  [axes.x.cogging]  [axes.x.screw_ripple]  [axes.x.backlash]
    [axes.x.pitch_error]  [axes.x.encoder_error]
    [axes.x.measurement]
    [daq]                      # Daq: the measurement chain's anti-alias filter, e.g.
    antialias_hz = 800.0       #   seed 001's 6th-order Butterworth at 800 Hz
    order = 6                  #   (section absent: point sampling of the states)

All problems are collected and raised at once as :class:`PlantConfigError`, each as
'key.path: what is wrong (how to fix)'.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from spindlewatch.simulate.plant_params import AxisPlant, Daq, PlantParams

_AXES = ("x", "y", "z")

# (lo, hi) inclusive bounds of numeric keys, by "section.key" (section path without the axis)
_BOUNDS: dict[str, tuple[float, float]] = {
    "mechanics.motor_inertia_kgm2": (1e-6, 1.0),
    "mechanics.screw_inertia_kgm2": (0.0, 1.0),
    "mechanics.load_mass_kg": (1.0, 50000.0),
    "mechanics.stiffness_n_per_um": (1.0, 5000.0),
    "mechanics.damping_ratio": (0.0, 1.0),
    "control.kv_per_s": (0.0, 500.0),
    "control.position_period_s": (1e-5, 0.02),
    "control.speed_ff_gain": (0.0, 1.0),
    "control.ff_equiv_time_s": (0.0, 0.1),
    "control.speed_kp_nms_per_rad": (0.0, 1000.0),
    "control.speed_tn_s": (1e-4, 10.0),
    "control.speed_period_s": (1e-5, 0.005),
    "control.current_time_constant_s": (1e-6, 0.01),
    "control.torque_limit_nm": (0.01, 5000.0),
    "control.encoder_counts_per_rev": (1.0, 2.0**32),
    "control.scale_resolution_mm": (0.0, 0.1),
    "friction.coulomb_n": (0.0, 1e5),
    "friction.stribeck_n": (0.0, 1e5),
    "friction.stribeck_decay_s_per_mm": (0.0, 1e3),
    "friction.viscous_ns_per_mm": (0.0, 1e3),
    "friction.coulomb_asymmetry": (-0.9, 0.9),
    "friction.presliding_um": (0.01, 1000.0),
    "friction.bristle_damping_ratio": (0.0, 5.0),
    "friction.static_eps_mm_s": (1e-3, 100.0),
    "friction.normal_load.mu_n": (0.0, 1.0),
    "friction.thermal.drift_fraction": (-0.9, 5.0),
    "friction.thermal.time_constant_s": (1.0, 1e6),
    "friction.thermal.start_s": (0.0, 1e7),
    "motor_friction.coulomb_nm": (0.0, 1000.0),
    "motor_friction.viscous_nms_per_rad": (0.0, 10.0),
    "motor_friction.presliding_mrad": (1e-3, 1000.0),
    "motor_friction.bristle_damping_ratio": (0.0, 5.0),
    "motor_friction.static_eps_rad_s": (1e-3, 100.0),
    "gravity.counterbalance_n": (0.0, 1e6),
    "backlash.width_um": (0.0, 1000.0),
    "measurement.torque_noise_nm": (0.0, 100.0),
    "measurement.torque_quant_nm": (0.0, 10.0),
    "measurement.torque_smoothing_s": (0.0, 1.0),
    "measurement.pos_quant_mm": (0.0, 1.0),
    "daq.antialias_hz": (1.0, 1e5),
    "daq.order": (1, 12),
}
_CHOICES: dict[str, tuple[Any, ...]] = {
    "control.position_feedback": ("motor", "load"),
    "friction.model": ("lugre", "static"),
    "motor_friction.model": ("lugre", "static"),
    "gravity.up_sign": (1, -1, 1.0, -1.0),
    "measurement.torque_signal": ("actual", "setpoint"),
}


class PlantConfigError(ValueError):
    """Invalid plant parameters; ``problems`` lists each as 'key.path: what is wrong'."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = problems
        super().__init__("invalid plant parameters:\n  " + "\n  ".join(problems))


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _build(cls: type[Any], spec: Any, where: str, sect: str, problems: list[str]) -> Any:
    """Instance of dataclass ``cls`` from ``spec``, type- and range-checked against its defaults."""
    default = cls()
    if not isinstance(spec, Mapping):
        problems.append(f"{where}: must be a table")
        return default
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, v in spec.items():
        path, skey = f"{where}.{key}", (f"{sect}.{key}" if sect else key)
        if key not in names:
            problems.append(f"{path}: unknown key; known keys are {', '.join(sorted(names))}")
            continue
        dv = getattr(default, key)
        if dataclasses.is_dataclass(dv):
            kwargs[key] = _build(type(dv), v, path, skey, problems)
        elif skey in _CHOICES:
            if v not in _CHOICES[skey] or isinstance(v, bool):
                allowed = sorted({str(c) for c in _CHOICES[skey]})
                problems.append(f"{path}: must be one of {allowed}, got {v!r}")
            else:
                kwargs[key] = float(v) if isinstance(dv, float) else v
        elif isinstance(dv, bool):
            if not isinstance(v, bool):
                problems.append(f"{path}: must be true or false, got {v!r}")
            else:
                kwargs[key] = v
        elif isinstance(dv, tuple):
            if not isinstance(v, list) or not all(_is_num(e) for e in v):
                problems.append(f"{path}: must be a list of numbers, got {v!r}")
            else:
                kwargs[key] = tuple(float(e) for e in v)
        elif isinstance(dv, (int, float)):
            lo, hi = _BOUNDS.get(skey, (-math.inf, math.inf))
            if not _is_num(v) or not lo <= v <= hi:
                problems.append(f"{path}: must be a number in {lo:g}..{hi:g}, got {v!r}")
            else:
                kwargs[key] = int(v) if isinstance(dv, int) else float(v)
    try:
        return dataclasses.replace(default, **kwargs)
    except TypeError as e:
        problems.append(f"{where}: {e}")
        return default


def _cross_checks(where: str, ap: AxisPlant, problems: list[str]) -> None:
    for name, amp in (("cogging", "amplitudes_nm"), ("screw_ripple", "amplitudes_nm"),
                      ("pitch_error", "amplitudes_um"), ("encoder_error", "amplitudes_urad")):
        rp = getattr(ap, name)
        if not len(rp.harmonics) == len(getattr(rp, amp)) == len(rp.phases_rad):
            problems.append(f"{where}.{name}: harmonics, {amp} and phases_rad must have "
                            "equal lengths")
    pf = ap.friction.position
    if not len(pf.amplitudes_n) == len(pf.wavelengths_mm) == len(pf.phases_rad):
        problems.append(f"{where}.friction.position: amplitudes_n, wavelengths_mm and phases_rad "
                        "must have equal lengths")
    if any(w <= 0 for w in pf.wavelengths_mm):
        problems.append(f"{where}.friction.position.wavelengths_mm: must all be > 0 mm")
    # the sliding level g = c1 (1 + a_c sgn v) + dF_pos(x) + ... must stay > 0 at any speed (the
    # Stribeck term decays to 0), in both directions: sum |A_k| < c1 (1 - |a_c|); else the LuGre
    # state grows without bound (negative g) and the friction reaches hundreds of kN
    c1_min = ap.friction.coulomb_n * (1.0 - abs(ap.friction.coulomb_asymmetry))
    if ap.friction.enabled and pf.enabled and pf.amplitudes_n and \
            sum(abs(a) for a in pf.amplitudes_n) >= c1_min:
        problems.append(f"{where}.friction.position.amplitudes_n: sum of |A| must stay below "
                        f"friction.coulomb_n * (1 - |coulomb_asymmetry|) = {c1_min:g} N "
                        "(the sliding friction level must stay positive in both directions)")
    if ap.friction.enabled and ap.friction.coulomb_n + ap.friction.stribeck_n <= 0:
        problems.append(f"{where}.friction: coulomb_n + stribeck_n must be > 0 when enabled "
                        "(or set enabled = false)")
    if ap.motor_friction.enabled and ap.motor_friction.coulomb_nm <= 0:
        problems.append(f"{where}.motor_friction.coulomb_nm: must be > 0 when enabled "
                        "(or set enabled = false)")
    if ap.control.position_period_s < ap.control.speed_period_s:
        problems.append(f"{where}.control.position_period_s: must be >= speed_period_s")


def plant_from_dict(d: Mapping[str, Any], *, source: str = "plant") -> PlantParams:
    """Validate and build :class:`PlantParams` from a parsed mapping; all problems at once."""
    problems: list[str] = []
    known = {"name", "max_step_s", "axes", "meta", "daq"}
    for k in d:
        if k not in known:
            problems.append(f"{k}: unknown top-level key; known: {', '.join(sorted(known))}")
    max_step = d.get("max_step_s", 62.5e-6)
    if not _is_num(max_step) or not 1e-6 <= max_step <= 250e-6:
        problems.append(f"max_step_s: must be a number in 1e-6..250e-6 s (>= 4 kHz), "
                        f"got {max_step!r}")
        max_step = 62.5e-6
    raw_axes = d.get("axes", {})
    axes: dict[str, AxisPlant] = {}
    if not isinstance(raw_axes, Mapping) or not raw_axes:
        problems.append("axes: at least one of [axes.x], [axes.y], [axes.z] is required")
        raw_axes = {}
    for a, spec in raw_axes.items():
        where = f"axes.{a}"
        if a not in _AXES:
            problems.append(f"{where}: unknown axis; use one of {', '.join(_AXES)}")
            continue
        ap = _build(AxisPlant, spec, where, "", problems)
        _cross_checks(where, ap, problems)
        axes[a] = ap
    meta = d.get("meta", {})
    if not isinstance(meta, Mapping):
        problems.append("meta: must be a table")
        meta = {}
    daq: Daq | None = None
    if "daq" in d:
        raw_order: Any = d["daq"].get("order") if isinstance(d["daq"], Mapping) else None
        if _is_num(raw_order) and raw_order != int(raw_order):
            problems.append(f"daq.order: must be a whole number (the Butterworth order), "
                            f"got {raw_order!r}")
        daq = _build(Daq, d["daq"], "daq", "daq", problems)
    if problems:
        raise PlantConfigError([f"{source}: {p}" for p in problems])
    return PlantParams(axes=axes, name=str(d.get("name", "plant")), max_step_s=float(max_step),
                       meta=dict(meta), daq=daq)


def plant_to_dict(plant: PlantParams) -> dict[str, Any]:
    """The TOML/JSON-able mapping :func:`plant_from_dict` reads back to an equal plant."""

    def conv(v: Any) -> Any:
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return {f.name: conv(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, tuple):
            return [conv(e) for e in v]
        return v

    out: dict[str, Any] = {"name": plant.name, "max_step_s": plant.max_step_s,
                           "meta": dict(plant.meta),
                           "axes": {a: conv(ap) for a, ap in plant.axes.items()}}
    if plant.daq is not None:
        out["daq"] = conv(plant.daq)
    return out


def load_plant(path: str | Path) -> PlantParams:
    """Read a ``.plant.toml`` file (layout in the module docstring)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise PlantConfigError([f"{p}: cannot read: {e}"]) from e
    except tomllib.TOMLDecodeError as e:
        raise PlantConfigError([f"{p}: cannot parse TOML: {e}"]) from e
    return plant_from_dict(data, source=str(p))
