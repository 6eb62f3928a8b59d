"""Drive-chain speed: estimation throughput on a 1-hour 3-axis 250 Hz trace, its memory, and the
identification time of a ~200 s air cut (issue 3: >= 2 million samples/s on one core, i.e. the
1-hour trace in < 0.5 s; memory <= 20x the trace; identification of 200 s in <= 10 s).

The 1-hour trace is the simulated test-workpiece (dmc850v, seed 9302) tiled 18 times with
continuous time and positions shifted so the tiles join; the model is identified on the
identification scenario (seed 9301). Single process; numpy may use one core per call.
Run: ``python -m benchmarks drive_speed``.
"""

from __future__ import annotations

import subprocess
import sys
import time
import tracemalloc
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import spindlewatch.drive.estimate as est_mod
from spindlewatch.drive.estimate import estimate
from spindlewatch.drive.identify import identify
from spindlewatch.drive.model import DriveModel
from spindlewatch.drive.registry import REGISTRY
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import MachineDescription
from spindlewatch.simulate.plant_config import load_plant
from spindlewatch.simulate.scenarios import run_scenario
from spindlewatch.traces.trace import AxisTrace, Trace

ROOT = Path(__file__).resolve().parents[1]


def _tile(tr: Trace, reps: int) -> Trace:
    n = tr.n
    axes = {}
    for a, ax in tr.axes.items():
        shift = np.repeat(np.arange(reps) * 0.0, n)
        axes[a] = AxisTrace(np.tile(ax.torque_nm, reps), np.tile(ax.pos_mm, reps) + shift,
                            np.tile(ax.pos_set_mm, reps) + shift)
    return Trace(time_s=np.arange(n * reps) / tr.fs, axes=axes,
                 spindle_rpm=np.tile(tr.spindle_rpm, reps))


def stage_breakdown(trace: Trace, machine: MachineDescription, model: DriveModel
                    ) -> dict[str, float]:
    """CPU seconds per stage of one ``estimate`` run: signals (differences, angles), each
    effect's ``predict`` (registry names), the stalled-axis stage (its standstill masks and
    ``reconstruct``), the rest ("other": checks, force conversion). Timed by wrapping those
    functions for the run (restored afterwards)."""
    acc: dict[str, float] = defaultdict(float)

    def timed(key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            c0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                acc[key] += time.process_time() - c0
        return wrapper

    saved: list[tuple[Any, str, Any]] = []

    def patch(obj: Any, attr: str, new: Any) -> None:
        saved.append((obj, attr, obj.__dict__[attr]))
        setattr(obj, attr, new)

    for name, spec in REGISTRY.items():
        if "predict" in spec.params_cls.__dict__:
            patch(spec.params_cls, "predict", timed(name, spec.params_cls.__dict__["predict"]))
    patch(AxisSignals, "from_trace",
          classmethod(timed("signals", AxisSignals.__dict__["from_trace"].__func__)))
    patch(est_mod, "_standstill_mask", timed("stalled stage", est_mod._standstill_mask))
    patch(est_mod, "reconstruct", timed("stalled stage", est_mod.reconstruct))
    try:
        c0 = time.process_time()
        estimate(trace, machine, model)
        total = time.process_time() - c0
    finally:
        for obj, attr, old in reversed(saved):
            setattr(obj, attr, old)
    out = dict(acc)
    out["other"] = max(total - sum(acc.values()), 0.0)
    return out


def first_call_s() -> float:
    """CPU seconds of the first ``estimate`` in a fresh interpreter on a 10 s trace, minus a
    second call: the one-off cost of importing and loading the numba kernels (compiled once,
    cached on disk: ``cache=True``)."""
    code = (
        "import time, numpy as np\n"
        "c0 = time.process_time()\n"
        "from spindlewatch.drive.estimate import estimate\n"
        "from benchmarks.bench_drive_speed import tiny_case\n"
        "tr, m, model = tiny_case()\n"
        "c1 = time.process_time(); estimate(tr, m, model); c2 = time.process_time()\n"
        "estimate(tr, m, model); c3 = time.process_time()\n"
        "print((c2 - c1) - (c3 - c2), c1 - c0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=ROOT, check=True)
    first, _ = (float(x) for x in r.stdout.split())
    return first


def tiny_case() -> tuple[Trace, MachineDescription, DriveModel]:
    """A 10 s 3-axis trace with every effect and standstill active, and its machine/model
    (synthetic, deterministic: for the first-call measurement only)."""
    machine = MachineDescription.load(ROOT / "examples" / "dmc850v.toml")
    fs = machine.sample_rate_hz
    n = int(10 * fs)
    t = np.arange(n) / fs
    x = np.where(t < 5, 10 * t, 50.0)
    axes = {a: AxisTrace(np.sin(t), x, x) for a in ("x", "y", "z")}
    tr = Trace(time_s=t, axes=axes, spindle_rpm=np.full(n, 1000.0))
    from spindlewatch.drive.effects.friction import FrictionParams
    from spindlewatch.drive.effects.ripple import RippleParams
    from spindlewatch.drive.effects.standstill import StandstillParams
    from spindlewatch.drive.model import AxisModel

    eff = {"friction": FrictionParams(0.5, 0.1, 2.0, 1e-3, 0.01, (0.0, 100.0), (0.1, -0.1)),
           "ripple": RippleParams((1, 24), (0.01, 0.02), (0.0, 0.01), (1,), (0.01,), (0.0,)),
           "standstill": StandstillParams(erase_nm=1.0)}
    model = DriveModel({a: AxisModel(dict(eff)) for a in axes}, fs, "0" * 64)
    return tr, machine, model


def main() -> None:
    machine = MachineDescription.load(ROOT / "examples" / "dmc850v.toml")
    plant = load_plant(ROOT / "examples" / "dmc850v.plant.toml")
    ident = run_scenario("identification", machine, plant, 9301)
    work = run_scenario("test-workpiece", machine, plant, 9302)
    times = []
    for _ in range(2):
        t0 = time.perf_counter()
        res = identify(ident, machine)
        times.append(time.perf_counter() - t0)
    print(f"identification of a {ident.n / ident.fs:.0f} s 3-axis air cut: "
          f"{min(times):.2f} s (best of 2; bar <= 10 s for 200 s)")
    reps = int(np.ceil(3600.0 * work.fs / work.n))
    big = _tile(work, reps)
    big = big.slice(0, int(3600 * work.fs))
    trace_bytes = sum(ax.torque_nm.nbytes * 3 for ax in big.axes.values()) + big.time_s.nbytes
    estimate(big.slice(0, 50000), machine, res.model)  # warm caches
    runs, cpu = [], []
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.process_time()
        estimate(big, machine, res.model)
        runs.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    t, tc = min(runs), min(cpu)
    rows = big.n
    with open("/proc/loadavg", encoding="ascii") as f:
        load = f.read().split()[0]
    print(f"estimate, 1 h x 3 axes at 250 Hz ({rows} rows, {3 * rows} axis samples): "
          f"wall {t:.3f} s, CPU {tc:.3f} s (best of 5; load average {load}) -> "
          f"{rows / t / 1e6:.2f} M rows/s wall, {rows / tc / 1e6:.2f} M rows/s CPU "
          f"(bar: 2 M samples/s, the hour in < 0.5 s)")
    tracemalloc.start()
    estimate(big, machine, res.model)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"peak extra memory during estimate: {peak / 1e6:.0f} MB = {peak / trace_bytes:.1f}x "
          f"the trace's arrays ({trace_bytes / 1e6:.0f} MB; bar <= 20x; numpy allocations, "
          "tracemalloc; the numba kernels write into numpy-allocated arrays)")
    stages = stage_breakdown(big, machine, res.model)
    total = sum(stages.values())
    print("per stage, CPU s over the 3 axes (one instrumented run; sums to "
          f"{total:.3f} s):")
    for k, v in sorted(stages.items(), key=lambda kv: -kv[1]):
        print(f"  {k:<28}{v:7.3f} s  {100 * v / total:5.1f} %")
    t0 = time.process_time()
    estimate(big, machine, res.model, components=True)
    print(f"estimate with components: {time.process_time() - t0:.3f} s CPU")
    print(f"first estimate in a fresh process (numba kernels loaded from their on-disk cache, "
          f"10 s trace): +{first_call_s():.3f} s CPU once")


if __name__ == "__main__":
    main()
