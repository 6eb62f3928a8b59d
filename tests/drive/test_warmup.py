"""Per-model warm-up (drive.estimate.model_warmup_samples) on rests longer than the hold.

Truth: the whole-trace estimate. A chunk that starts model_warmup_samples before a, with those
samples dropped, must equal it on [a, b) to 1e-9 of the force scale (the chunking contract),
including chunks that start inside a 40 s rest (hold 10 s + fade 5 s run out inside it) and
just after a stop; a chunk with a quarter of that warm-up must not (the bound is not vacuous).
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from spindlewatch.drive.effects.friction import FrictionParams
from spindlewatch.drive.effects.standstill import StandstillParams
from spindlewatch.drive.estimate import estimate, model_warmup_s, model_warmup_samples
from spindlewatch.drive.model import AxisModel, DriveModel
from spindlewatch.machine import AxisConfig, MachineDescription
from spindlewatch.traces.trace import AxisTrace, Trace

FS = 250.0
CFG = AxisConfig(screw_lead_mm=10.0, gear_ratio=1.5, moves="workpiece", vertical=False)
MACHINE = MachineDescription(sample_rate_hz=FS, axes={"x": CFG}, name="synthetic")
MODEL = DriveModel({"x": AxisModel({
    "friction": FrictionParams(0.6, 0.2, 2.0, 1.5e-3, 0.02),
    "standstill": StandstillParams(0.01, 0.05, "capture", 0.1, 0.04, 10.0, 5.0, 0.5, 1.0)})},
    FS, "0" * 64)


def _trace() -> Trace:
    """Moves of 3 s at 20 mm/s alternating in sign, rests of 40, 2, 25, 0.5, 40 s; the held
    torque after each stop differs (presliding), with a load step during the long rests."""
    rng = np.random.default_rng(5)
    parts, tau = [], []
    for k, rest in enumerate((40.0, 2.0, 25.0, 0.5, 40.0)):
        nm, nr = int(3 * FS), int(rest * FS)
        parts += [np.full(nm, 20.0 * (-1) ** k), np.zeros(nr)]
        held = 0.5 * rng.uniform(-1, 1)
        rest_tau = np.full(nr, held)
        rest_tau[nr // 2:] += 0.3 * (k % 2 == 0)  # a load step at rest (kept, not held)
        tau += [np.full(nm, 0.8 * (-1) ** k), rest_tau]
    v = np.concatenate(parts)
    x = np.cumsum(v) / FS
    n = x.size
    torque = np.concatenate(tau) + 0.01 * rng.standard_normal(n)
    return Trace(time_s=np.arange(n) / FS, axes={"x": AxisTrace(torque, x, x)},
                 spindle_rpm=np.zeros(n))


TRACE = _trace()
WHOLE = estimate(TRACE, MACHINE, MODEL).force_n["x"]


def test_value_is_the_sum_of_the_effect_memories() -> None:
    # standstill: hold 10 + fade 5 + max(ln(1e12) 0.01 s, 0.5 + capture 0.1) = 15.6 s
    assert abs(model_warmup_s(MODEL) - 15.6) < 1e-12
    assert model_warmup_samples(MODEL, FS) == int(np.ceil(15.6 * FS)) + 4


@settings(max_examples=12, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.01, 0.3))
def test_chunk_with_per_model_warmup_equals_whole(start: float, length: float) -> None:
    w = model_warmup_samples(MODEL, FS)
    a = w + int(start * (TRACE.n - w - 10))
    b = min(TRACE.n, a + max(int(length * TRACE.n), 5))
    part = estimate(TRACE.slice(a - w, b), MACHINE, MODEL).force_n["x"][w:]
    assert np.max(np.abs(part - WHOLE[a:b])) <= 1e-9 * float(np.max(np.abs(WHOLE)))


def test_quarter_warmup_is_not_enough() -> None:
    w = model_warmup_samples(MODEL, FS) // 4
    stop = int(3 * FS)  # the first stop: a chunk starting right after it misses the capture
    a = stop + int(2 * FS) + w
    part = estimate(TRACE.slice(a - w, a + int(5 * FS)), MACHINE, MODEL).force_n["x"][w:]
    assert np.max(np.abs(part - WHOLE[a:a + int(5 * FS)])) > 1.0
