"""The machine description (TOML or JSON): sample rate, feed axes and the raw spindle section.

A neutral module: the simulator, the estimator, the spindle model and the service all read it.
Unknown sections are kept in ``extra`` (never rejected). The ``[spindle]`` section is parsed by
``spindlewatch.spindle``; here it is kept as a mapping.

Example::

    sample_rate_hz = 250
    [axes.x]
    screw_lead_mm = 10.0   # ball-screw lead per screw revolution
    gear_ratio = 1.5       # motor revolutions per screw revolution (belt), >= 1
    moves = "workpiece"    # or "tool"
    vertical = false       # true where the axis carries a weight against gravity
    efficiency = 0.9       # optional, default 0.9
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from spindlewatch.traces.trace import AXES

Moves = Literal["workpiece", "tool"]


class MachineDescriptionError(ValueError):
    """A machine description is invalid; ``problems`` lists each as 'key.path: what is wrong'."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = problems
        super().__init__("invalid machine description:\n  " + "\n  ".join(problems))


@dataclass(frozen=True)
class AxisConfig:
    """Mechanical configuration of one ball-screw feed axis.

    screw_lead_mm : lead p per screw revolution [mm]
    gear_ratio : i, motor revolutions per screw revolution [-], >= 1
    moves : whether the axis moves the workpiece or the tool
    vertical : carries a weight against gravity
    efficiency : eta of the screw/belt transmission [-], 0 < eta <= 1
    motor_inertia_kgm2 : optional data-sheet inertia on the motor side of the transmission
        compliance, at the motor shaft: rotor (+ brake) + screw / i^2 [kg*m^2]. It fixes the
        two-mass split the air cut determines only weakly (drive transfer stage, docs/drive.md).
    """

    screw_lead_mm: float
    gear_ratio: float
    moves: Moves
    vertical: bool = False
    efficiency: float = 0.9
    motor_inertia_kgm2: float | None = None

    @property
    def force_per_torque(self) -> float:
        """Axial force per motor torque, F/tau = 2*pi*eta*i/p [N per N*m] (p in m)."""
        return 2.0 * math.pi * self.efficiency * self.gear_ratio / (self.screw_lead_mm * 1e-3)

    @property
    def motor_rad_per_mm(self) -> float:
        """Motor angle per mm of axis travel, 2*pi*i/p [rad/mm]."""
        return 2.0 * math.pi * self.gear_ratio / self.screw_lead_mm

    @property
    def tool_force_sign(self) -> float:
        """Sign s with drive force = s * (process force on the tool): +1 workpiece, -1 tool."""
        return 1.0 if self.moves == "workpiece" else -1.0


@dataclass(frozen=True)
class MachineDescription:
    """A machine: its trace sample rate, feed axes, raw spindle section and any other sections."""

    sample_rate_hz: float
    axes: Mapping[str, AxisConfig]
    name: str = "machine"
    spindle: Mapping[str, Any] | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MachineDescription:
        """Validate and build from a parsed TOML/JSON mapping; all problems are reported at once."""
        problems: list[str] = []
        fs = d.get("sample_rate_hz")
        if not isinstance(fs, (int, float)) or isinstance(fs, bool) or not 100 <= fs <= 5000:
            problems.append(f"sample_rate_hz: must be a number in 100..5000 Hz, got {fs!r}")
        raw_axes = d.get("axes")
        axes: dict[str, AxisConfig] = {}
        if not isinstance(raw_axes, Mapping) or not raw_axes:
            problems.append("axes: at least one of [axes.x], [axes.y], [axes.z] is required")
            raw_axes = {}
        for a, spec in raw_axes.items():
            where = f"axes.{a}"
            if a not in AXES:
                problems.append(f"{where}: unknown axis; use one of {', '.join(AXES)}")
                continue
            if not isinstance(spec, Mapping):
                problems.append(f"{where}: must be a table")
                continue
            axes_problems = _axis_problems(where, spec)
            problems += axes_problems
            if not axes_problems:
                axes[a] = AxisConfig(
                    screw_lead_mm=float(spec["screw_lead_mm"]),
                    gear_ratio=float(spec["gear_ratio"]),
                    moves=spec["moves"],
                    vertical=bool(spec.get("vertical", False)),
                    efficiency=float(spec.get("efficiency", 0.9)),
                    motor_inertia_kgm2=(None if "motor_inertia_kgm2" not in spec
                                        else float(spec["motor_inertia_kgm2"])),
                )
        spindle = d.get("spindle")
        if spindle is not None and not isinstance(spindle, Mapping):
            problems.append("spindle: must be a table")
        if problems:
            raise MachineDescriptionError(problems)
        known = {"sample_rate_hz", "axes", "spindle", "name"}
        return cls(
            sample_rate_hz=float(fs),  # type: ignore[arg-type]
            axes=axes,
            name=str(d.get("name", "machine")),
            spindle=spindle,
            extra={k: v for k, v in d.items() if k not in known},
        )

    @classmethod
    def load(cls, path: str | Path) -> MachineDescription:
        """Read a ``.toml`` or ``.json`` machine description file."""
        p = Path(path)
        text = p.read_text(encoding="utf-8")
        try:
            data = json.loads(text) if p.suffix.lower() == ".json" else tomllib.loads(text)
        except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
            raise MachineDescriptionError([f"{p}: cannot parse: {e}"]) from e
        return cls.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-able mapping that :meth:`from_dict` reads back."""
        out: dict[str, Any] = {"name": self.name, "sample_rate_hz": self.sample_rate_hz}
        out["axes"] = {
            a: {"screw_lead_mm": c.screw_lead_mm, "gear_ratio": c.gear_ratio, "moves": c.moves,
                "vertical": c.vertical, "efficiency": c.efficiency,
                **({} if c.motor_inertia_kgm2 is None
                   else {"motor_inertia_kgm2": c.motor_inertia_kgm2})}
            for a, c in self.axes.items()
        }
        if self.spindle is not None:
            out["spindle"] = dict(self.spindle)
        out.update(self.extra)
        return out


def _axis_problems(where: str, spec: Mapping[str, Any]) -> list[str]:
    problems: list[str] = []

    def num(key: str, lo: float, hi: float, required: bool = True) -> None:
        if key not in spec:
            if required:
                problems.append(f"{where}.{key}: missing (a number in {lo}..{hi})")
            return
        v = spec[key]
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not lo <= v <= hi:
            problems.append(f"{where}.{key}: must be a number in {lo}..{hi}, got {v!r}")

    num("screw_lead_mm", 0.5, 100.0)
    num("gear_ratio", 1.0, 100.0)
    num("efficiency", 0.05, 1.0, required=False)
    num("motor_inertia_kgm2", 1e-6, 10.0, required=False)
    if spec.get("moves") not in ("workpiece", "tool"):
        got = spec.get("moves")
        problems.append(f'{where}.moves: must be "workpiece" or "tool", got {got!r}')
    if "vertical" in spec and not isinstance(spec["vertical"], bool):
        problems.append(f"{where}.vertical: must be true or false")
    known = {"screw_lead_mm", "gear_ratio", "moves", "vertical", "efficiency",
             "motor_inertia_kgm2"}
    for k in spec:
        if k not in known:
            problems.append(f"{where}.{k}: unknown key; known keys are {', '.join(sorted(known))}")
    return problems
