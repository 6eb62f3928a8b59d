"""Step 3, name: fit every candidate on training folds, choose by out-of-sample error reduction.

Blocked, interleaved cross-validation: the record is cut into blocks of ``block_s`` seconds
(default 4 s, long against the filtered noise's correlation time; a model error that persists
over a whole segment is longer, which the run test below accounts for), block b belongs to
fold b mod K (K = 5), so every fold sees every part of the program (slow and fast moves, early
and late) while neighbouring samples never sit on both sides of a split. For each fold the
candidate is fitted on its fit rows (quasi-static or all moving samples, per candidate:
diagnosis.compare) of the other folds, with the base model's linear directions refitted beside
it (``nuisance``: :func:`nuisance_design`; a given model's friction directions only), and
predicts the held-out fold; the baseline is the nuisance-only refit.
Figures per candidate:

- held-out gain ``G = 1 - SSE_cand / SSE_base`` summed over folds;
- block statistic ``t = mean(dSSE_b) / (std(dSSE_b) / sqrt(B))`` over the B held-out blocks
  (dSSE_b = SSE_base,b - SSE_cand,b): a paired test that the improvement is not one lucky block;
- dBIC = n ln(SSE_1 / SSE_0) + k ln n on the whole record (reported; the residual is coloured, so
  the BIC alone overstates significance).

Significant when ``G >= min_gain`` (default 10 %), no fold gets worse by more than
``max_fold_loss`` (2 %) and at least ``min_folds`` (2) folds improve by >= 5 %: the improvement
is seen in more than one held-out part of the record. The block t statistic is reported but not
required (a large effect concentrated in the fast or the slow moves gives a few very large block
differences and so a modest t: 98 % held-out gain on a mass mismatch came with t = 1.9).

Against a reference force, friction-like candidates (judged on the quasi-static rows) must
moreover pass a paired t test over the RUNS of those rows (maximal stretches of consecutive
judged samples: the constant-speed segments between transients), one-sided at ``run_level``
(97.5 %)::

    d_j = sum_run j (r_base^2 - r_cand^2),   t = mean(d) / (std(d) / sqrt(J)) >= t_{0.975, J-1}

Why runs and not the 4 s blocks: the gap's level is correlated over a whole segment (a given
model's per-pass error is one offset per pass), so the blocks of one pass are not independent,
and every interleaved fold holds a piece of every pass: a candidate that fits a few pass-level
offsets predicts the held-out pieces of the same passes and gains in every fold. Measured: with
load_dependent_friction added to the milling traces, the other axes' force estimates leave one
offset per cutting pass (+4.0 and +2.4 N on 2 of 5 passes, the estimate of F_perp 20-45 N low
there, times mu); thermal_drift then took 30 % of the quasi-static SSE in every fold (named as a
second effect in 4 of 8 hidden load-friction cases, Stribeck in 2). Consecutive segments are
separated by a transient or a standstill and share no run-level error, so they are the
independent units. Not on air cuts: there the per-run level is the plant's own torque (a level
that changes from run to run is what thermal drift or position friction IS), no other axis's
estimate enters the gap, and an effect confined to a few runs is the rule, for which a t over
all runs has little power: a Stribeck hump at v_S = 0.6 mm/s lives in the 4 slow sweeps of 73
runs and gave t = 1.76 < 1.99 with a 39 % held-out gain positive in all 5 folds (the 200 s 3-axis
`bench_time` trace of benchmarks/bench_diagnosis.py, named before the test, missed with it).
Hidden effects on the single-axis air cuts (J = 73-77 runs): t = 4.3-8.1.

A candidate that re-estimates a parameter the given model already has (``inertia_mismatch``:
the added inertia dJ against the model's J; mode fixed) must moreover show a change beyond the
uncertainty of both estimates, a two-sample z test at ``min_param_z`` (2, two-sided ~95 %)::

    z = dJ / sqrt(se_model^2 + se_jack^2)

se_model: the given model's own standard error of J, from its identification metrics,
``J (rms_after / rms_before) / sqrt(n)`` (one-parameter least squares, white residual: a LOWER
bound, so the test errs towards naming); se_jack: the grouped (delete-one-fold) jackknife of dJ
over the K fold fits, ``sqrt((K-1)/K sum (dJ_k - mean)^2)`` (the folds are blocks, so this
carries the residual's autocorrelation). Why: against a reference force the 1 Hz gap of a milling
trace is dominated by the transients, so a dJ of 0.2-0.3 % of J (2-3 kg, within one se_model
of the clean plant's identification) gave held-out gains of 2-8 % (12 % with the plant's sign
width), a mass added since the model (150-450 kg) gives z > 100.

The named effect is the significant candidate with the largest G. The evidence of every
candidate is kept.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from spindlewatch.diagnosis.catalogue import CANDIDATES, Candidate
from spindlewatch.diagnosis.compare import AxisResidual
from spindlewatch.diagnosis.effects._common import small_lstsq
from spindlewatch.drive.effects.base import ChainContext, FitContext, FloatArray

BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class SelectOptions:
    """folds K; block_s [s]; min_gain [-]; max_fold_loss [-]; min_folds, fold_gain [-];
    min_param_z [-]; run_level [-] one-sided level of the run t test (module doc)."""

    folds: int = 5
    block_s: float = 4.0
    min_gain: float = 0.10
    max_fold_loss: float = 0.02
    min_folds: int = 2
    fold_gain: float = 0.05
    min_param_z: float = 2.0
    run_level: float = 0.975


# candidates that re-estimate a parameter of the given model: name -> its summary key
REESTIMATES = {"inertia_mismatch": "added_inertia_kgm2"}


@dataclass
class Evidence:
    """Cross-validated evidence for one candidate on one axis (figures of the module doc).

    rms_before_nm / rms_after_nm : held-out RMS gap of the baseline / with the candidate [N*m]
    params : the candidate fitted on the whole record; summary : its physical figures
    """

    axis: str
    name: str
    gain: float
    t_stat: float
    fold_gains: list[float]
    dbic: float
    rms_before_nm: float
    rms_after_nm: float
    significant: bool
    params: Any = None
    summary: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    error: str | None = None
    fit_s: float = 0.0
    param_z: float | None = None
    run_t: float | None = None
    n_runs: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (params as their summary; the full params live in the finding)."""
        return {"axis": self.axis, "name": self.name, "heldout_gain": self.gain,
                "block_t": self.t_stat, "fold_gains": self.fold_gains, "dbic": self.dbic,
                "heldout_rms_before_nm": self.rms_before_nm,
                "heldout_rms_after_nm": self.rms_after_nm, "significant": self.significant,
                "summary": self.summary, "notes": self.notes, "error": self.error,
                "fit_s": self.fit_s, "param_z": self.param_z, "run_t": self.run_t,
                "n_runs": self.n_runs}


def folds_of(t: FloatArray, k: int, block_s: float) -> tuple[npt.NDArray[np.int64],
                                                              npt.NDArray[np.int64]]:
    """(fold index, block index) per sample (module doc)."""
    b = np.floor((t - t[0]) / block_s).astype(np.int64)
    return b % k, b


def nuisance_design(res: AxisResidual, base: Mapping[str, Any], *,
                    inertia: bool = True) -> FloatArray:
    """The base model's linear directions: constant, s(v), v (friction) and, with ``inertia``,
    the unit-inertia torque; each mapped like a candidate's torque onto the gap
    (``res.gap_change``: itself on an air cut, low-passed at 1 Hz against a reference force)."""
    from spindlewatch.diagnosis.effects._common import direction_sign
    from spindlewatch.drive.effects.inertia import InertiaParams

    sig = res.sig
    cols = [np.ones(sig.n)]
    fr = base.get("friction")
    eps = float(getattr(fr, "sign_speed_mm_s", 1e-3))
    cols += [direction_sign(sig.v_act, eps), sig.v_act]
    j = base.get("inertia")
    if inertia and isinstance(j, InertiaParams):
        u = InertiaParams(1.0, j.lead_samples, j.w0_rad_s, j.zeta, j.delay_samples,
                          j.accel_limit_mm_s2)
        cols.append(u.predict(sig))
    return np.column_stack([res.gap_change(np.asarray(c, dtype=np.float64)) for c in cols])


def _predict(cand: Candidate, params: Any, res: AxisResidual) -> FloatArray:
    """The candidate's change of the gap (its torque, low-passed in mode reference_force)."""
    ctx = ChainContext(res.process_torque, res.components, res.other_force_n)
    return res.gap_change(np.asarray(params.predict(res.sig, ctx), dtype=np.float64))


def _fit(cand: Candidate, res: AxisResidual, usable: BoolArray, nuis: FloatArray | None,
         extra_opts: Mapping[str, Any]) -> tuple[Any, list[str]]:
    sig = res.sig
    opts = dict(extra_opts)
    if nuis is not None:
        opts["nuisance"] = nuis
    fctx = FitContext(sig.config, res.axis, sig.fs, res.components, usable, opts)
    f = cand.fit(sig, res.residual, fctx)
    return f.params, list(f.notes)


def _sse_parts(e: FloatArray, pred: FloatArray, nuis: FloatArray | None, train: BoolArray,
               ) -> FloatArray:
    """Residual after the candidate's prediction and the nuisance refit on ``train``."""
    r = e - pred
    if nuis is not None:
        c = small_lstsq(nuis[train], r[train])
        r = r - np.einsum("ij,j->i", nuis, c)
    return r


def model_standard_errors(metrics: Mapping[str, Any]) -> dict[str, float]:
    """The given model's standard error of each parameter a candidate re-estimates
    (:data:`REESTIMATES`), from its identification metrics (module doc): candidate name -> se in
    the unit of its summary key. Empty when the metrics lack the figures."""
    m = metrics.get("inertia")
    if not isinstance(m, Mapping):
        return {}
    try:
        j, before = float(m["inertia_kgm2"]), float(m["rms_before_nm"])
        after, n = float(m["rms_after_nm"]), float(m["n_samples"])
    except (KeyError, TypeError, ValueError):
        return {}
    if not (before > 0 and n > 0 and math.isfinite(j * after)):
        return {}
    return {"inertia_mismatch": abs(j) * after / before / math.sqrt(n)}


def jackknife_se(values: Sequence[float]) -> float:
    """Grouped (delete-one-group) jackknife standard error of K leave-one-fold-out estimates:
    ``sqrt((K-1)/K sum (v_k - mean)^2)`` (Efron & Tibshirani 1993, eq. 11.5)."""
    v = np.asarray(values, dtype=np.float64)
    if v.size < 2:
        return math.inf
    return float(math.sqrt((v.size - 1) / v.size * float(np.sum((v - v.mean()) ** 2))))


def runs_of(rows: BoolArray) -> npt.NDArray[np.int64]:
    """Run label per sample: 0, 1, ... for each maximal stretch of consecutive ``rows``, -1
    outside them."""
    start = rows & ~np.concatenate([[False], rows[:-1]])
    lab = np.cumsum(start) - 1
    return np.asarray(np.where(rows, lab, -1), dtype=np.int64)


def run_t_test(base_r: FloatArray, cand_r: FloatArray, rows: BoolArray,
               level: float) -> tuple[float, int, bool]:
    """Paired t test of the held-out improvement over the runs of ``rows`` (module doc):
    (t, J, t >= the Student quantile at ``level`` with J - 1 degrees of freedom)."""
    from scipy.stats import t as student_t

    lab = runs_of(rows)
    j = int(lab.max()) + 1 if lab.size else 0
    if j < 2:
        return 0.0, j, False
    m = lab >= 0
    d = np.bincount(lab[m], weights=base_r[m] ** 2 - cand_r[m] ** 2, minlength=j)
    mean, sd = float(np.mean(d)), float(np.std(d, ddof=1))
    # sd = 0: every run changed by the same amount (exactly determined)
    t = mean / (sd / math.sqrt(j)) if sd > 0 else math.copysign(1e300, mean) * (mean != 0)
    return t, j, bool(t >= float(student_t.ppf(level, j - 1)))


def evaluate(res: AxisResidual, base: Mapping[str, Any], names: Sequence[str], *,
             nuisance: FloatArray | None, options: SelectOptions = SelectOptions(),
             fit_options: Mapping[str, Mapping[str, Any]] | None = None,
             model_se: Mapping[str, float] | None = None) -> list[Evidence]:
    """Evidence for each candidate in ``names`` (sorted: significant first, by gain).

    model_se : the given model's standard errors of the parameters candidates re-estimate
        (:func:`model_standard_errors`; mode fixed), for the z test of the module doc."""
    fit_options = fit_options or {}
    sig, e = res.sig, res.residual
    fold, block = folds_of(sig.t, options.folds, options.block_s)
    row_sets = {"moving": res.rows, "const": res.quasi_static_rows()}
    baselines: dict[str, FloatArray] = {}
    for kind, rows in row_sets.items():
        # baseline per fold: nuisance-only refit on the training folds
        base_r = np.zeros(sig.n)
        for k in range(options.folds):
            test = rows & (fold == k)
            train = rows & (fold != k)
            if int(train.sum()) > 0:
                base_r[test] = _sse_parts(e, np.zeros(sig.n), nuisance, train)[test]
        baselines[kind] = base_r
    out: list[Evidence] = []
    for name in names:
        cand = CANDIDATES[name]
        rows = row_sets[cand.rows]
        base_r = baselines[cand.rows]
        n = int(rows.sum())
        t0 = time.perf_counter()
        cand_r = np.empty(sig.n)
        notes: list[str] = []
        key = REESTIMATES.get(name)
        fold_vals: list[float] = []
        try:
            for k in range(options.folds):
                test = rows & (fold == k)
                train = rows & (fold != k)
                if not test.any() or int(train.sum()) < 50:
                    cand_r[test] = base_r[test]
                    continue
                p, _ = _fit(cand, res, train, nuisance, fit_options.get(name, {}))
                cand_r[test] = _sse_parts(e, _predict(cand, p, res), nuisance, train)[test]
                if key is not None:
                    fold_vals.append(float(cand.summary(p, sig.config, base)[key]))
            p_all, notes = _fit(cand, res, rows, nuisance, fit_options.get(name, {}))
        except ValueError as err:
            out.append(Evidence(res.axis, name, 0.0, 0.0, [], 0.0, 0.0, 0.0, False,
                                error=str(err), fit_s=time.perf_counter() - t0))
            continue
        sse_b = float(np.sum(base_r[rows] ** 2))
        sse_c = float(np.sum(cand_r[rows] ** 2))
        if not math.isfinite(sse_c):
            out.append(Evidence(res.axis, name, 0.0, 0.0, [], 0.0, 0.0, 0.0, False,
                                error="the held-out prediction overflows: the candidate is not "
                                "determined by the fit rows (extrapolated far outside them)",
                                fit_s=time.perf_counter() - t0))
            continue
        gain = 1.0 - sse_c / sse_b if sse_b > 0 else 0.0
        fgains = []
        for k in range(options.folds):
            m = rows & (fold == k)
            sb = float(np.sum(base_r[m] ** 2))
            fgains.append(1.0 - float(np.sum(cand_r[m] ** 2)) / sb if sb > 0 else 0.0)
        blocks = np.unique(block[rows])
        d = np.array([float(np.sum(base_r[rows & (block == b)] ** 2)
                            - np.sum(cand_r[rows & (block == b)] ** 2)) for b in blocks])
        sd = float(np.std(d, ddof=1)) if d.size > 1 else 0.0
        tstat = float(np.mean(d) / (sd / math.sqrt(d.size))) if sd > 0 else 0.0
        full_r = _sse_parts(e, _predict(cand, p_all, res), nuisance, rows)
        sse1 = float(np.sum(full_r[rows] ** 2))
        sse0 = float(np.sum(_sse_parts(e, np.zeros(sig.n), nuisance, rows)[rows] ** 2))
        dbic = n * math.log(max(sse1, 1e-300) / max(sse0, 1e-300)) + cand.n_params * math.log(n)
        sig_ok = (gain >= options.min_gain and min(fgains) >= -options.max_fold_loss
                  and sum(g >= options.fold_gain for g in fgains) >= options.min_folds)
        run_t, n_runs = None, 0
        if cand.rows == "const" and res.mode == "reference_force":
            run_t, n_runs, run_ok = run_t_test(base_r, cand_r, rows, options.run_level)
            sig_ok = sig_ok and run_ok
        summary = cand.summary(p_all, sig.config, base)
        z = None
        if key is not None:
            se = math.hypot(float((model_se or {}).get(name, 0.0)), jackknife_se(fold_vals))
            val = float(summary[key])
            # no jackknife (< 2 fold fits): untestable; se = 0: exactly determined
            z = 0.0 if math.isinf(se) else abs(val) / se if se > 0 else 1e300
            sig_ok = sig_ok and z >= options.min_param_z
        out.append(Evidence(
            res.axis, name, gain, tstat, fgains, dbic, math.sqrt(sse_b / max(n, 1)),
            math.sqrt(sse_c / max(n, 1)), sig_ok, p_all, summary, notes, None,
            time.perf_counter() - t0, z, run_t, n_runs))
    out.sort(key=lambda ev: (not ev.significant, -ev.gain))
    return out
