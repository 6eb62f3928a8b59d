"""The pure pipeline: trace + machine + drive model -> forces, bearing loads, damage, aggregates.

``run_pipeline`` composes the numeric core, no I/O:

1. ``drive.estimate.estimate`` : motor torques -> process force on the tool F(t) [N] per axis
   (seed 000 Sec. 2.1, the chain of effect modules);
2. ``spindle.reduced.ReducedSpindleModel`` : F(t) and tool length -> per-bearing radial and axial
   load (Fr, Fa) [N] after the axial-sharing rule (seed 000 Sec. 2.2);
3. ``life.iso281.equivalent_load`` : P = X Fr + Y Fa [N] (ISO 281:2007 eq. 4);
4. ``life.damage.damage_increments`` : revolutions and Miner damage per sample,
   dD = revs / L10 with L10 = (C/P)^3 * 1e6 rev (ISO 281 eq. 1, Palmgren-Miner).

The first ``warmup_samples`` samples are computed (the estimator's filters settle on them) and then
dropped from every output, and so are the last ``lookahead_samples`` (read only by the estimate of
the samples before them), so a segment cut from a stream with that much overlap on both sides
gives the same numbers as the whole trace (``drive.estimate`` contract, chunkable to 1e-9).

Per 1 s bucket (bucket key = floor(time_s) in the trace's own time base) the result carries sums,
sums of squares, minima and maxima of Fr, Fa, P plus revolutions and damage, per bearing: sums (not
means) so buckets of several segments or coarser rollups combine exactly.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from spindlewatch.machine import MachineDescription
from spindlewatch.traces.trace import Trace

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

QUANTITIES: tuple[str, ...] = ("fr", "fa", "p")
"""Per-bearing load quantities aggregated: radial, axial, ISO 281 equivalent load [N]."""

STAT_NAMES: tuple[str, ...] = (
    *(f"{q}_{s}" for q in QUANTITIES for s in ("sum", "sumsq", "min", "max")), "revs", "damage")
"""Columns of :class:`BucketAggregates.stats`, each a (k, nb) array."""


@dataclass(frozen=True)
class BucketAggregates:
    """Per-bucket, per-bearing statistics.

    bucket_s : (k,) bucket start, floor(time_s) [s, trace time base], strictly increasing
    n : (k,) samples in the bucket [-]
    stats : name -> (k, nb) array for every name in :data:`STAT_NAMES`
        (``*_sum`` [N], ``*_sumsq`` [N^2], ``*_min``/``*_max`` [N], ``revs`` [rev], ``damage`` [-])
    """

    bucket_s: IntArray
    n: IntArray
    stats: Mapping[str, FloatArray]


@dataclass(frozen=True)
class PipelineResult:
    """Everything one trace yields (after dropping the warm-up samples).

    time_s : (n,) sample times [s]
    force_n : axis -> (n,) estimated process force on the tool [N], machine coordinates
    bearing_names : names of the nb spindle bearings, in model order
    fr_n, fa_n, p_n : (n, nb) radial, axial and equivalent load per bearing [N]
    revs : (n,) spindle revolutions per sample [rev]
    damage : (n, nb) Miner damage increment per sample and bearing [-]
    buckets : the 1 s aggregates
    """

    time_s: FloatArray
    force_n: Mapping[str, FloatArray]
    bearing_names: tuple[str, ...]
    fr_n: FloatArray
    fa_n: FloatArray
    p_n: FloatArray
    revs: FloatArray
    damage: FloatArray
    buckets: BucketAggregates

    @property
    def damage_total(self) -> dict[str, float]:
        """Miner damage per bearing summed over the result [-]."""
        tot = self.damage.sum(axis=0)
        return {b: float(tot[i]) for i, b in enumerate(self.bearing_names)}

    @property
    def revs_total(self) -> float:
        """Spindle revolutions over the result [rev]."""
        return float(self.revs.sum())


def bucket_aggregates(time_s: FloatArray, loads: Mapping[str, FloatArray], revs: FloatArray,
                      damage: FloatArray, bucket_width_s: float = 1.0) -> BucketAggregates:
    """Aggregate per-sample loads into buckets of ``bucket_width_s`` by floor(t / width).

    time_s : (n,) increasing [s]; loads : 'fr'/'fa'/'p' -> (n, nb) [N]; revs (n,) [rev];
    damage (n, nb) [-]. Vectorised with ``np.ufunc.reduceat`` over bucket starts.
    """
    nb = damage.shape[1]
    if time_s.shape[0] == 0:
        empty = np.zeros((0, nb))
        return BucketAggregates(np.zeros(0, np.int64), np.zeros(0, np.int64),
                                {s: empty for s in STAT_NAMES})
    keys = np.floor(time_s / bucket_width_s).astype(np.int64)
    starts = np.concatenate(([0], np.flatnonzero(np.diff(keys)) + 1))
    n = np.diff(np.concatenate((starts, [keys.shape[0]]))).astype(np.int64)
    stats: dict[str, FloatArray] = {}
    for q in QUANTITIES:
        x = loads[q]
        stats[f"{q}_sum"] = np.add.reduceat(x, starts, axis=0)
        stats[f"{q}_sumsq"] = np.add.reduceat(x * x, starts, axis=0)
        stats[f"{q}_min"] = np.minimum.reduceat(x, starts, axis=0)
        stats[f"{q}_max"] = np.maximum.reduceat(x, starts, axis=0)
    stats["revs"] = np.repeat(np.add.reduceat(revs, starts)[:, None], nb, axis=1)
    stats["damage"] = np.add.reduceat(damage, starts, axis=0)
    return BucketAggregates((keys[starts] * bucket_width_s).astype(np.int64), n, stats)


def run_pipeline(trace: Trace, machine: MachineDescription, drive_model: Any, *,
                 warmup_samples: int = 0, lookahead_samples: int = 0) -> PipelineResult:
    """Forces, bearing loads, damage and 1 s aggregates of ``trace``.

    trace : a process trace at the machine's sample rate; ``tool_length_mm`` used per sample
        (a missing tool length is an error: the bearing loads depend on the lever arm)
    machine : the machine description (axes, spindle section)
    drive_model : ``drive.model.DriveModel`` identified for this machine
    warmup_samples : leading samples used only to settle the estimator, then dropped
    lookahead_samples : trailing samples only read by the estimate of the samples before them
        (``drive.estimate.model_lookahead_samples``), then dropped
    """
    from spindlewatch.drive.estimate import estimate

    if trace.tool_length_mm is None:
        raise ValueError("the process trace has no tool length: give tool_length_mm "
                         "(column or upload parameter); bearing loads depend on it")
    est = estimate(trace, machine, drive_model)
    k = int(warmup_samples)
    e = trace.n - int(lookahead_samples)
    time_s = np.asarray(est.time_s, dtype=np.float64)[k:e]
    force = {a: np.asarray(f, dtype=np.float64)[k:e] for a, f in est.force_n.items()}
    n = time_s.shape[0]
    f3 = np.zeros((n, 3))
    for j, a in enumerate(("x", "y", "z")):
        if a in force:
            f3[:, j] = force[a]
    tool = np.asarray(trace.tool_length_mm, dtype=np.float64)[k:e]
    rpm = np.asarray(trace.spindle_rpm, dtype=np.float64)[k:e]
    names, fr, fa, p, revs, dmg = _bearing_life(machine, f3, tool, rpm, trace.fs)
    buckets = bucket_aggregates(time_s, {"fr": fr, "fa": fa, "p": p}, revs, dmg)
    return PipelineResult(time_s, force, names, fr, fa, p, revs, dmg, buckets)


def _bearing_life(machine: MachineDescription, f3: FloatArray, tool_mm: FloatArray,
                  rpm: FloatArray, fs: float) -> tuple[tuple[str, ...], FloatArray, FloatArray,
                                                       FloatArray, FloatArray, FloatArray]:
    """Per-bearing (Fr, Fa), P, revolutions and damage from the tool force (n, 3) [N].

    Each bearing is rated with its own (Fr, Fa) after the axial-sharing rule and the single-row
    X, Y (CONTRACTS.md, life/), so P and dD are those of ``life.damage.damage_increments``.
    """
    from spindlewatch.life.bearings import bearing_ratings_for
    from spindlewatch.life.damage import damage_increments
    from spindlewatch.life.iso281 import equivalent_load

    model = spindle_model(machine)
    fr, fa = model.radial_axial(f3, tool_mm)
    ratings = bearing_ratings_for(machine)
    names = tuple(model.bearing_names)
    if len(ratings) != len(names):
        raise ValueError(f"the spindle has {len(names)} bearings but {len(ratings)} ratings; "
                         "give one rating per bearing in the machine's [spindle] section")
    p = np.empty_like(fr)
    dmg = np.empty_like(fr)
    revs = np.zeros(f3.shape[0])
    for i, r in enumerate(ratings):
        p[:, i] = equivalent_load(fr[:, i], fa[:, i], r, "single")
        revs, dmg[:, i] = damage_increments(fr[:, i], fa[:, i], rpm, fs, r)
    return names, fr, fa, p, revs, dmg


def spindle_model(machine: MachineDescription) -> Any:
    """The condensed spindle model of the machine (cached per spindle section)."""
    return _spindle_model_cached(json.dumps(machine.spindle, sort_keys=True, default=str)
                                 if machine.spindle is not None else "")


@functools.lru_cache(maxsize=16)
def _spindle_model_cached(spindle_json: str) -> Any:
    from spindlewatch.spindle.description import SpindleDescription
    from spindlewatch.spindle.reduced import ReducedSpindleModel

    section = json.loads(spindle_json) if spindle_json else None
    return ReducedSpindleModel.from_spindle(SpindleDescription.from_dict(section))
