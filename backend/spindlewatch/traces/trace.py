"""The in-memory form of a v1 control trace, shared by the simulator, the estimator and the service.

One row per control/interpolator cycle at a constant rate. Units follow the v1 column names
(mm, N*m, 1/min, N); arrays are float64 numpy arrays of equal length. Conversion to and from a
pandas DataFrame with the v1 column names is loss-free.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

AXES: tuple[str, ...] = ("x", "y", "z")
"""Feed axes in machine coordinates, in column order."""

TIME = "time_s"
SPINDLE_RPM = "spindle_rpm"
TOOL_LENGTH = "tool_length_mm"


def torque_col(axis: str) -> str:
    """Column of the actual motor torque of ``axis`` [N*m]."""
    return f"{axis}_torque_nm"


def pos_col(axis: str) -> str:
    """Column of the actual (load-side) axis position [mm]."""
    return f"{axis}_pos_mm"


def pos_set_col(axis: str) -> str:
    """Column of the interpolator's position setpoint [mm]."""
    return f"{axis}_pos_set_mm"


def ref_force_col(axis: str) -> str:
    """Column of the optional reference process force on the tool [N] (validation only)."""
    return f"f{axis}_ref_n"


@dataclass(frozen=True)
class AxisTrace:
    """Signals of one feed axis.

    torque_nm : actual motor torque [N*m]
    pos_mm : actual axis position, load side [mm]
    pos_set_mm : interpolator position setpoint [mm]
    """

    torque_nm: FloatArray
    pos_mm: FloatArray
    pos_set_mm: FloatArray


@dataclass(frozen=True)
class Trace:
    """A v1 control trace.

    time_s : strictly increasing sample times [s], constant rate
    axes : per feed axis ('x', 'y', 'z'; any subset) its :class:`AxisTrace`
    spindle_rpm : actual spindle speed [1/min]
    tool_length_mm : gauge length of the tool in use per sample [mm], or None
    ref_force_n : optional reference process force ON THE TOOL per axis [N] (e.g. dynamometer)
    meta : free-form metadata (torque signal kind, position side, source, ...)
    """

    time_s: FloatArray
    axes: Mapping[str, AxisTrace]
    spindle_rpm: FloatArray
    tool_length_mm: FloatArray | None = None
    ref_force_n: Mapping[str, FloatArray] | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.time_s.shape[0]
        arrays: list[tuple[str, FloatArray]] = [(SPINDLE_RPM, self.spindle_rpm)]
        for a, ax in self.axes.items():
            if a not in AXES:
                raise ValueError(f"unknown axis {a!r}; axes are {AXES}")
            arrays += [(torque_col(a), ax.torque_nm), (pos_col(a), ax.pos_mm),
                       (pos_set_col(a), ax.pos_set_mm)]
        if self.tool_length_mm is not None:
            arrays.append((TOOL_LENGTH, self.tool_length_mm))
        for a, f in (self.ref_force_n or {}).items():
            arrays.append((ref_force_col(a), f))
        for name, arr in arrays:
            if arr.shape != (n,):
                raise ValueError(f"column {name} has shape {arr.shape}, expected ({n},)")

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time_s.shape[0])

    @cached_property
    def fs(self) -> float:
        """Sample rate [Hz] from the median sample interval (computed once: the estimator, its
        compatibility check and the stalled stage all ask for it)."""
        if self.n < 2:
            raise ValueError("a trace needs at least two samples to have a sample rate")
        return float(1.0 / np.median(np.diff(self.time_s)))

    @property
    def axis_names(self) -> tuple[str, ...]:
        """The axes present, in machine order."""
        return tuple(a for a in AXES if a in self.axes)

    def slice(self, start: int, stop: int) -> Trace:
        """Samples ``start:stop`` as a new Trace (views, no copy)."""
        s = np.s_[start:stop]
        return Trace(
            time_s=self.time_s[s],
            axes={a: AxisTrace(ax.torque_nm[s], ax.pos_mm[s], ax.pos_set_mm[s])
                  for a, ax in self.axes.items()},
            spindle_rpm=self.spindle_rpm[s],
            tool_length_mm=None if self.tool_length_mm is None else self.tool_length_mm[s],
            ref_force_n=None if self.ref_force_n is None
            else {a: f[s] for a, f in self.ref_force_n.items()},
            meta=self.meta,
        )

    def columns(self) -> dict[str, FloatArray]:
        """The v1 columns, in canonical order."""
        cols: dict[str, FloatArray] = {TIME: self.time_s}
        for a in self.axis_names:
            ax = self.axes[a]
            cols[torque_col(a)] = ax.torque_nm
            cols[pos_col(a)] = ax.pos_mm
            cols[pos_set_col(a)] = ax.pos_set_mm
        cols[SPINDLE_RPM] = self.spindle_rpm
        if self.tool_length_mm is not None:
            cols[TOOL_LENGTH] = self.tool_length_mm
        if self.ref_force_n is not None:
            for a in AXES:
                if a in self.ref_force_n:
                    cols[ref_force_col(a)] = self.ref_force_n[a]
        return cols

    def to_frame(self) -> Any:
        """A pandas DataFrame with the v1 column names."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    @classmethod
    def from_columns(cls, cols: Mapping[str, Any], meta: Mapping[str, Any] | None = None) -> Trace:
        """Build from a mapping of v1 column name -> 1-D array (e.g. a DataFrame).

        Columns are assumed already validated (see ``spindlewatch.traces.validate``).
        """

        def arr(name: str) -> FloatArray:
            return np.ascontiguousarray(np.asarray(cols[name], dtype=np.float64))

        names = set(cols.keys())
        axes = {a: AxisTrace(arr(torque_col(a)), arr(pos_col(a)), arr(pos_set_col(a)))
                for a in AXES if torque_col(a) in names}
        refs = {a: arr(ref_force_col(a)) for a in AXES if ref_force_col(a) in names}
        t = arr(TIME)
        rpm = arr(SPINDLE_RPM) if SPINDLE_RPM in names else np.zeros_like(t)
        return cls(
            time_s=t,
            axes=axes,
            spindle_rpm=rpm,
            tool_length_mm=arr(TOOL_LENGTH) if TOOL_LENGTH in names else None,
            ref_force_n=refs or None,
            meta=dict(meta or {}),
        )
