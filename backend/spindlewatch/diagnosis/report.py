"""Step 5, show: the diagnosis report (report.json), the final model and an offline HTML page.

report.json (``format`` = "spindlewatch.diagnosis-report", ``version`` = 1)::

    {"format", "version", "created_utc", "machine", "mode": "refit" | "fixed",
     "compare": {axis: "torque" | "reference_force"}, "runtime_s",
     "effects": [{"axis", "name", "params", "summary", "evidence", "gap_before", "gap_after",
                  "gap_before_record", "gap_after_record", "step"}],
     "steps": [{"axis", "step", "gap_record_nm", "chosen", "candidates": [evidence...]}],
     "gap_history": {axis: [record RMS gap after 0, 1, ... added effects [N*m]]},
     "locate": {axis: {...diagnosis.locate...}},
     "force_metrics": {"before": drive.metrics.score, "after": ...} (reference traces only),
     "notes": [...], "model_file": "model.json"}

``gap_before`` / ``gap_after``: held-out (cross-validated) RMS gap [N*m] without / with the
effect; ``*_record``: the same on the whole record after refitting the chain. ``evidence``: the
selection figures (diagnosis.select) and the location figures of the revealing coordinate.
Plots: per finding the gap against its revealing coordinate (binned means, with the fitted effect
on top) and the gap shrinking step by step; plotly with its JS embedded (works offline).
"""

from __future__ import annotations

import html
import json
import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from spindlewatch.diagnosis.catalogue import Candidate
from spindlewatch.diagnosis.compare import AxisResidual
from spindlewatch.diagnosis.effects._common import direction_sign
from spindlewatch.diagnosis.effects.load_friction import perpendicular_force
from spindlewatch.drive.effects.base import ChainContext, params_to_dict
from spindlewatch.drive.effects.friction import sign_speed_from_noise
from spindlewatch.drive.model import DriveModel

FORMAT = "spindlewatch.diagnosis-report"
VERSION = 1
N_BINS = 80
N_SCATTER = 1500


@dataclass
class Finding:
    """One named and added effect (see module doc for the fields)."""

    axis: str
    name: str
    step: int
    params: Any
    summary: dict[str, float]
    evidence: dict[str, Any]
    gap_before: float
    gap_after: float
    gap_before_record: float = math.nan
    gap_after_record: float = math.nan
    plot: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (as in report.json ``effects``)."""
        return {"axis": self.axis, "name": self.name, "step": self.step,
                "params": params_to_dict(self.params), "summary": self.summary,
                "evidence": self.evidence, "gap_before": self.gap_before,
                "gap_after": self.gap_after, "gap_before_record": self.gap_before_record,
                "gap_after_record": self.gap_after_record}


@dataclass
class DiagnosisReport:
    """What ``diagnose`` returns: findings in the order found, the per-step candidate tables,
    the location figures, the final and base models, force metrics (reference traces)."""

    findings: list[Finding]
    steps: list[dict[str, Any]]
    gap_history: dict[str, list[float]]
    locate: dict[str, dict[str, Any]]
    model: DriveModel
    base_model: DriveModel
    mode: str
    compare: dict[str, str]
    machine: str = "machine"
    force_metrics: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    runtime_s: float = 0.0
    created_utc: str = field(
        default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds"))

    @property
    def named(self) -> list[str]:
        """Names of the found effects in the order found."""
        return [f.name for f in self.findings]

    def to_dict(self) -> dict[str, Any]:
        """The report.json mapping (module doc)."""
        out: dict[str, Any] = _clean({
            "format": FORMAT, "version": VERSION, "created_utc": self.created_utc,
            "machine": self.machine, "mode": self.mode, "compare": self.compare,
            "runtime_s": self.runtime_s, "effects": [f.to_dict() for f in self.findings],
            "steps": self.steps, "gap_history": self.gap_history, "locate": self.locate,
            "force_metrics": self.force_metrics, "notes": self.notes,
            "model_file": "model.json"})
        return out

    def to_json(self) -> str:
        """report.json text (strict JSON: non-finite numbers become null)."""
        return json.dumps(self.to_dict(), indent=1, allow_nan=False)


def _clean(x: Any) -> Any:
    """JSON-safe copy: numpy scalars to Python, non-finite floats to None, tuples to lists."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return [_clean(v) for v in x.tolist()]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def reveal_plot(cand: Candidate, params: Any, res: AxisResidual) -> dict[str, Any]:
    """Binned gap and fitted effect against the candidate's revealing coordinate (moving rows)."""
    sig = res.sig
    extra = {"process_torque": res.process_torque,
             "perp_force_n": perpendicular_force(res.other_force_n, sig.n, sig.fs)}
    label, x, signed = cand.coordinate(sig, params, extra)
    pred = res.gap_change(np.asarray(params.predict(
        sig, ChainContext(res.process_torque, res.components, res.other_force_n)),
        dtype=np.float64))
    y = res.residual.copy()
    if signed:
        s = direction_sign(sig.v_act, sign_speed_from_noise(sig))
        y, pred = y * s, pred * s
    m = res.rows & np.isfinite(x)
    xs, ys, ps = x[m], y[m], pred[m]
    if xs.size < 2:
        return {}
    logx = bool(xs.min() > 0 and xs.max() / max(xs.min(), 1e-12) > 100)
    edges = (np.geomspace(xs.min(), xs.max() * 1.0001, N_BINS + 1) if logx
             else np.linspace(xs.min(), xs.max() + 1e-12, N_BINS + 1))
    j = np.clip(np.digitize(xs, edges) - 1, 0, N_BINS - 1)
    cnt = np.bincount(j, minlength=N_BINS)
    ok = cnt > 0
    mx = np.bincount(j, xs, N_BINS)[ok] / cnt[ok]
    my = np.bincount(j, ys, N_BINS)[ok] / cnt[ok]
    mp = np.bincount(j, ps, N_BINS)[ok] / cnt[ok]
    pick = np.random.default_rng(0).choice(xs.size, min(N_SCATTER, xs.size), replace=False)
    return {"label": label, "log_x": logx, "signed": signed, "x": mx, "gap": my, "effect": mp,
            "scatter_x": xs[pick], "scatter_gap": ys[pick]}


def _figures(rep: DiagnosisReport) -> list[Any]:
    import plotly.graph_objects as go

    figs = []
    for f in rep.findings:
        p = f.plot
        if not p:
            continue
        fig = go.Figure()
        sgn = " x direction sign" if p["signed"] else ""
        fig.add_scatter(x=p["scatter_x"], y=p["scatter_gap"], mode="markers", opacity=0.25,
                        marker={"size": 3, "color": "#999999"}, name="gap (samples)")
        fig.add_scatter(x=p["x"], y=p["gap"], mode="markers+lines", name="gap, binned mean",
                        line={"color": "#0072B2"})
        fig.add_scatter(x=p["x"], y=p["effect"], mode="lines", name=f"fitted {f.name}",
                        line={"color": "#D55E00", "width": 3})
        fig.update_layout(
            title=(f"step {f.step}, axis {f.axis.upper()}: {f.name} — held-out gap "
                   f"{f.gap_before:.4g} -> {f.gap_after:.4g} N*m"),
            xaxis_title=p["label"], yaxis_title=f"gap{sgn} [N*m]",
            xaxis_type="log" if p["log_x"] else "linear")
        figs.append(fig)
    fig = go.Figure()
    for a, g in rep.gap_history.items():
        labels = ["base"] + [f.name for f in rep.findings if f.axis == a]
        fig.add_scatter(x=labels[:len(g)], y=g, mode="lines+markers", name=f"axis {a.upper()}")
    fig.update_layout(title="gap (RMS on the moving samples) step by step",
                      yaxis_title="RMS gap [N*m]", xaxis_title="chain after adding")
    figs.append(fig)
    return figs


def _figs(summary: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:.4g}" for k, v in summary.items()
                     if isinstance(v, float | int) and math.isfinite(v))


def to_html(rep: DiagnosisReport) -> str:
    """The offline HTML report (plotly JS embedded once)."""
    import plotly.io as pio

    figs = _figures(rep)
    parts = [pio.to_html(f, full_html=False, include_plotlyjs=(i == 0))
             for i, f in enumerate(figs)]
    rows = "".join(
        f"<tr><td>{f.step}</td><td>{f.axis.upper()}</td><td>{html.escape(f.name)}</td>"
        f"<td>{html.escape(_figs(f.summary))}</td><td>{f.gap_before:.4g}</td>"
        f"<td>{f.gap_after:.4g}</td><td>{f.evidence.get('heldout_gain', 0.0) * 100:.1f} %</td>"
        "</tr>" for f in rep.findings) or "<tr><td colspan=7>no effect named: no candidate " \
        "improves the held-out error significantly</td></tr>"
    head = ("<tr><th>step</th><th>axis</th><th>effect</th><th>figures</th>"
            "<th>held-out gap before [N*m]</th><th>after [N*m]</th><th>gain</th></tr>")
    text = json.dumps({"steps": _clean(rep.steps), "locate": _clean(rep.locate),
                       "force_metrics": _clean(rep.force_metrics), "notes": rep.notes},
                      indent=1)
    return ("<!doctype html><html><head><meta charset='utf-8'><title>SpindleWatch diagnosis"
            "</title><style>body{font-family:sans-serif;margin:1em}table{border-collapse:"
            "collapse}td,th{border:1px solid #ccc;padding:4px}</style></head><body>"
            f"<h1>SpindleWatch model diagnosis ({html.escape(rep.machine)}, mode {rep.mode})</h1>"
            f"<table>{head}{rows}</table>" + "".join(parts)
            + f"<h2>Evidence</h2><pre>{html.escape(text)}</pre></body></html>")


def write_report(rep: DiagnosisReport, out_dir: str | Path) -> dict[str, Path]:
    """Write report.json, model.json (the final model), base_model.json and report.html."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    paths = {"report": d / "report.json", "model": d / "model.json",
             "base_model": d / "base_model.json", "html": d / "report.html"}
    paths["report"].write_text(rep.to_json(), encoding="utf-8")
    rep.model.save(paths["model"])
    rep.base_model.save(paths["base_model"])
    paths["html"].write_text(to_html(rep), encoding="utf-8")
    return paths
