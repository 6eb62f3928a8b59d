"""Calibration of the transfer stage on a known force (drive/calibrate.py).

Closed forms: synthetic ``Lines`` whose reference force is the module doc's two-mass (or rigid)
model with chosen parameters, the chain force what a RIGID air-cut transfer stage would output
(so ``net_torque_lines`` must give back the net torque U exactly); ``harmonic_lines`` on a
synthetic time series with known lines; the error paths; and one simulator run (stiff plant)
where a calibrated model must beat the air-cut model on an unseen cut.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spindlewatch.drive.calibrate import (
    MIN_LINE_SHARE,
    MIN_LINES,
    CalibrationError,
    Lines,
    calibrate,
    fit_transfer_lines,
    g_analog,
    harmonic_lines,
    net_torque_lines,
)
from spindlewatch.drive.effects.transfer import ALIGNED_BAND, TransferParams
from spindlewatch.drive.model import AxisModel, DriveModel
from spindlewatch.drive.periodic import fir_response
from spindlewatch.machine import AxisConfig, MachineDescription
from spindlewatch.traces.trace import AxisTrace, Trace

FS = 2500.0
SK = -353.4  # s k_F [N per N*m]
FZ, ZETA, J_M, J_L = 850.0, 0.04, 1.7e-3, 1.7e-3
J0 = 3.2e-3  # the air-cut (rigid) stage's inertia [N*m per mm/s^2]
TP_RIGID = TransferParams((J0,), 312.5, 0.0, 2)


def _freqs() -> np.ndarray:
    """Orders 1 and 4 of 10 ... 100 Hz fundamentals, all <= ALIGNED_BAND fs (420 Hz)."""
    f0 = np.array([10.0, 20.0, 35.0, 50.0, 65.0, 80.0, 100.0])
    f = np.concatenate([f0, 4.0 * f0])
    assert f.max() <= ALIGNED_BAND * FS
    return f


def _phasors(n: int, rng: np.random.Generator, lo: float, hi: float) -> np.ndarray:
    return np.asarray(rng.uniform(lo, hi, n) * np.exp(2j * math.pi * rng.uniform(0, 1, n)),
                      np.complex128)


def _lines(ref_fn: str, seed: int = 0, noise: float = 0.0) -> tuple[Lines, np.ndarray]:
    """(lines, U): random E [mm] and U [N]; the chain force F_c = U - s k_F j0 H(w) E of the
    rigid time-aligned stage TP_RIGID; the reference per ``ref_fn`` ("two-mass": the module
    doc's F with G_a(f_z, zeta), J_M, J_L; "rigid": U + 1.03 j0 s k_F w^2 E), plus complex
    Gaussian noise of ``noise`` |F| per line."""
    rng = np.random.default_rng(seed)
    f = _freqs()
    n = f.size
    e = _phasors(n, rng, 1e-3, 1e-2)
    u = _phasors(n, rng, 500.0, 1500.0)
    w2 = (2.0 * math.pi * f) ** 2
    h = fir_response(f, FS, 2)
    chain = u - SK * J0 * h * e
    if ref_fn == "two-mass":
        g = g_analog(f, FZ, ZETA)
        ref = g * u + J_M * SK * w2 * g * e + J_L * SK * w2 * e
    else:
        ref = u + 1.03 * J0 * SK * w2 * e
    ref = ref + noise * np.abs(ref) * (rng.standard_normal(n) + 1j * rng.standard_normal(n)) \
        / math.sqrt(2.0)
    return Lines(f, chain, e, np.asarray(ref, np.complex128), np.full(n, 1e-3)), u


def test_net_torque_undoes_the_rigid_air_cut_stage() -> None:
    """U = F_c / G_d + s k_F (S_d / G_d) H E with G_d = 1, S_d = j0 (rigid aligned stage) gives
    back the U the chain force was built from; 1e-9 relative (rounding only, |s k_F j0 H E| is
    at most ~60x |U| at 400 Hz, 1e-14 per operation)."""
    lines, u = _lines("two-mass")
    got = net_torque_lines(lines, TP_RIGID, FS, SK)
    assert np.max(np.abs(got - u) / np.abs(u)) < 1e-9


def test_two_mass_closed_form_is_recovered() -> None:
    """Noise-free lines of the two-mass model (f_z 850 Hz, zeta 0.04, J_M = J_L = 1.7e-3):
    two-mass chosen; f_z within 1 %, J_M + J_L within 0.5 %, split within 2 %, zeta within
    10 % (the data are exact: these are bounds on the optimiser's convergence; zeta is the
    weakest, its effect on G_a below 420 Hz is a ~1 % phase at most), misfit < 1e-3, and the
    stage's tau_s is the spring's own 2 zeta / w_z."""
    lines, _ = _lines("two-mass")
    cal = fit_transfer_lines(lines, TP_RIGID, FS, SK)
    p = cal.params
    assert cal.two_mass and p.two_mass
    assert p.antiresonance_hz == pytest.approx(FZ, rel=0.01)
    assert p.taps_nm_per_mm_s2[0] == pytest.approx(J_M + J_L, rel=0.005)
    assert p.motor_share == pytest.approx(J_M / (J_M + J_L), rel=0.02)
    assert p.zeta_calibrated == pytest.approx(ZETA, rel=0.10)
    assert cal.misfit_two_mass < 1e-3
    assert cal.misfit_two_mass < cal.misfit_rigid
    assert p.tau_s == pytest.approx(2.0 * p.zeta_calibrated / (2.0 * math.pi * p.antiresonance_hz),
                                    rel=1e-12)
    assert cal.n_lines == lines.freqs_hz.size
    assert cal.band_hz == (10.0, 400.0)


def test_rigid_closed_form_is_recovered() -> None:
    """Reference F = U + J s k_F w^2 E with J = 1.03 j0: rigid kept, J to 1e-6 relative and
    misfit_rigid < 1e-9 (linear least squares on exact data: rounding only)."""
    lines, _ = _lines("rigid", seed=1)
    cal = fit_transfer_lines(lines, TP_RIGID, FS, SK)
    assert not cal.two_mass
    assert not cal.params.two_mass
    assert cal.params.taps_nm_per_mm_s2[0] == pytest.approx(1.03 * J0, rel=1e-6)
    assert cal.misfit_rigid < 1e-9


def test_two_mass_with_noise() -> None:
    """The two-mass lines plus complex Gaussian noise of 1 % of |F| per line: still two-mass,
    f_z within 5 % (the 14 lines' noise moves the grid-and-refine optimum; 5x the noise-free
    bound)."""
    lines, _ = _lines("two-mass", seed=2, noise=0.01)
    cal = fit_transfer_lines(lines, TP_RIGID, FS, SK)
    assert cal.two_mass
    assert cal.params.antiresonance_hz == pytest.approx(FZ, rel=0.05)


def test_harmonic_lines_on_a_synthetic_series() -> None:
    """1 s standstill (spindle 0, reference 0), then 3 s at 2400 1/min (f0 40 Hz, 62.5 samples
    per revolution), constant feed (a_set = 0); reference 300 cos(2 pi 40 t) + 800 cos(2 pi 160 t
    + 0.3) + a 10 N line at 80 Hz below MIN_LINE_SHARE of the RMS. Lines only at 40 and 160 Hz,
    amplitude and phase to 1e-9 (windows of 10 revolutions = 625 samples: bins exact; they
    start EDGE_S = 0.1 s = 4 revolutions into the run and step by whole revolutions, so the
    phase at each window start is the written one), chain and error phasors as written (the
    error's mean removed), weight 1 / RMS of the window's reference, 11 windows
    ((3 s - 2 x 0.1 s) / 0.25 s) x 2 lines: the standstill adds none."""
    n0, n1 = 2500, 7500
    t = np.arange(n0 + n1) / FS
    run = t >= 1.0
    tr = t - 1.0
    ref = np.where(run, 300.0 * np.cos(2 * math.pi * 40.0 * tr)
                   + 800.0 * np.cos(2 * math.pi * 160.0 * tr + 0.3)
                   + 10.0 * np.cos(2 * math.pi * 80.0 * tr), 0.0)
    rms = math.sqrt((300.0 ** 2 + 800.0 ** 2 + 10.0 ** 2) / 2.0)
    assert 10.0 < MIN_LINE_SHARE * rms < 300.0
    force = np.where(run, 150.0 * np.sin(2 * math.pi * 40.0 * tr)
                     + 400.0 * np.cos(2 * math.pi * 160.0 * tr), 0.0)
    error = 0.5 + np.where(run, 0.002 * np.cos(2 * math.pi * 160.0 * tr - 1.0), 0.0)
    rpm = np.where(run, 2400.0, 0.0)
    lines = harmonic_lines(force, error, ref, rpm, np.where(run, 5.0, 0.0), np.zeros(t.size),
                           FS)
    assert lines.freqs_hz.size == 22
    assert set(lines.freqs_hz.tolist()) == {40.0, 160.0}
    at40 = lines.freqs_hz == 40.0
    at160 = lines.freqs_hz == 160.0
    np.testing.assert_allclose(lines.ref[at40], 300.0, rtol=0, atol=1e-9 * 800.0)
    np.testing.assert_allclose(lines.ref[at160], 800.0 * np.exp(0.3j), rtol=0, atol=1e-9 * 800.0)
    np.testing.assert_allclose(lines.chain[at40], -150.0j, rtol=0, atol=1e-9 * 800.0)
    np.testing.assert_allclose(lines.chain[at160], 400.0, rtol=0, atol=1e-9 * 800.0)
    np.testing.assert_allclose(lines.error[at160], 0.002 * np.exp(-1j), rtol=0, atol=1e-12)
    np.testing.assert_allclose(lines.error[at40], 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lines.weight, 1.0 / rms, rtol=1e-9)
    # the standstill alone: no lines at all
    alone = harmonic_lines(force[:n0], error[:n0], ref[:n0], rpm[:n0], np.zeros(n0),
                           np.zeros(n0), FS)
    assert alone.freqs_hz.size == 0
    # the spindle turns and the force acts but the axis stands (v_set 0: pre-sliding, the drive
    # is blind there): no lines either
    still = harmonic_lines(force, error, ref, rpm, np.zeros(t.size), np.zeros(t.size), FS)
    assert still.freqs_hz.size == 0


def test_too_few_lines_says_what_the_trace_needs() -> None:
    """MIN_LINES - 1 lines: CalibrationError naming the count needed and what the calibration
    cut must contain."""
    lines, _ = _lines("two-mass")
    k = MIN_LINES - 1
    few = Lines(lines.freqs_hz[:k], lines.chain[:k], lines.error[:k], lines.ref[:k],
                lines.weight[:k])
    with pytest.raises(CalibrationError) as ei:
        fit_transfer_lines(few, TP_RIGID, FS, SK)
    msg = str(ei.value)
    assert f"need {MIN_LINES}" in msg
    assert "constant spindle speed" in msg and "reference force" in msg


def _tiny(fs: float, ref: dict[str, np.ndarray] | None) -> Trace:
    n = 500
    x = np.linspace(0.0, 1.0, n)
    return Trace(time_s=np.arange(n) / fs, axes={"x": AxisTrace(np.zeros(n), x, x)},
                 spindle_rpm=np.full(n, 2400.0), ref_force_n=ref)


def _tiny_model_machine() -> tuple[DriveModel, MachineDescription]:
    model = DriveModel(axes={"x": AxisModel({"transfer": TP_RIGID})}, fs_hz=FS,
                       trace_sha256="0" * 64)
    machine = MachineDescription(sample_rate_hz=FS, name="synthetic", axes={
        "x": AxisConfig(screw_lead_mm=10.0, gear_ratio=1.5, moves="workpiece",
                        vertical=False)})
    return model, machine


def test_calibrate_without_reference_force_names_the_columns() -> None:
    """A trace without reference force (none, or all zeros): CalibrationError naming
    fx_ref_n."""
    model, machine = _tiny_model_machine()
    for ref in (None, {"x": np.zeros(500)}):
        with pytest.raises(CalibrationError, match="fx_ref_n"):
            calibrate(model, [_tiny(FS, ref)], machine)


def test_calibrate_refuses_another_sample_rate() -> None:
    """A 1 kHz trace against the 2.5 kHz model: CalibrationError naming both rates."""
    model, machine = _tiny_model_machine()
    with pytest.raises(CalibrationError, match=r"1000 Hz.*2500"):
        calibrate(model, [_tiny(1000.0, {"x": np.ones(500)})], machine)


@pytest.mark.slow
def test_calibration_on_the_simulator_beats_the_air_cut_model() -> None:
    """Stiff plant (bench_dolen.stiff_plant: transmission 100x stiffer), X axis at 2.5 kHz:
    identify on the identification air cut (seed 202), calibrate on a reduced Dolen benchmark
    cut (1200 / 3600 / 6000 1/min, 3 kN, seed 101), evaluate A = RMS(F^ - F) / RMS(F) per block
    on another seed (11) with the periodic stage (4 teeth).

    Measured (this file's setup): air-cut model 1.79 / 4.95 / 1.93 % (mean 2.89 %), calibrated
    0.89 / 0.85 / 0.52 % (mean 0.75 %, ratio 0.26); the calibration chose two-mass (f_z 838 Hz,
    split 0.42, 42 lines 20-400 Hz, misfit 10.2 % -> rigid 2.8 % / two-mass 1.3 %). Bounds: each
    block lower than before, the mean below 0.5x before and below 1.5 % (2x headroom on the
    measured figures). Y and Z carry no reference force: not calibrated, their models
    untouched. The calibrated model survives to_json / from_dict with bit-identical estimates.
    19-33 s in pytest on the shared 2-core machine (identification 11 s, simulation 10 s):
    marked slow."""
    import json

    from benchmarks.bench_dolen import MACHINE, PLANT, block_errors, machine_at, stiff_plant

    from spindlewatch.drive.estimate import estimate
    from spindlewatch.drive.identify import identify
    from spindlewatch.drive.periodic import PeriodicOptions
    from spindlewatch.simulate.plant import load_plant
    from spindlewatch.simulate.scenarios import run_scenario

    machine = machine_at(MACHINE, FS)
    plant = stiff_plant(load_plant(PLANT))
    opts = {"rpms": [1200.0, 3600.0, 6000.0], "levels_n": [3000.0]}
    ident = run_scenario("identification", machine, plant, 202, fs_out=FS)
    model = identify(ident, machine).model
    cal_trace = run_scenario("dolen-benchmark", machine, plant, 101, fs_out=FS, **opts)
    ev = run_scenario("dolen-benchmark", machine, plant, 11, fs_out=FS, **opts)
    res = calibrate(model, [cal_trace], machine)
    assert set(res.axes) == {"x"}
    for a in ("y", "z"):
        assert a not in res.axes
        if a in model.axes:
            assert res.model.axes[a] is model.axes[a]
    assert res.model.axes["x"].effects["transfer"] == res.axes["x"].params
    assert res.model.axes["x"].effects["transfer"] != model.axes["x"].effects["transfer"]
    assert any("calibrated on" in n for n in res.model.axes["x"].notes)

    z = PeriodicOptions(teeth=4)

    def errs(m: DriveModel) -> tuple[np.ndarray, np.ndarray]:
        est = estimate(ev, machine, m, periodic=z).force_n["x"]
        return est, np.array([r["err"] for r in block_errors(ev, est, "x")])

    _, before = errs(model)
    est_after, after = errs(res.model)
    assert before.size == after.size == 3
    assert np.all(after < before), (before, after)
    assert after.mean() < 0.5 * before.mean(), (before, after)
    assert after.mean() < 0.015, after

    back = DriveModel.from_dict(json.loads(res.model.to_json()))
    assert back.axes["x"].effects["transfer"] == res.model.axes["x"].effects["transfer"]
    est_back, _ = errs(back)
    assert np.array_equal(est_back, est_after)


def test_net_torque_undoes_a_causal_air_cut_stage() -> None:
    """Causal stage (taps on the backward second difference behind the 50 Hz Butterworth, the
    mode identified from 250 Hz traces): the chain's inertia torque on a sampled cosine
    following error, run through ``TransferParams.predict`` in the time domain, is what
    ``net_torque_lines`` adds back per line, to 1e-6 of its amplitude (steady state: the
    Butterworth's transient has decayed after 1 s)."""
    from spindlewatch.drive.calibrate import Lines, net_torque_lines
    from spindlewatch.drive.effects.transfer import TransferParams
    from spindlewatch.drive.signals import AxisSignals
    from spindlewatch.machine import AxisConfig

    fs, f, sk, j0 = 250.0, 20.0, -353.4, 3.2e-3
    tp = TransferParams((j0, -0.4 * j0, 0.1 * j0, 0.0), 50.0, 0.3, 0)
    n = 2000
    t = np.arange(n) / fs
    e = 1e-2 * np.cos(2 * np.pi * f * t + 0.7)
    cfg = AxisConfig(screw_lead_mm=10.0, gear_ratio=1.5, moves="workpiece", vertical=False)
    sig = AxisSignals.from_arrays(t, e, np.zeros(n), np.zeros(n), cfg, fs=fs)
    tau = tp.predict(sig)  # the chain's inertia torque [N*m] (no set-point inertia here)
    lines = Lines(np.array([f]), np.array([0.0 + 0.0j]), np.array([1e-2 * np.exp(0.7j)]),
                  np.array([0.0 + 0.0j]), np.array([1.0]))
    u = net_torque_lines(lines, tp, fs, sk)[0]
    want = sk * tau  # undoing the stage adds back s k_F times its torque
    tail = slice(1000, None)
    got = np.real(u * np.exp(2j * np.pi * f * t))
    assert np.max(np.abs(got[tail] - want[tail])) < 1e-6 * np.max(np.abs(want))


def test_negligible_windows_are_dropped() -> None:
    """Two runs at 2400 1/min: the reference 800 N at 160 Hz, then the same line at 1e-3 N (a
    fade's tail, dynamometer noise). The second run's windows (RMS below MIN_WINDOW_SHARE of
    the largest) give no lines: with their 1 / RMS weight they would outweigh the real ones
    by 8e5."""
    from spindlewatch.drive.calibrate import MIN_WINDOW_SHARE

    n = 7500
    t = np.arange(2 * n) / FS
    amp = np.where(t < n / FS, 800.0, 1e-3)
    ref = amp * np.cos(2 * math.pi * 160.0 * t)
    assert MIN_WINDOW_SHARE * 800.0 > 1e-3
    rpm = np.where(t < n / FS, 2400.0, 2412.0)  # two runs of constant speed
    lines = harmonic_lines(ref, np.zeros(t.size), ref, rpm, np.full(t.size, 5.0),
                           np.zeros(t.size), FS)
    assert lines.freqs_hz.size > 0
    np.testing.assert_allclose(np.abs(lines.ref), 800.0, rtol=1e-6)


def test_a_reference_that_does_not_fit_is_refused() -> None:
    """The reference of the rigid closed form with its sign flipped (a dynamometer axis the
    other way round): no fit beats the air-cut stage, CalibrationError says so and what to
    check."""
    lines, _ = _lines("rigid")
    flipped = Lines(lines.freqs_hz, lines.chain, lines.error, -lines.ref, lines.weight)
    with pytest.raises(CalibrationError) as ei:
        fit_transfer_lines(flipped, TP_RIGID, FS, SK)
    assert "sign" in str(ei.value) and "air-cut stage" in str(ei.value)


def test_fit_model_is_the_periodic_stages_inverse() -> None:
    """The G_a the fit uses is exactly what the calibrated TransferParams give the periodic
    stage (``inverse_g_response(analog=True)`` with tau = 2 zeta / w_z, zeta_calibrated =
    zeta), to rounding: a fit to one and a use of the other would bias every line."""
    f = _freqs()
    tp = TransferParams((J_M + J_L,), 312.5, 0.0, 2, antiresonance_hz=FZ,
                        motor_share=J_M / (J_M + J_L), zeta_z=0.1,
                        tau_s=2.0 * ZETA / (2.0 * math.pi * FZ), zeta_calibrated=ZETA)
    np.testing.assert_allclose(g_analog(f, FZ, ZETA), tp.inverse_g_response(f, FS, analog=True),
                               rtol=1e-13)
