"""Derived plant quantities and packing of an :class:`AxisPlant` into the kernel's arrays.

Derived quantities (SI): r = p / (2 pi i) [m/rad]; J = J_m + J_s / i^2 [kg m^2];
reduced mass m_red = 1 / (1/m + r^2 / (eta J)); damping c = 2 zeta sqrt(k m_red);
LuGre sigma0 = (c1 + c2) / presliding, sigma1 = 2 zeta_b sqrt(sigma0 m).
Measurement chain: the Butterworth sections of ``plant.daq`` at the step rate
(:func:`daq_sections`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from spindlewatch.machine import AxisConfig
from spindlewatch.simulate import plant_kernel as kn
from spindlewatch.simulate.plant_params import AxisPlant, Daq, Ripple

G_N_PER_KG = 9.80665
"""Standard gravity [m/s^2]."""

FloatArray = npt.NDArray[np.float64]


class PlantSetupError(ValueError):
    """The plant cannot be simulated as configured; the message says where and how to fix it."""


@dataclass(frozen=True)
class Clocks:
    """Integer step counts of the fixed-step scheme: h = 1 / (fs_sim n_sub)."""

    h_s: float
    n_sub: int
    n_speed: int
    n_pos: int


def screw_radius_m(cfg: AxisConfig) -> float:
    """r = p / (2 pi i): load travel per motor radian [m/rad]."""
    return cfg.screw_lead_mm * 1e-3 / (2.0 * math.pi * cfg.gear_ratio)


def motor_inertia_total(ap: AxisPlant, cfg: AxisConfig) -> float:
    """Motor-side inertia J = J_m + J_s / i^2 [kg m^2]."""
    return ap.mechanics.motor_inertia_kgm2 + ap.mechanics.screw_inertia_kgm2 / cfg.gear_ratio**2


def reduced_mass_kg(ap: AxisPlant, cfg: AxisConfig) -> float:
    """m_red = 1 / (1/m + r^2 / (eta J)) of the two-mass mode [kg]."""
    r = screw_radius_m(cfg)
    J = motor_inertia_total(ap, cfg)
    return 1.0 / (1.0 / ap.mechanics.load_mass_kg + r * r / (cfg.efficiency * J))


def damping_ns_per_m(ap: AxisPlant, cfg: AxisConfig) -> float:
    """c = 2 zeta sqrt(k m_red) [N*s/m]."""
    k = ap.mechanics.stiffness_n_per_um * 1e6
    return 2.0 * ap.mechanics.damping_ratio * math.sqrt(k * reduced_mass_kg(ap, cfg))


def gravity_force_n(ap: AxisPlant, cfg: AxisConfig) -> float:
    """Net drive force against gravity F_g = up_sign (m g - counterbalance) [N] (0 when off)."""
    if not ap.gravity.enabled:
        return 0.0
    m = ap.mechanics.load_mass_kg
    return ap.gravity.up_sign * (m * G_N_PER_KG - ap.gravity.counterbalance_n)


def clocks(fs_sim: float, max_step_s: float, ap: AxisPlant) -> Clocks:
    """Fixed step h = 1/(fs_sim n_sub) <= max_step_s; controller clocks rounded to whole steps."""
    n_sub = max(1, math.ceil((1.0 / fs_sim) / max_step_s - 1e-9))
    h = 1.0 / (fs_sim * n_sub)
    n_speed = max(1, round(ap.control.speed_period_s / h))
    n_pos = max(1, round(ap.control.position_period_s / h))
    return Clocks(h, n_sub, n_speed, n_pos)


def daq_sections(daq: Daq | None, ck: Clocks, where: str = "daq") -> tuple[FloatArray, FloatArray]:
    """Second-order sections (n_sec, 6) and their unit-input steady states (n_sec, 2) of the
    measurement chain's anti-alias filter at the step rate f_step = 1/h: the causal digital
    Butterworth ``scipy.signal.butter(order, antialias_hz, fs=f_step, output="sos")`` (bilinear
    transform prewarped at the cut-off, |H(f_c)| = 1/sqrt(2)) and
    ``scipy.signal.sosfilt_zi(sos)`` (seed 001, Appendix: 6th order, 800 Hz). ``daq`` None:
    zero sections (point sampling).

    Raises :class:`PlantSetupError` if the cut-off is not below f_step / 2.
    """
    if daq is None:
        return np.zeros((0, 6)), np.zeros((0, 2))
    from scipy.signal import butter, sosfilt_zi

    f_step = 1.0 / ck.h_s
    if not daq.antialias_hz < 0.5 * f_step:
        raise PlantSetupError(
            f"{where}.antialias_hz = {daq.antialias_hz:g} Hz: must be below half the integration "
            f"step rate ({0.5 * f_step:g} Hz at h = {ck.h_s * 1e6:.2f} us); lower it or "
            "lower max_step_s")
    sos = np.ascontiguousarray(butter(daq.order, daq.antialias_hz, fs=f_step, output="sos"),
                               dtype=np.float64)
    zi = np.ascontiguousarray(sosfilt_zi(sos), dtype=np.float64)
    return sos, zi


def _ripple_rows(rp: Ripple) -> FloatArray:
    return _periodic(rp.enabled, rp.harmonics, rp.amplitudes_nm, rp.phases_rad, 1.0)


@dataclass(frozen=True)
class Packed:
    """Kernel inputs of one axis: parameter vector and the periodic tables (rows: harmonic or
    wavenumber, amplitude in SI, phase)."""

    p: FloatArray
    cog: FloatArray
    scr: FloatArray
    posf: FloatArray
    pitch: FloatArray
    enc: FloatArray


def _periodic(enabled: bool, harm: tuple[float, ...], amp: tuple[float, ...],
              ph: tuple[float, ...], scale: float) -> FloatArray:
    if not enabled or not harm:
        return np.zeros((3, 0))
    return np.array([harm, [a * scale for a in amp], ph], dtype=np.float64)


def pack(
    axis: str, ap: AxisPlant, cfg: AxisConfig, ck: Clocks, *, open_loop: bool = False
) -> Packed:
    """Kernel parameter vector and the periodic tables of one axis.

    Raises :class:`PlantSetupError` if gravity is set on a non-vertical axis or the step is too
    coarse for the stiffest mode (h * w_max must stay below 0.3 for the explicit parts).
    """
    m = ap.mechanics
    ct = ap.control
    lf = ap.friction
    mf = ap.motor_friction
    if ap.gravity.enabled and not cfg.vertical:
        raise PlantSetupError(
            f"axes.{axis}.gravity: enabled, but the machine description marks axis {axis} as not "
            "vertical; set vertical = true in the machine file or gravity.enabled = false")
    r = screw_radius_m(cfg)
    J = motor_inertia_total(ap, cfg)
    k = m.stiffness_n_per_um * 1e6
    h = ck.h_s
    p = np.zeros(kn.N_PARAMS)
    p[kn.H], p[kn.R], p[kn.ETA], p[kn.IRATIO] = h, r, cfg.efficiency, cfg.gear_ratio
    p[kn.J], p[kn.M], p[kn.K], p[kn.C] = J, m.load_mass_kg, k, damping_ns_per_m(ap, cfg)
    p[kn.BHALF] = 0.5 * ap.backlash.width_um * 1e-6 if ap.backlash.enabled else 0.0
    p[kn.KV], p[kn.FF], p[kn.KP], p[kn.TN] = (
        ct.kv_per_s, ct.speed_ff_gain, ct.speed_kp_nms_per_rad, ct.speed_tn_s)
    p[kn.TSPEED], p[kn.TPOS] = ck.n_speed * h, ck.n_pos * h
    p[kn.ALPHA_I] = 1.0 - math.exp(-h / ct.current_time_constant_s)
    p[kn.TLIM] = ct.torque_limit_nm
    p[kn.FB_LOAD] = 1.0 if ct.position_feedback == "load" else 0.0
    p[kn.ENC] = 2.0 * math.pi / ct.encoder_counts_per_rev
    p[kn.SCALE] = ct.scale_resolution_mm * 1e-3
    p[kn.LF_ON] = 1.0 if lf.enabled else 0.0
    p[kn.LF_LUGRE] = 1.0 if lf.model == "lugre" else 0.0
    p[kn.C1], p[kn.C2] = lf.coulomb_n, lf.stribeck_n
    p[kn.ASYM] = lf.coulomb_asymmetry
    p[kn.C3], p[kn.C4] = lf.stribeck_decay_s_per_mm * 1e3, lf.viscous_ns_per_mm * 1e3
    sig0 = (lf.coulomb_n + lf.stribeck_n) / (lf.presliding_um * 1e-6)
    p[kn.SIG0] = sig0
    p[kn.SIG1] = 2.0 * lf.bristle_damping_ratio * math.sqrt(sig0 * m.load_mass_kg)
    p[kn.EPSV] = lf.static_eps_mm_s * 1e-3
    p[kn.NL_MU] = lf.normal_load.mu_n if lf.normal_load.enabled else 0.0
    th = lf.thermal
    p[kn.TH_FRAC] = th.drift_fraction if th.enabled else 0.0
    p[kn.TH_TAU], p[kn.TH_START] = th.time_constant_s, th.start_s
    p[kn.MF_ON] = 1.0 if mf.enabled else 0.0
    p[kn.MF_LUGRE] = 1.0 if mf.model == "lugre" else 0.0
    p[kn.TCM], p[kn.BM] = mf.coulomb_nm, mf.viscous_nms_per_rad
    sig0m = mf.coulomb_nm / (mf.presliding_mrad * 1e-3)
    p[kn.SIG0M] = sig0m
    p[kn.SIG1M] = 2.0 * mf.bristle_damping_ratio * math.sqrt(sig0m * J)
    p[kn.EPSW] = mf.static_eps_rad_s
    p[kn.FG] = gravity_force_n(ap, cfg)
    ts = ap.measurement.torque_smoothing_s
    p[kn.ALPHA_MEAS] = 1.0 - math.exp(-h / ts) if (ap.measurement.enabled and ts > 0) else 1.0
    p[kn.OPEN_LOOP] = 1.0 if open_loop else 0.0
    t_eq = ct.ff_equiv_time_s
    p[kn.ALPHA_SYM] = (1.0 - math.exp(-ck.n_pos * h / t_eq)
                       if (ct.speed_ff_gain > 0 and t_eq > 0) else 1.0)
    _check_step(axis, h, k, r, cfg.efficiency, J, m.load_mass_kg, p)
    pf = lf.position
    if lf.enabled and pf.enabled and pf.amplitudes_n:
        posf = np.array([[2.0 * math.pi / (w * 1e-3) for w in pf.wavelengths_mm],
                         list(pf.amplitudes_n), list(pf.phases_rad)], dtype=np.float64)
    else:
        posf = np.zeros((3, 0))
    pe, ee = ap.pitch_error, ap.encoder_error
    return Packed(
        p, _ripple_rows(ap.cogging), _ripple_rows(ap.screw_ripple), posf,
        _periodic(pe.enabled, pe.harmonics, pe.amplitudes_um, pe.phases_rad, 1e-6),
        _periodic(ee.enabled, ee.harmonics, ee.amplitudes_urad, ee.phases_rad, 1e-6))


def _check_step(axis: str, h: float, k: float, r: float, eta: float, J: float, m: float,
                p: FloatArray) -> None:
    modes = {
        "transmission": math.sqrt(k * (1.0 / m + r * r / (eta * J))),
        "load bristle (friction.presliding_um)":
            math.sqrt(p[kn.SIG0] / m) if p[kn.LF_ON] and p[kn.LF_LUGRE] else 0.0,
        "motor bristle (motor_friction.presliding_mrad)":
            math.sqrt(p[kn.SIG0M] / J) if p[kn.MF_ON] and p[kn.MF_LUGRE] else 0.0,
        "static friction slope (static_eps)": (
            (p[kn.C1] + p[kn.C2]) / p[kn.EPSV] / m if p[kn.LF_ON] and not p[kn.LF_LUGRE] else 0.0),
    }
    for name, w in modes.items():
        if h * w > 0.3:
            raise PlantSetupError(
                f"axes.{axis}: step h = {h * 1e6:.1f} us too coarse for the {name} "
                f"(h * w = {h * w:.2f} > 0.3); lower max_step_s or soften that parameter")
