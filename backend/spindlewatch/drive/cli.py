"""``spindlewatch identify | estimate | score``: the drive chain from the command line.

    spindlewatch identify IDENT.csv --machine M.toml -o MODEL.json [--report out.html]
                          [--calibration CAL.csv ...]
    spindlewatch estimate TRACE.csv --model MODEL.json --machine M.toml
                          [--method chain|dolen|observer] [--components] -o F.csv
    spindlewatch score TRACE.csv F.csv [--machine M.toml] [--report out.html]

F.csv columns: time_s, fx_n, fy_n, fz_n (force on the tool [N]); with --components also
``<axis>_<effect>_nm`` (each effect's torque [N*m]) and ``<axis>_process_nm``.
Exit codes: 0 ok, 2 bad input (message says what and how to fix).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from spindlewatch.drive.calibrate import calibrate
from spindlewatch.drive.estimate import direct_motor_force, estimate
from spindlewatch.drive.identify import IdentificationError, identify
from spindlewatch.drive.metrics import score
from spindlewatch.drive.model import DriveModel
from spindlewatch.drive.periodic import PeriodicOptions
from spindlewatch.machine import MachineDescription, MachineDescriptionError
from spindlewatch.traces.io import TraceValidationError, read_trace
from spindlewatch.traces.trace import AXES, Trace


def register(sub: Any) -> None:
    """Add the identify, estimate and score subcommands."""
    p = sub.add_parser("identify", help="fit the drive chain from an air-cut trace",
                       description="Fit every drive effect from an air-cut trace (CSV/Parquet, "
                                   "v1 columns: torque N*m, positions mm) and write MODEL.json.")
    p.add_argument("trace", help="air-cut trace file")
    p.add_argument("--machine", required=True, help="machine description (.toml/.json)")
    p.add_argument("-o", "--output", required=True, help="model file to write (.json)")
    p.add_argument("--report", help="optional HTML report with plots (offline plotly)")
    p.add_argument("--calibration", action="append", default=[], metavar="CAL",
                   help="trace of cuts with a reference force (f<axis>_ref_n, e.g. a "
                        "dynamometer run at commissioning): calibrate each axis' transfer stage "
                        "on it (drive/calibrate.py); repeatable")
    p.set_defaults(func=_cmd_identify)

    p = sub.add_parser("estimate", help="process force on the tool from a trace",
                       description="Estimate the process force on the tool [N] per axis.")
    p.add_argument("trace", help="trace file (CSV/Parquet, v1 columns)")
    p.add_argument("--model", required=True, help="MODEL.json from `spindlewatch identify`")
    p.add_argument("--machine", required=True, help="machine description (.toml/.json)")
    p.add_argument("--method", default="chain", choices=["chain", "dolen", "observer"],
                   help="chain: the correction chain (default); dolen / observer: seed 001")
    p.add_argument("--components", action="store_true",
                   help="also write each effect's torque per axis [N*m]")
    p.add_argument("--periodic", action="store_true",
                   help="chain only: keep the force at the spindle harmonics while the spindle "
                        "turns at constant speed, with the exact harmonic acceleration "
                        "(drive/periodic.py; seed 001's harmonic output)")
    p.add_argument("--teeth", type=int, default=None,
                   help="with --periodic: the tool's tooth count z (keeps DC, spindle, tooth "
                        "passing and 2x; without it every order up to 0.4 fs)")
    p.add_argument("-o", "--output", required=True, help="F.csv to write")
    p.set_defaults(func=_cmd_estimate)

    p = sub.add_parser("score", help="seed-000 eq. 2 accuracy of F.csv against the trace's "
                                     "reference force", description="Print JSON figures.")
    p.add_argument("trace", help="trace with reference force columns f<axis>_ref_n")
    p.add_argument("forces", help="F.csv from `spindlewatch estimate`")
    p.add_argument("--machine", help="machine description: adds the direct-motor-force baseline")
    p.add_argument("--report", help="optional HTML report with plots (offline plotly)")
    p.set_defaults(func=_cmd_score)


def _fail(msg: str) -> int:
    print(f"error: {msg}", file=sys.stderr)
    return 2


def _load(trace_path: str, machine_path: str | None) -> tuple[Trace, MachineDescription | None]:
    trace = read_trace(trace_path)
    machine = MachineDescription.load(machine_path) if machine_path else None
    return trace, machine


def _cmd_identify(args: argparse.Namespace) -> int:
    try:
        trace, machine = _load(args.trace, args.machine)
        assert machine is not None
        res = identify(trace, machine)
        model = res.model
        cal = None
        if args.calibration:
            cal_traces = []
            for path in args.calibration:
                try:
                    cal_traces.append(read_trace(path))
                except (TraceValidationError, OSError) as e:
                    raise ValueError(f"calibration trace {path}: {e}") from e
            cal = calibrate(model, cal_traces, machine)
            model = cal.model
    except (TraceValidationError, MachineDescriptionError, IdentificationError,
            OSError, ValueError) as e:
        return _fail(str(e))
    model.save(args.output)
    for m in res.report.modules:
        q = m.quality
        fig = (f"rms {q['rms_before_nm']:.4g} -> {q['rms_after_nm']:.4g} N*m"
               if "rms_before_nm" in q and "rms_after_nm" in q else "")
        print(f"{m.axis.upper()} {m.name:<11} {'ok' if m.identified else 'NOT identified':<15}"
              f" {fig}")
    for n in res.report.notes():
        print(f"  note: {n}")
    if cal is not None:
        for a, c in cal.axes.items():
            print(f"{a.upper()} calibration ok      {c.note()}")
        for a, why in cal.skipped.items():
            print(f"{a.upper()} calibration skipped: {why}")
    print(f"wrote {args.output}")
    if args.report:
        from spindlewatch.drive.report_html import identification_report

        Path(args.report).write_text(identification_report(trace, machine, model),
                                     encoding="utf-8")
    return 0


def _cmd_estimate(args: argparse.Namespace) -> int:
    try:
        trace, machine = _load(args.trace, args.machine)
        assert machine is not None
        model = DriveModel.load(args.model)
        if args.teeth is not None and not args.periodic:
            raise ValueError("--teeth is an option of the periodic stage; add --periodic")
        if args.periodic and args.method != "chain":
            raise ValueError(f"--periodic is a stage of the chain; --method {args.method} has "
                             "its own harmonic filtering (seed 001) or none")
        periodic = PeriodicOptions(teeth=args.teeth) if args.periodic else None
        est = estimate(trace, machine, model, method=args.method, components=args.components,
                       periodic=periodic)
    except (TraceValidationError, MachineDescriptionError, OSError, ValueError, KeyError) as e:
        return _fail(str(e))
    cols: dict[str, Any] = {"time_s": est.time_s}
    for a in AXES:
        cols[f"f{a}_n"] = est.force_n.get(a, np.zeros(trace.n))
    for a, comps in est.components.items():
        for name, tau in comps.items():
            cols[f"{a}_{name}_nm"] = tau
    pd.DataFrame(cols).to_csv(args.output, index=False, float_format="%.10g")
    print(f"wrote {args.output} ({trace.n} rows, method {est.method})")
    return 0


def _nan_to_none(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _nan_to_none(v) for k, v in o.items()}
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def _cmd_score(args: argparse.Namespace) -> int:
    try:
        trace, machine = _load(args.trace, args.machine)
        f = pd.read_csv(args.forces)
    except (TraceValidationError, MachineDescriptionError, OSError, ValueError) as e:
        return _fail(str(e))
    if not trace.ref_force_n:
        return _fail(f"{args.trace} has no reference force columns (f<axis>_ref_n): nothing to "
                     "score against")
    if len(f) != trace.n:
        return _fail(f"{args.forces} has {len(f)} rows, the trace {trace.n}: estimate the same "
                     "trace")
    est = {a: f[f"f{a}_n"].to_numpy(dtype=np.float64) for a in trace.ref_force_n
           if f"f{a}_n" in f}
    direct = direct_motor_force(trace, machine) if machine is not None else None
    res = score(dict(trace.ref_force_n), est, trace.fs, direct=direct)
    print(json.dumps(_nan_to_none(res), indent=1))
    if args.report:
        from spindlewatch.drive.report_html import score_report

        Path(args.report).write_text(score_report(trace, est, direct, res), encoding="utf-8")
    return 0
