"""Seed 000 eq. 2 figures against closed forms; the identify/estimate/score CLI end to end."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from spindlewatch.cli import main
from spindlewatch.drive.metrics import active_mask, deviations, lowpass_zero_phase, score
from spindlewatch.traces.io import write_trace
from spindlewatch.traces.trace import AxisTrace, Trace

FS = 250.0


def test_deviations_closed_form() -> None:
    t = np.arange(5000) / FS
    ref = 1000.0 + 300.0 * np.sin(2 * np.pi * 0.5 * t)
    r = math.sqrt(1000.0**2 + 300.0**2 / 2)  # RMS of offset + sine
    d = deviations(ref, ref + 50.0)
    assert d["mean_dev"] == pytest.approx(50.0 / r, rel=1e-3)
    assert d["max_dev"] == pytest.approx(50.0 / r, rel=1e-3)
    assert d["corr"] == pytest.approx(1.0, abs=1e-12)  # mean-free: an offset does not matter
    assert deviations(ref, 1000.0 - 300.0 * np.sin(2 * np.pi * 0.5 * t))["corr"] == \
        pytest.approx(-1.0, abs=1e-9)
    assert d["rms_ref_n"] == pytest.approx(r, rel=1e-3)


def test_score_improvement_and_filter() -> None:
    t = np.arange(10000) / FS
    ref = {"x": np.where((t > 5) & (t < 35), 800.0, 0.0)}
    rng = np.random.default_rng(0)
    est = {"x": ref["x"] + 40.0 * rng.standard_normal(t.size)}
    direct = {"x": ref["x"] + 200.0}
    mask = active_mask(ref, FS)
    res = score(ref, est, FS, mask, direct)["x"]
    # white noise of 40 N: raw mean |e| = 40*sqrt(2/pi); a 1 Hz low-pass keeps ~ 1/8 of it
    assert res["raw"]["mean_dev"] == pytest.approx(40 * math.sqrt(2 / math.pi) / 800, rel=0.05)
    assert res["filtered"]["mean_dev"] < 0.2 * res["raw"]["mean_dev"]
    assert res["direct_raw"]["mean_dev"] == pytest.approx(200 / 800, rel=0.02)
    imp = 100 * (1 - res["raw"]["mean_dev"] / res["direct_raw"]["mean_dev"])
    assert res["improvement_pct"]["raw"] == pytest.approx(imp, rel=1e-12)
    # the active rule: load present (step from 5 to 35 s), edges blurred by the 1 Hz filter
    assert mask[int(20 * FS)] and not mask[int(2 * FS)] and not mask[int(38 * FS)]


def test_lowpass_zero_phase_has_no_delay() -> None:
    t = np.arange(20000) / FS
    x = np.sin(2 * np.pi * 0.1 * t)
    y = lowpass_zero_phase(x, FS)
    k = slice(2000, 18000)
    assert np.max(np.abs(y[k] - x[k])) < 1e-3  # 0.1 Hz << 1 Hz: gain 1, phase 0


def _write_traces(tmp: Path, synth: Any) -> tuple[Path, Path, Path]:
    xs = synth.speed_profile([1, 3, 10, 30, 80], FS)
    cfg = synth.CFG

    def torque(a: str, x: np.ndarray, v: np.ndarray, acc: np.ndarray, t: np.ndarray) -> Any:
        late = np.concatenate([acc[:1], acc[:-1]])
        return 0.01 * cfg.motor_rad_per_mm * late + np.tanh(v / 0.01) * 0.5 + 1e-3 * v

    ident = synth.make_trace({"x": xs}, torque, FS)
    n = ident.n
    f = np.where((ident.time_s > 3) & (ident.time_s < 8), 500.0, 0.0)
    ax = ident.axes["x"]
    proc = Trace(time_s=ident.time_s,
                 axes={"x": AxisTrace(ax.torque_nm + f / cfg.force_per_torque, ax.pos_mm,
                                      ax.pos_set_mm)},
                 spindle_rpm=np.zeros(n), ref_force_n={"x": f})
    pi, pp = tmp / "ident.csv", tmp / "proc.csv"
    write_trace(ident, pi)
    write_trace(proc, pp)
    mt = tmp / "m.toml"
    mt.write_text('name = "t"\nsample_rate_hz = 250\n[axes.x]\nscrew_lead_mm = 10.0\n'
                  'gear_ratio = 1.5\nmoves = "workpiece"\n', encoding="utf-8")
    return pi, pp, mt


def test_cli_identify_estimate_score(tmp_path: Path, synth: Any,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    pi, pp, mt = _write_traces(tmp_path, synth)
    model, fcsv = tmp_path / "model.json", tmp_path / "F.csv"
    assert main(["identify", str(pi), "--machine", str(mt), "-o", str(model)]) == 0
    assert json.loads(model.read_text())["format"] == "spindlewatch.drive-model"
    assert main(["estimate", str(pp), "--model", str(model), "--machine", str(mt),
                 "--components", "-o", str(fcsv)]) == 0
    df = pd.read_csv(fcsv)
    assert list(df.columns[:4]) == ["time_s", "fx_n", "fy_n", "fz_n"]
    assert "x_friction_nm" in df.columns and "x_process_nm" in df.columns
    capsys.readouterr()
    assert main(["score", str(pp), str(fcsv), "--machine", str(mt),
                 "--report", str(tmp_path / "r.html")]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["x"]["filtered"]["mean_dev"] < 0.05
    assert res["x"]["improvement_pct"]["filtered"] > 85.0
    assert "plotly" in (tmp_path / "r.html").read_text()[:200000].lower()
    # the periodic stage: these traces' spindle stands, so it keeps the chain's force exactly
    fper = tmp_path / "Fp.csv"
    assert main(["estimate", str(pp), "--model", str(model), "--machine", str(mt),
                 "--periodic", "--teeth", "4", "-o", str(fper)]) == 0
    assert np.array_equal(pd.read_csv(fper)["fx_n"].to_numpy(), df["fx_n"].to_numpy())
    capsys.readouterr()
    assert main(["estimate", str(pp), "--model", str(model), "--machine", str(mt),
                 "--teeth", "4", "-o", str(fper)]) == 2
    assert "add --periodic" in capsys.readouterr().err
    assert main(["estimate", str(pp), "--model", str(model), "--machine", str(mt),
                 "--periodic", "--method", "dolen", "-o", str(fper)]) == 2
    assert "stage of the chain" in capsys.readouterr().err


def test_cli_identify_refuses_no_motion(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        synth: Any) -> None:
    n = 1000
    tr = Trace(time_s=np.arange(n) / FS,
               axes={"x": AxisTrace(np.zeros(n), np.full(n, 5.0), np.full(n, 5.0))},
               spindle_rpm=np.zeros(n))
    p = tmp_path / "still.csv"
    write_trace(tr, p)
    _, _, mt = _write_traces(tmp_path, synth)
    assert main(["identify", str(p), "--machine", str(mt), "-o", str(tmp_path / "m.json")]) == 2
    assert "does not move" in capsys.readouterr().err


def test_cli_identify_with_calibration(tmp_path: Path, synth: Any,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """``identify --calibration CAL.csv``: a cut at 600 1/min with a known force at 10 and
    40 Hz on a rigid axis (torque = J x'' + s F / k_F + friction, x'' exact) calibrates the
    transfer stage (the note is printed and kept in the model file); a calibration trace whose
    spindle stands gives exit 2 and says what the trace needs; a missing file names it."""
    pi, pp, mt = _write_traces(tmp_path, synth)
    cfg = synth.CFG
    n = 1500
    t = np.arange(n) / FS
    w1, w4 = 2 * np.pi * 10.0, 2 * np.pi * 40.0
    e = 0.005 * np.cos(w1 * t) + 0.002 * np.cos(w4 * t + 0.5)
    acc = -0.005 * w1 ** 2 * np.cos(w1 * t) - 0.002 * w4 ** 2 * np.cos(w4 * t + 0.5)
    x_set = 2.0 * t
    v = 2.0 - 0.005 * w1 * np.sin(w1 * t) - 0.002 * w4 * np.sin(w4 * t + 0.5)
    force = 300.0 * np.cos(w1 * t) + 800.0 * np.cos(w4 * t + 0.3)
    j = 0.01 * cfg.motor_rad_per_mm
    tau = j * acc + cfg.tool_force_sign * force / cfg.force_per_torque \
        + np.tanh(v / 0.01) * 0.5 + 1e-3 * v
    cal = Trace(time_s=t, axes={"x": AxisTrace(tau, x_set + e, x_set)},
                spindle_rpm=np.full(n, 600.0), ref_force_n={"x": force})
    pc = tmp_path / "cal.csv"
    write_trace(cal, pc)
    model = tmp_path / "model.json"
    capsys.readouterr()
    assert main(["identify", str(pi), "--machine", str(mt), "-o", str(model),
                 "--calibration", str(pc)]) == 0
    out = capsys.readouterr().out
    assert "X calibration ok" in out and "force lines" in out
    notes = json.loads(model.read_text())["axes"]["x"]["notes"]
    assert any("calibrated on" in m for m in notes)
    assert main(["identify", str(pi), "--machine", str(mt), "-o", str(model),
                 "--calibration", str(pp)]) == 2
    assert "constant spindle speed" in capsys.readouterr().err
    assert main(["identify", str(pi), "--machine", str(mt), "-o", str(model),
                 "--calibration", str(tmp_path / "nope.csv")]) == 2
    assert "nope.csv" in capsys.readouterr().err
