"""Standstill hold time vs force accuracy and streaming warm-up (issue 5's streaming cost).

The standstill effect keeps the torque held at a stop for ``hold_s`` and fades it over
``fade_s``; that hold dominates the chain's memory and so the warm-up every streamed segment
carries (``drive.estimate.model_warmup_samples``). This benchmark identifies the chain once per
example machine on the same air cut and seven-step test workpiece as ``force_accuracy`` (seeds
9101/9102, 9201/9202), then sets hold_s to each value of HOLDS (everything else of the fit is
independent of hold_s, so this equals ``identify(..., options={"standstill": {"hold_s": h}})``,
checked for the default) and prints per hold: the per-model warm-up [s] and the X/Y/Z filtered
mean deviation, correlation and improvement over the direct motor force on the process-active
samples (bars for X/Y: <= 5 %, >= 0.97, >= 85 %), the RMS force the chain reports at rest
without process ("rest", ideally 0 N; a held friction let go too early shows here), the
cost of a 10 s segment with its warm-up, and the stalled Y axis of the ``stalled-axis`` scenario.

Run: ``python -m benchmarks standstill_hold``.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from spindlewatch.drive.estimate import direct_motor_force, estimate, model_warmup_s
from spindlewatch.drive.identify import identify
from spindlewatch.drive.metrics import score
from spindlewatch.drive.model import AxisModel, DriveModel
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import MachineDescription
from spindlewatch.simulate.plant_config import load_plant
from spindlewatch.simulate.scenarios import run_scenario

ROOT = Path(__file__).resolve().parents[1]
CASES = (("dmc850v", 9101, 9102), ("gantry_mill", 9201, 9202))
HOLDS = (45.0, 20.0, 10.0, 5.0, 2.0)
SEGMENT_S = 10.0


def with_hold(model: DriveModel, hold_s: float) -> DriveModel:
    """A copy of ``model`` whose standstill effects hold for ``hold_s`` [s]."""
    axes = {a: AxisModel({n: (dataclasses.replace(e, hold_s=hold_s) if n == "standstill" else e)
                          for n, e in m.effects.items()}, m.metrics, m.notes)
            for a, m in model.axes.items()}
    return dataclasses.replace(model, axes=axes)


def main() -> None:
    for name, si, sw in CASES:
        machine = MachineDescription.load(ROOT / "examples" / f"{name}.toml")
        plant = load_plant(ROOT / "examples" / f"{name}.plant.toml")
        ident = run_scenario("identification", machine, plant, si)
        work = run_scenario("test-workpiece", machine, plant, sw)
        t0 = time.process_time()
        model = identify(ident, machine).model
        print(f"\n--- {name} (identification {time.process_time() - t0:.1f} s CPU); "
              f"identified hold_s per axis: "
              f"{ {a: m.effects['standstill'].hold_s for a, m in model.axes.items()} }")
        ref = dict(work.ref_force_n or {})
        active = np.asarray(work.meta["process_active"], dtype=bool)
        direct = direct_motor_force(work, machine)
        for h in HOLDS:
            m = with_hold(model, h)
            w = model_warmup_s(m)
            force = estimate(work, machine, m).force_n
            sc = score(ref, force, work.fs, active, direct)
            cells = []
            for a in sc:
                f = sc[a]["filtered"]
                sig = AxisSignals.from_trace(work, a, machine.axes[a], fs=work.fs)
                rest = ~active & m.axes[a].effects["standstill"].mask(sig)
                idle = float(np.sqrt(np.mean(force[a][rest] ** 2)))
                cells.append(f"{a.upper()} {100 * f['mean_dev']:5.2f}% corr {f['corr']:.4f} "
                             f"impr {sc[a]['improvement_pct']['filtered']:5.1f}% "
                             f"rest {idle:4.0f} N")
            print(f" hold {h:4.0f} s: warm-up {w:5.1f} s (10 s segment costs "
                  f"{(SEGMENT_S + w) / SEGMENT_S:.1f}x) | " + " | ".join(cells))
    stalled()


def stalled(hold_values: tuple[float, ...] = HOLDS) -> None:
    """Y (stalled) RMS error of the chain on the ``stalled-axis`` scenario (dmc850v, eval seed
    31, identification seed 202 as ``stalled_axis``) per hold, raw and 1 Hz, process-active."""
    from scipy.signal import butter, sosfiltfilt

    machine = MachineDescription.load(ROOT / "examples" / "dmc850v.toml")
    plant = load_plant(ROOT / "examples" / "dmc850v.plant.toml")
    trace = run_scenario("stalled-axis", machine, plant, 31)
    model = identify(run_scenario("identification", machine, plant, 202), machine).model
    fy = np.asarray((trace.ref_force_n or {})["y"])
    active = np.asarray(trace.meta["process_active"], dtype=bool)
    sos = butter(2, 1.0, fs=trace.fs, output="sos")
    print(f"\n--- stalled-axis (dmc850v, Y at standstill during X cuts, "
          f"{trace.n / trace.fs:.0f} s)")
    for h in hold_values:
        est = estimate(trace, machine, with_hold(model, h), stalled=None).force_n["y"]
        rms = float(np.sqrt(np.mean(fy[active] ** 2)))
        raw = float(np.sqrt(np.mean((est - fy)[active] ** 2))) / rms
        filt = float(np.sqrt(np.mean((sosfiltfilt(sos, est) - sosfiltfilt(sos, fy))[active]
                                     ** 2))) / rms
        print(f" hold {h:4.0f} s: Y RMS error {100 * raw:5.1f} % raw, {100 * filt:5.1f} % 1 Hz")


if __name__ == "__main__":
    main()
