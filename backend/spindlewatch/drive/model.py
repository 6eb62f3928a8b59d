"""DriveModel: the identified chain of every axis as versioned JSON, tied to its trace by checksum.

File layout (``format`` = "spindlewatch.drive-model", ``version`` = 1)::

    {"format": ..., "version": 1, "created_utc": ..., "machine": name, "fs_hz": 250.0,
     "trace_sha256": hex, "axes": {"x": {"chain": [{"name": "friction", "params": {...}}, ...],
                                          "metrics": {"friction": {...}, "axis": {...}},
                                          "notes": [...]}}}

The chain is stored in chain order; effects are looked up in ``drive.registry.REGISTRY`` by name.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from spindlewatch.drive.effects.base import params_from_dict, params_to_dict
from spindlewatch.traces.trace import Trace

FORMAT = "spindlewatch.drive-model"
VERSION = 1


def trace_checksum(trace: Trace) -> str:
    """sha256 over the v1 columns: for each its name, then its float64 little-endian bytes."""
    h = hashlib.sha256()
    for name, arr in trace.columns().items():
        h.update(name.encode())
        h.update(np.ascontiguousarray(arr, dtype="<f8").tobytes())
    return h.hexdigest()


@dataclass
class AxisModel:
    """effects : name -> fitted params, in chain order; metrics : per module (and "axis") figures;
    notes : what identification could not resolve, in words."""

    effects: dict[str, Any]
    metrics: dict[str, dict[str, float]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def effect(self, name: str) -> Any:
        """The params of ``name``; KeyError naming what the chain has."""
        if name not in self.effects:
            raise KeyError(f"the axis model has no {name!r} effect; it has {list(self.effects)}")
        return self.effects[name]


@dataclass
class DriveModel:
    """The identified drive model of a machine (all axes)."""

    axes: dict[str, AxisModel]
    fs_hz: float
    trace_sha256: str
    machine: str = "machine"
    created_utc: str = field(
        default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds"))
    version: int = VERSION

    @property
    def warmup_s(self) -> float:
        """Memory of the chain of this model [s]: max over axes of the SUM of its effects'
        ``warmup_s`` (given their fitted parameters). The sum bounds a serial chain: an effect
        reading the running residual inherits the memory of the effects before it. The
        estimator's per-model warm-up (``drive.estimate.model_warmup_samples``, which adds the
        cross-axis re-runs and the stalled-axis stage) rests on it."""
        return max((sum(float(e.warmup_s) for e in m.effects.values())
                    for m in self.axes.values()), default=0.0)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-able mapping (see module doc)."""
        return {
            "format": FORMAT, "version": self.version, "created_utc": self.created_utc,
            "machine": self.machine, "fs_hz": self.fs_hz, "trace_sha256": self.trace_sha256,
            "axes": {a: {"chain": [{"name": n, "params": params_to_dict(p)}
                                   for n, p in m.effects.items()],
                         "metrics": m.metrics, "notes": list(m.notes)}
                     for a, m in self.axes.items()},
        }

    def to_json(self) -> str:
        """Pretty JSON text (non-finite floats as JSON's Infinity/NaN extension)."""
        return json.dumps(self.to_dict(), indent=1, sort_keys=False)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DriveModel:
        """Read back :meth:`to_dict`; unknown effects or a newer version raise a clear error."""
        from spindlewatch.drive.registry import REGISTRY, ensure_registered

        if d.get("format") != FORMAT:
            raise ValueError(f"not a drive model file (format {d.get('format')!r}, expected "
                             f"{FORMAT!r})")
        if int(d.get("version", 0)) > VERSION:
            raise ValueError(f"drive model version {d.get('version')} is newer than this "
                             f"software reads ({VERSION}); upgrade spindlewatch")
        ensure_registered(e["name"] for ad in d["axes"].values() for e in ad["chain"])
        axes: dict[str, AxisModel] = {}
        for a, ad in d["axes"].items():
            effects: dict[str, Any] = {}
            for e in ad["chain"]:
                name = e["name"]
                if name not in REGISTRY:
                    raise ValueError(f"axis {a}: effect {name!r} in the model file is not "
                                     f"registered here (registered: {sorted(REGISTRY)}); install "
                                     "the package that provides it (entry point group "
                                     "spindlewatch.drive_effects)")
                effects[name] = params_from_dict(REGISTRY[name].params_cls, e["params"])
            axes[a] = AxisModel(effects, {k: dict(v) for k, v in ad.get("metrics", {}).items()},
                                list(ad.get("notes", [])))
        return cls(axes=axes, fs_hz=float(d["fs_hz"]), trace_sha256=str(d["trace_sha256"]),
                   machine=str(d.get("machine", "machine")),
                   created_utc=str(d.get("created_utc", "")), version=int(d["version"]))

    @classmethod
    def from_json(cls, text: str) -> DriveModel:
        """Parse JSON text written by :meth:`to_json`."""
        return cls.from_dict(json.loads(text))

    def save(self, path: str | Path) -> None:
        """Write the JSON file."""
        Path(path).write_text(self.to_json(), encoding="utf-8")

    @classmethod
    def load(cls, path: str | Path) -> DriveModel:
        """Read a JSON file written by :meth:`save`."""
        return cls.from_json(Path(path).read_text(encoding="utf-8"))
