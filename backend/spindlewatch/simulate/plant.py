"""The feed-axis plant simulator (public API): setpoints and process forces in, a trace's axes out.

``simulate_axes`` integrates each axis with the numba kernel
(:mod:`spindlewatch.simulate.plant_kernel`; model equations there and in docs/simulate_plant.md)
at a fixed step h = 1/(fs_sim n_sub) <= ``plant.max_step_s`` (62.5 us, 16 kHz by default),
then samples the records at ``fs_out`` and adds measurement noise and quantisation. With
``plant.daq`` set, every recorded channel first passes the measurement chain's anti-alias
Butterworth inside the kernel at the step rate (seed 001, Appendix; docs/simulate_plant.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from spindlewatch.machine import AxisConfig, MachineDescription
from spindlewatch.simulate import plant_kernel as kn
from spindlewatch.simulate.plant_config import (
    PlantConfigError,
    load_plant,
    plant_from_dict,
    plant_to_dict,
)
from spindlewatch.simulate.plant_pack import (
    Clocks,
    PlantSetupError,
    clocks,
    daq_sections,
    gravity_force_n,
    motor_inertia_total,
    pack,
    screw_radius_m,
)
from spindlewatch.simulate.plant_params import (
    EFFECTS,
    AxisPlant,
    PlantParams,
    switch_effect,
)

__all__ = [
    "EFFECTS",
    "AxisOutput",
    "AxisPlant",
    "PlantConfigError",
    "PlantParams",
    "PlantSetupError",
    "load_plant",
    "plant_from_dict",
    "plant_to_dict",
    "simulate_axes",
    "simulate_open_loop",
    "switch_effect",
    "two_mass_frequency_hz",
]

FloatArray = npt.NDArray[np.float64]

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class AxisOutput:
    """One simulated axis at fs_out.

    torque_nm : recorded motor torque (actual or setpoint per measurement.torque_signal; smoothing,
        noise, quantisation) [N*m]
    pos_mm : recorded actual load-side position (quantised) [mm]
    pos_set_mm : interpolator setpoint [mm] (through ``plant.daq`` when set with its
        ``setpoint`` flag)
    process_force_n : true process force ON THE TOOL along this axis [N] (the reference
        dynamometer: through ``plant.daq`` when set)
    truth : noise-free internal signals [units in the key] (every one through ``plant.daq``
        when set, so that they line up with the measured ones; gravity is a constant):
        torque_nm (actual torque, no noise), torque_setpoint_nm, process_nm (F_drive r/eta),
        friction_load_n, friction_load_nm (F_f r/eta), friction_motor_nm, gravity_n, gravity_nm,
        cogging_nm, screw_ripple_nm, spring_force_n, pos_motor_mm (r theta), motor_speed_rad_s,
        load_vel_mm_s, speed_integrator_nm, speed_ref_rad_s, bristle_um, pitch_error_um,
        encoder_error_urad
    clocks : effective fixed step and controller periods [s]: step_s, speed_period_s,
        position_period_s (controller periods are rounded to whole steps)
    """

    torque_nm: FloatArray
    pos_mm: FloatArray
    pos_set_mm: FloatArray
    process_force_n: FloatArray
    truth: Mapping[str, FloatArray] = field(default_factory=dict)
    clocks: Mapping[str, float] = field(default_factory=dict)


def two_mass_frequency_hz(ap: AxisPlant, cfg: AxisConfig) -> float:
    """Undamped two-mass frequency f0 = sqrt(k (1/m + r^2 / (eta J))) / (2 pi) [Hz].

    From q = r theta - x with J theta'' = -(r/eta) k q and m x'' = k q (kernel equations, free,
    no friction): q'' = -k (r^2/(eta J) + 1/m) q.
    """
    r = screw_radius_m(cfg)
    J = motor_inertia_total(ap, cfg)
    k = ap.mechanics.stiffness_n_per_um * 1e6
    return math.sqrt(k * (1.0 / ap.mechanics.load_mass_kg + r * r / (cfg.efficiency * J))) / (
        2.0 * math.pi)


def _record_steps(n_in: int, ck: Clocks, fs_sim: float, fs_out: float) -> tuple[
        npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Input index nearest to each output instant t = n / fs_out, and its kernel step (records
    fall on input samples, so state and setpoint are taken at the same instant)."""
    duration = n_in / fs_sim
    n_out = math.floor(duration * fs_out + 1e-9)
    idx_in = np.minimum(np.rint(np.arange(n_out) * (fs_sim / fs_out)).astype(np.int64), n_in - 1)
    return idx_in * ck.n_sub, idx_in


def _perp_force(a: str, process_force_n: Mapping[str, FloatArray], n: int) -> FloatArray:
    sq = np.zeros(n)
    for b, f in process_force_n.items():
        if b != a:
            sq += np.asarray(f, dtype=np.float64) ** 2
    return np.sqrt(sq)


def _as_input(name: str, arr: npt.ArrayLike, n: int | None) -> FloatArray:
    out = np.ascontiguousarray(arr, dtype=np.float64)
    if out.ndim != 1:
        raise ValueError(f"{name}: must be a 1-D array, got shape {out.shape}")
    if n is not None and out.shape[0] != n:
        raise ValueError(f"{name}: length {out.shape[0]} differs from the setpoint's {n}; "
                         "sample every input at fs_sim on the same time grid")
    if out.shape[0] == 0:
        # the kernel reads sample 0 for the initial equilibrium (numba does not bounds-check)
        raise ValueError(f"{name}: empty; give at least one sample at fs_sim")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name}: contains NaN or inf")
    return out


def simulate_axes(
    setpoint_mm: Mapping[str, npt.ArrayLike],
    process_force_n: Mapping[str, npt.ArrayLike],
    fs_sim: float,
    machine: MachineDescription,
    plant: PlantParams,
    *,
    fs_out: float,
    seed: int,
) -> dict[str, AxisOutput]:
    """Simulate the closed-loop feed axes and record them as a control would.

    setpoint_mm : per axis the interpolator's position setpoint at fs_sim [mm]
    process_force_n : per axis the process force ON THE TOOL at fs_sim [N] (missing axis: 0);
        the drive force is machine.axes[a].tool_force_sign * F
    fs_sim : input sample rate, >= 4000 [Hz]; fs_out : record rate, 100..5000 [Hz]
    seed : seeds the measurement noise (numpy Generator per axis); everything else is
        deterministic
    Returns per axis an :class:`AxisOutput` with n_out = floor(n_in fs_out / fs_sim) samples at
    t = n / fs_out. With ``plant.daq`` (seed 001's DAQ): every recorded channel (measured torque
    and position, reference force, truth; the setpoint unless ``daq.setpoint`` is False) is the
    causal Butterworth's output at the step rate,
    sampled at t = n / fs_out; noise and quantisation are added after it (the DAQ quantises its
    filtered input).
    """
    if not fs_sim >= 4000.0:
        raise ValueError(f"fs_sim = {fs_sim} Hz: the plant needs inputs at >= 4000 Hz")
    if not 100.0 <= fs_out <= 5000.0 or fs_out > fs_sim:
        raise ValueError(f"fs_out = {fs_out} Hz: must be in 100..5000 Hz and <= fs_sim")
    out: dict[str, AxisOutput] = {}
    for a, sp in setpoint_mm.items():
        if a not in machine.axes:
            raise ValueError(f"setpoint axis {a!r}: not in the machine description "
                             f"(axes {', '.join(machine.axes)})")
        if a not in plant.axes:
            raise ValueError(f"setpoint axis {a!r}: no [axes.{a}] in the plant parameters "
                             f"{plant.name!r}")
        xs = _as_input(f"setpoint_mm[{a!r}]", sp, None)
        n = xs.shape[0]
        f_tool = (_as_input(f"process_force_n[{a!r}]", process_force_n[a], n)
                  if a in process_force_n else np.zeros(n))
        fperp = _perp_force(a, {b: _as_input(f"process_force_n[{b!r}]", f, n)
                                for b, f in process_force_n.items()}, n)
        cfg = machine.axes[a]
        ap = plant.axes[a]
        ck = clocks(fs_sim, plant.max_step_s, ap)
        pk = pack(a, ap, cfg, ck)
        steps, idx_in = _record_steps(n, ck, fs_sim, fs_out)
        sos, zi = daq_sections(plant.daq, ck)
        rec = kn.simulate_axis_kernel_daq(xs * 1e-3, cfg.tool_force_sign * f_tool, fperp,
                                          np.zeros(n), pk.p, pk.cog, pk.scr, pk.posf, pk.pitch,
                                          pk.enc, ck.n_sub, ck.n_speed, ck.n_pos, steps, sos, zi)
        # the reference force as recorded: the filtered drive force back on the tool (sign +-1)
        f_rec = (f_tool[idx_in] if plant.daq is None
                 else cfg.tool_force_sign * rec[:, kn.CH_FD])
        xs_rec = (rec[:, kn.CH_XSET] * 1e3 if plant.daq is not None and plant.daq.setpoint
                  else xs[idx_in])
        rng = np.random.default_rng([seed, AXIS_INDEX.get(a, 9)])
        out[a] = _axis_output(rec, xs_rec, f_rec, cfg, ap, rng, ck)
    return out


def _quantise(x: FloatArray, step: float) -> FloatArray:
    return np.rint(x / step) * step if step > 0 else x


def _axis_output(rec: FloatArray, xs: FloatArray, f_tool: FloatArray, cfg: AxisConfig,
                 ap: AxisPlant, rng: np.random.Generator, ck: Clocks) -> AxisOutput:
    r = screw_radius_m(cfg)
    reta = r / cfg.efficiency
    ms = ap.measurement
    noise = rng.standard_normal(rec.shape[0])
    if ms.torque_signal == "setpoint":
        torque = rec[:, kn.CH_TAUC].copy()  # the drive's setpoint, unsmoothed
    else:
        torque = rec[:, kn.CH_TAU_MEAS].copy()
    pos = rec[:, kn.CH_X] * 1e3
    if ms.enabled:
        torque = _quantise(torque + ms.torque_noise_nm * noise, ms.torque_quant_nm)
        pos = _quantise(pos, ms.pos_quant_mm)
    fg = np.full(rec.shape[0], gravity_force_n(ap, cfg))
    truth = {
        "torque_nm": rec[:, kn.CH_TAU].copy(),
        "torque_setpoint_nm": rec[:, kn.CH_TAUC].copy(),
        "process_nm": cfg.tool_force_sign * f_tool * reta,
        "friction_load_n": rec[:, kn.CH_FF].copy(),
        "friction_load_nm": rec[:, kn.CH_FF] * reta,
        "friction_motor_nm": rec[:, kn.CH_TFM].copy(),
        "gravity_n": fg,
        "gravity_nm": fg * reta,
        "cogging_nm": rec[:, kn.CH_COG].copy(),
        "screw_ripple_nm": rec[:, kn.CH_SCR].copy(),
        "spring_force_n": rec[:, kn.CH_FS].copy(),
        "pos_motor_mm": rec[:, kn.CH_THETA] * r * 1e3,
        "motor_speed_rad_s": rec[:, kn.CH_W].copy(),
        "load_vel_mm_s": rec[:, kn.CH_V] * 1e3,
        "speed_integrator_nm": rec[:, kn.CH_INTEG].copy(),
        "speed_ref_rad_s": rec[:, kn.CH_WREF].copy(),
        "bristle_um": rec[:, kn.CH_Z] * 1e6,
        "pitch_error_um": rec[:, kn.CH_PITCH] * 1e6,
        "encoder_error_urad": rec[:, kn.CH_ENC] * 1e6,
    }
    clk = {"step_s": ck.h_s, "speed_period_s": ck.n_speed * ck.h_s,
           "position_period_s": ck.n_pos * ck.h_s}
    return AxisOutput(torque, pos, xs.copy(), f_tool.copy(), truth, clk)


def simulate_open_loop(
    torque_nm: npt.ArrayLike, fs_sim: float, cfg: AxisConfig, ap: AxisPlant, *,
    max_step_s: float = 62.5e-6,
) -> dict[str, FloatArray]:
    """Drive the axis mechanics with a motor torque, controllers off (servo-motor excitation).

    torque_nm : motor torque at fs_sim [N*m]. Returns noise-free signals at fs_sim:
    motor_speed_rad_s, load_vel_mm_s, pos_motor_mm, pos_mm, spring_force_n, torque_nm.
    """
    tau = _as_input("torque_nm", torque_nm, None)
    n = tau.shape[0]
    ck = clocks(fs_sim, max_step_s, ap)
    pk = pack("open-loop", ap, cfg, ck, open_loop=True)
    steps = np.arange(n, dtype=np.int64) * ck.n_sub
    rec = kn.simulate_axis_kernel(np.zeros(n), np.zeros(n), np.zeros(n), tau, pk.p, pk.cog,
                                  pk.scr, pk.posf, pk.pitch, pk.enc, ck.n_sub, ck.n_speed,
                                  ck.n_pos, steps)
    r = screw_radius_m(cfg)
    return {
        "motor_speed_rad_s": rec[:, kn.CH_W].copy(),
        "load_vel_mm_s": rec[:, kn.CH_V] * 1e3,
        "pos_motor_mm": rec[:, kn.CH_THETA] * r * 1e3,
        "pos_mm": rec[:, kn.CH_X] * 1e3,
        "spring_force_n": rec[:, kn.CH_FS].copy(),
        "torque_nm": tau.copy(),
    }
