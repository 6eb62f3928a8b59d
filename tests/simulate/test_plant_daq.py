"""The optional measurement chain ``plant.daq``: seed 001's anti-alias Butterworth before sampling.

Independent truths: the pinned bit pattern of every output of the point-sampling simulator
(``data/daq_absent_golden.json``, SHA-256 per array, regenerated on top of commit 9d61eba after
the first-order hold of the process force in the kernel, on the inputs
of :func:`_golden_inputs`), ``scipy.signal.sosfreqz`` / ``sosfilt`` of the same design, and
the sampling theorem (a point-sampled sinusoid above Nyquist keeps its full amplitude at its
alias).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from scipy.signal import butter, sosfilt, sosfilt_zi, sosfreqz

from spindlewatch.machine import AxisConfig, MachineDescription
from spindlewatch.simulate.plant import (
    AxisPlant,
    PlantConfigError,
    PlantParams,
    PlantSetupError,
    load_plant,
    plant_from_dict,
    plant_to_dict,
    simulate_axes,
)
from spindlewatch.simulate.plant_params import Daq, Measurement
from spindlewatch.simulate.scenarios import run_scenario

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).with_name("data") / "daq_absent_golden.json"
M = MachineDescription(2500.0, {"x": AxisConfig(16.0, 1.0, "tool")})
FS_SIM = 20000.0  # with max_step_s 62.5 us: one step per input sample (n_sub = 1)


def _golden_inputs() -> tuple[MachineDescription, PlantParams, float,
                              dict[str, npt.NDArray[np.float64]],
                              dict[str, npt.NDArray[np.float64]]]:
    """Example machine and plant (cogging, ripple, pitch error, LuGre...), two reversals on x and
    y, a process force with a 120 Hz and a 3.1 kHz component (above Nyquist at 2.5 kHz)."""
    machine = MachineDescription.load(ROOT / "examples/dmc850v.toml")
    plant = load_plant(ROOT / "examples/dmc850v.plant.toml")
    fs_sim = 10000.0
    t = np.arange(int(0.3 * fs_sim)) / fs_sim
    xs = 2.0 * np.sin(2 * np.pi * 4.0 * t)
    fx = 800.0 * np.sin(2 * np.pi * 120.0 * t) + 300.0 * np.sin(2 * np.pi * 3100.0 * t)
    fy = 500.0 * np.cos(2 * np.pi * 80.0 * t)
    return machine, plant, fs_sim, {"x": xs, "y": 0.5 * xs}, {"x": fx, "y": fy, "z": 0.3 * fx}


def _digest(a: npt.NDArray[np.float64]) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype="<f8").tobytes()).hexdigest()


def test_absent_daq_is_bit_identical_to_point_sampling() -> None:
    """Without [daq] every output (measured, setpoint, reference force, all truth channels, and
    a scenario trace) has the pinned bits of the point-sampling simulator (the golden file)."""
    machine, plant, fs_sim, sp, f = _golden_inputs()
    assert plant.daq is None
    got: dict[str, npt.NDArray[np.float64]] = {}
    for a, o in simulate_axes(sp, f, fs_sim, machine, plant, fs_out=2500.0, seed=5).items():
        got.update({f"{a}/torque_nm": o.torque_nm, f"{a}/pos_mm": o.pos_mm,
                    f"{a}/pos_set_mm": o.pos_set_mm, f"{a}/process_force_n": o.process_force_n})
        got.update({f"{a}/truth/{k}": v for k, v in o.truth.items()})
    tr = run_scenario("dolen-benchmark", machine, plant, 3, fs_out=2500.0, duration_s=0.2)
    assert tr.ref_force_n is not None
    for a, ax in tr.axes.items():
        got.update({f"trace/{a}/torque_nm": ax.torque_nm, f"trace/{a}/pos_mm": ax.pos_mm,
                    f"trace/{a}/ref_force_n": tr.ref_force_n[a]})
    golden = json.loads(GOLDEN.read_text())["arrays"]
    assert set(golden) == set(got)
    differ = {k: (float(got[k][0]), g["first"]) for k, g in golden.items()
              if list(got[k].shape) != g["shape"] or _digest(got[k]) != g["sha256"]}
    assert not differ, f"outputs changed without [daq] (got, golden first sample): {differ}"


def _fit(y: npt.NDArray[np.float64], f0: float, fs: float, t0: float) -> complex:
    """Phasor c with y ~ Re(c exp(j 2 pi f0 t)) by least squares over t >= t0."""
    t = np.arange(y.size) / fs
    sel = t >= t0
    a = np.column_stack([np.cos(2 * np.pi * f0 * t[sel]), -np.sin(2 * np.pi * f0 * t[sel])])
    c, *_ = np.linalg.lstsq(a, y[sel], rcond=None)
    return complex(c[0], c[1])


@pytest.mark.parametrize("f0", [100.0, 1200.0])
def test_reference_force_passes_with_the_butterworth_response(f0: float) -> None:
    """A sinusoidal process force at f0 appears in the recorded reference force (2.5 kHz) with
    the design's H(f0) = sosfreqz(butter(6, 800, fs=f_step)) at the step rate 20 kHz (one step
    per input sample, so no hold in between). Tolerance 1e-9 (relative amplitude, rad): float
    rounding of the recursion; the start transient (slowest pole 1.3e3 1/s) has decayed by e^-65
    at t0 = 50 ms."""
    t = np.arange(int(0.4 * FS_SIM)) / FS_SIM
    amp = 500.0
    force = amp * np.cos(2 * np.pi * f0 * t)
    plant = PlantParams({"x": AxisPlant()}, daq=Daq(800.0, 6))
    o = simulate_axes({"x": np.zeros_like(t)}, {"x": force}, FS_SIM, M, plant, fs_out=2500.0,
                      seed=0)["x"]
    assert o.clocks["step_s"] == pytest.approx(1.0 / FS_SIM, rel=1e-12)
    h = sosfreqz(butter(6, 800.0, fs=FS_SIM, output="sos"), worN=[f0], fs=FS_SIM)[1][0]
    c = _fit(o.process_force_n, f0, 2500.0, 0.05) / amp
    assert abs(c) == pytest.approx(abs(h), rel=1e-9, abs=1e-12)
    assert np.angle(c) == pytest.approx(np.angle(h), abs=1e-9)
    # the design against the analog Butterworth |H| = 1 / sqrt(1 + (f / f_c)^12); 5 %: the
    # bilinear transform (prewarped at f_c) compresses frequencies, 8.4 % vs 8.75 % at 1.5 f_c
    assert abs(h) == pytest.approx(1.0 / np.sqrt(1.0 + (f0 / 800.0) ** 12), rel=0.05)


def test_component_above_nyquist_is_attenuated_in_the_records() -> None:
    """A 3.1 kHz force component aliases to 600 Hz in the 2.5 kHz records: point sampling keeps
    its full amplitude there (1.0 to 1e-9: rounding of the fit), the DAQ |H(3.1 kHz)| = 2.2e-4
    of it (1e-6 relative: the fit's rounding on a 2e-4 line)."""
    t = np.arange(int(0.4 * FS_SIM)) / FS_SIM
    force = 300.0 * np.sin(2 * np.pi * 3100.0 * t)
    base = PlantParams({"x": AxisPlant()})
    point = simulate_axes({"x": np.zeros_like(t)}, {"x": force}, FS_SIM, M, base,
                          fs_out=2500.0, seed=0)["x"]
    daq = simulate_axes({"x": np.zeros_like(t)}, {"x": force}, FS_SIM, M,
                        dataclasses.replace(base, daq=Daq(800.0, 6)), fs_out=2500.0,
                        seed=0)["x"]
    h = sosfreqz(butter(6, 800.0, fs=FS_SIM, output="sos"), worN=[3100.0], fs=FS_SIM)[1][0]
    # sin(2 pi 3100 n / 2500) = sin(2 pi 600 n / 2500): the alias at 600 Hz, same phase
    a_point = abs(_fit(point.process_force_n, 600.0, 2500.0, 0.05)) / 300.0
    a_daq = abs(_fit(daq.process_force_n, 600.0, 2500.0, 0.05)) / 300.0
    assert a_point == pytest.approx(1.0, abs=1e-9)
    assert a_daq == pytest.approx(abs(h), rel=1e-6)
    assert abs(h) < 3e-4


def test_every_channel_is_the_scipy_filter_of_the_point_samples() -> None:
    """Recorded at every step (fs_out = fs_sim = 5 kHz, n_sub = 1), each DAQ channel (measured
    torque and position with measurement off, reference force, every truth channel) equals
    scipy.signal.sosfilt of the point-sampled run started at steady state (zi x[0]): the kernel
    filters every recorded channel and nothing else changes. Tolerance 1e-9 of the channel's
    peak: rounding (the same recursion, other summation order at most)."""
    fs = 5000.0
    t = np.arange(int(0.3 * fs)) / fs
    xs = 1.5 * np.sin(2 * np.pi * 5.0 * t)  # reversals: friction switching
    force = 400.0 * np.sin(2 * np.pi * 170.0 * t) + 150.0 * np.sin(2 * np.pi * 1900.0 * t)
    ap = AxisPlant(measurement=Measurement(enabled=False))
    base = PlantParams({"x": ap}, max_step_s=200e-6)
    point = simulate_axes({"x": xs}, {"x": force}, fs, M, base, fs_out=fs, seed=0)["x"]
    daq = simulate_axes({"x": xs}, {"x": force}, fs, M,
                        dataclasses.replace(base, daq=Daq(800.0, 6)), fs_out=fs, seed=0)["x"]
    assert daq.clocks["step_s"] == pytest.approx(1.0 / fs, rel=1e-12)
    sos = butter(6, 800.0, fs=fs, output="sos")
    zi = sosfilt_zi(sos)

    def filt(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.asarray(sosfilt(sos, x, zi=zi * x[0])[0], np.float64)

    pairs: dict[str, tuple[Any, Any]] = {
        "torque_nm": (daq.torque_nm, filt(point.torque_nm)),
        "pos_mm": (daq.pos_mm, filt(point.pos_mm)),
        "process_force_n": (daq.process_force_n, filt(point.process_force_n)),
    }
    pairs.update({f"truth.{k}": (daq.truth[k], filt(v)) for k, v in point.truth.items()})
    for name, (got, want) in pairs.items():
        scale = max(float(np.max(np.abs(want))), 1e-30)
        assert np.max(np.abs(got - want)) <= 1e-9 * scale, name
    # the setpoint through the same chain by default; the control's digital value with
    # setpoint = False
    sp = daq.pos_set_mm
    assert np.max(np.abs(sp - filt(point.pos_set_mm))) <= 1e-9 * np.max(np.abs(sp))
    assert np.max(np.abs(sp - point.pos_set_mm)) > 1e-3  # 0.77 ms x up to 47 mm/s: ~36 um
    raw_sp = simulate_axes({"x": xs}, {"x": force}, fs, M,
                           dataclasses.replace(base, daq=Daq(800.0, 6, setpoint=False)),
                           fs_out=fs, seed=0)["x"]
    assert np.array_equal(raw_sp.pos_set_mm, point.pos_set_mm)
    assert np.array_equal(raw_sp.torque_nm, daq.torque_nm)
    # and the filter did act: the 1.9 kHz force line is gone from the reference force
    assert np.std(np.diff(daq.process_force_n)) < 0.5 * np.std(np.diff(point.process_force_n))


def test_noise_and_quantisation_come_after_the_filter() -> None:
    """Order documented in docs/simulate_plant.md: filter, sample, + noise, quantise. So the
    recorded torque minus the DAQ truth torque is white (lag-1 autocorrelation ~ 0, not the
    ~0.9 of noise through an 800 Hz filter sampled at 2.5 kHz) with the configured std 0.02 N*m
    (4000 samples: std within 5 %, autocorrelation |r1| < 4/sqrt(n) = 0.063)."""
    fs = 10000.0
    t = np.arange(int(1.6 * fs)) / fs
    plant = PlantParams({"x": AxisPlant()}, daq=Daq(800.0, 6))
    o = simulate_axes({"x": 2.0 * t}, {"x": 300.0 * np.sin(2 * np.pi * 60.0 * t)}, fs, M, plant,
                      fs_out=2500.0, seed=3)["x"]
    e = o.torque_nm - o.truth["torque_nm"]
    assert np.std(e) == pytest.approx(0.02, rel=0.05)
    r1 = float(np.corrcoef(e[:-1], e[1:])[0, 1])
    assert abs(r1) < 4.0 / np.sqrt(e.size)
    # positions quantised after the filter: on the 0.1 um grid
    assert np.max(np.abs(o.pos_mm / 1e-4 - np.rint(o.pos_mm / 1e-4))) < 1e-6


def test_daq_toml_round_trip_and_errors(tmp_path: Path) -> None:
    """[daq] is read from TOML, written back by plant_to_dict only when set, and bad values are
    refused with their key path; a cut-off above the step rate's Nyquist is refused at setup."""
    p = tmp_path / "m.plant.toml"
    p.write_text('name = "m"\n[axes.x.mechanics]\nload_mass_kg = 300.0\n'
                 '[daq]\nantialias_hz = 800.0\norder = 6\n', encoding="utf-8")
    plant = load_plant(p)
    assert plant.daq == Daq(800.0, 6, setpoint=True)
    assert plant_from_dict({"axes": {"x": {}}, "daq": {"setpoint": False}}).daq == Daq(
        800.0, 6, setpoint=False)
    assert plant_from_dict(plant_to_dict(plant)) == plant
    no_daq = dataclasses.replace(plant, daq=None)
    assert "daq" not in plant_to_dict(no_daq)
    assert plant_from_dict(plant_to_dict(no_daq)).daq is None
    with pytest.raises(PlantConfigError) as ei:
        plant_from_dict({"axes": {"x": {}}, "daq": {"antialias_hz": 0.0, "order": 6.5,
                                                    "cutoff": 1}})
    msg = str(ei.value)
    assert "daq.antialias_hz: must be a number in 1..100000" in msg
    assert "daq.order: must be a whole number" in msg
    assert "daq.cutoff: unknown key" in msg
    far = PlantParams({"x": AxisPlant()}, daq=Daq(12000.0, 6))
    with pytest.raises(PlantSetupError, match=r"daq.antialias_hz = 12000 Hz: must be below half"):
        simulate_axes({"x": np.zeros(800)}, {}, FS_SIM, M, far, fs_out=2500.0, seed=0)
