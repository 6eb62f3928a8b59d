"""The small interface every drive effect module implements (ARCHITECTURE rule 2).

An effect is a frozen dataclass of its fitted parameters with

- ``name: ClassVar[str]`` — its registry name,
- ``predict(sig, ctx=None) -> ndarray`` — its torque at the motor [N*m] (subtracted from the
  running residual of the chain); ``ctx`` (:class:`ChainContext`) gives the running residual and
  the torques of the modules before it, for the few effects that need them (standstill, transfer),
  and the other axes' process forces for the cross-axis effects,
- ``warmup_s: ClassVar[float]`` — its memory [s]: its output at sample n depends on samples no
  older than ``n - warmup_s*fs - 2`` (the estimator's chunking rests on this),
- optionally ``cross_axis: ClassVar[bool] = True``: it reads ``ctx.other_force_n`` (the other
  axes' process forces on the tool); ``drive.estimate`` then re-runs the axis chain with the
  other axes' first-pass forces (recurrent decoupling, seed 001 Fig. 2); without the class
  variable an effect is single-axis and no second pass is run for it,

and a module-level ``fit_<name>(sig, target, fctx) -> Fitted`` that estimates it from the target
torque (the measured torque minus every other module's prediction).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np
import numpy.typing as npt

from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import AxisConfig

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class ChainContext:
    """What an effect may read besides the signals while the chain runs.

    residual : measured torque minus the predictions of the modules before this one [N*m]
    components : those modules' torques by name [N*m]
    other_force_n : the OTHER axes' process force estimates on the tool by axis name [N]
        (same samples; empty in the first pass of ``drive.estimate`` and for single-axis
        traces). Read only by effects with ``cross_axis = True``, e.g. friction growing with
        the normal force on the guideways (seed 001 eq. 5-6: F_f = mu(v) F_N).
    """

    residual: FloatArray
    components: Mapping[str, FloatArray] = field(default_factory=dict)
    other_force_n: Mapping[str, FloatArray] = field(default_factory=dict)


@dataclass(frozen=True)
class FitContext:
    """Inputs of a fit besides signals and target.

    config : the axis configuration; axis : its name; fs : sample rate [Hz]
    components : current torques [N*m] of the other modules of the chain (by name)
    usable : samples the fit may use (False e.g. where the trace has known process load)
    options : per-module options (documented by each fit function)
    """

    config: AxisConfig
    axis: str
    fs: float
    components: Mapping[str, FloatArray] = field(default_factory=dict)
    usable: BoolArray | None = None
    options: Mapping[str, Any] = field(default_factory=dict)


class Effect(Protocol):
    """Protocol of an effect's parameter dataclass."""

    name: ClassVar[str]
    warmup_s: ClassVar[float]

    def predict(self, sig: AxisSignals, ctx: ChainContext | None = None) -> FloatArray:
        """Torque of the effect at the motor [N*m]."""
        ...


@dataclass
class Fitted:
    """Outcome of a fit.

    params : the fitted effect (an :class:`Effect`)
    quality : fit figures, e.g. ``rms_before_nm``, ``rms_after_nm``, ``n_samples``
    notes : what the trace was too poor to identify, in words a user can act on
    """

    params: Any
    quality: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def params_to_dict(p: Any) -> dict[str, Any]:
    """JSON-able mapping of a parameter dataclass (tuples become lists)."""

    def conv(v: Any) -> Any:
        if isinstance(v, tuple | list):
            return [conv(x) for x in v]
        if isinstance(v, np.generic):
            return v.item()
        return v

    return {f.name: conv(getattr(p, f.name)) for f in dataclasses.fields(p)}


def params_from_dict(cls: type[Any], d: Mapping[str, Any]) -> Any:
    """Inverse of :func:`params_to_dict` (lists become tuples); unknown keys are an error."""

    def conv(v: Any) -> Any:
        if isinstance(v, list):
            return tuple(conv(x) for x in v)
        return v

    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown parameter(s) {sorted(unknown)}; "
                         f"known are {sorted(names)} (model file from another version?)")
    return cls(**{k: conv(v) for k, v in d.items()})


def rms(x: FloatArray) -> float:
    """Root mean square (0 for an empty array)."""
    return float(np.sqrt(np.mean(x * x))) if x.size else 0.0


def lstsq(A: FloatArray, y: FloatArray, ridge: float = 0.0) -> FloatArray:
    """Least squares ``argmin |A c - y|^2 + ridge*|c|^2`` via column-scaled normal equations."""
    scale = np.sqrt(np.sum(A * A, axis=0))
    scale[scale == 0.0] = 1.0
    As = A / scale
    G = As.T @ As
    if ridge > 0.0:
        G = G + ridge * np.eye(G.shape[0])
    c = np.linalg.lstsq(G, As.T @ y, rcond=1e-12)[0]
    return np.asarray(c / scale, dtype=np.float64)
