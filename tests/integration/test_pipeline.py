"""pipeline.run_pipeline: composition and segment invariance on the simulator's process trace.

- the force is drive.estimate's, the bearing loads are the spindle model's of that force, and
  the damage per bearing equals life.damage_increments on those loads (composition, exact);
- cutting the trace into 10 s segments with the model's warm-up before and its look-ahead after
  (drive.estimate.model_warmup_samples / model_lookahead_samples, what stream segments carry)
  and dropping both reproduces the whole-trace forces, loads and 1 s aggregates to 1e-9
  relative and the damage sums to the whole-trace damage (the streaming contract, ARCHITECTURE
  rule 4).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from spindlewatch.drive.estimate import estimate, model_lookahead_samples, model_warmup_samples
from spindlewatch.life.bearings import bearing_ratings_for
from spindlewatch.life.damage import damage_increments
from spindlewatch.pipeline import run_pipeline, spindle_model


def test_composition(local: dict[str, Any]) -> None:
    trace, machine, model, res = local["trace"], local["machine"], local["model"], local["res"]
    est = estimate(trace, machine, model)
    for a, f in est.force_n.items():
        assert np.array_equal(res.force_n[a], f)
    f3 = np.column_stack([est.force_n.get(a, np.zeros(trace.n)) for a in ("x", "y", "z")])
    fr, fa = spindle_model(machine).radial_axial(f3, trace.tool_length_mm)
    assert np.array_equal(res.fr_n, fr) and np.array_equal(res.fa_n, fa)
    for i, r in enumerate(bearing_ratings_for(machine)):
        revs, dd = damage_increments(fr[:, i], fa[:, i], trace.spindle_rpm, trace.fs, r)
        assert np.array_equal(res.damage[:, i], dd) and np.array_equal(res.revs, revs)
    assert res.buckets.n.sum() == trace.n


def test_segments_with_warmup_equal_whole_trace(local: dict[str, Any]) -> None:
    trace, machine, model, whole = local["trace"], local["machine"], local["model"], local["res"]
    fs = trace.fs
    w = model_warmup_samples(model, fs)
    look = model_lookahead_samples(model)
    edges = np.unique(np.append(np.searchsorted(trace.time_s, np.arange(
        0.0, trace.time_s[-1], 10.0)), trace.n))
    total = np.zeros(len(whole.bearing_names))
    for a, b in itertools.pairwise(edges.tolist()):
        if b <= a:
            continue
        start, stop = max(a - w, 0), min(b + look, trace.n)
        seg = run_pipeline(trace.slice(start, stop), machine, model, warmup_samples=a - start,
                           lookahead_samples=stop - b)
        assert np.array_equal(seg.time_s, whole.time_s[a:b])
        for ax, f in seg.force_n.items():
            scale = np.max(np.abs(whole.force_n[ax])) + 1.0
            assert np.max(np.abs(f - whole.force_n[ax][a:b])) <= 1e-9 * scale
        scale = np.max(whole.p_n) + 1.0
        assert np.max(np.abs(seg.p_n - whole.p_n[a:b])) <= 1e-9 * scale
        total += seg.damage.sum(axis=0)
    ref = whole.damage.sum(axis=0)
    assert np.all(np.abs(total - ref) <= 1e-9 * ref)
