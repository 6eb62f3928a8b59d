"""Hidden parameters of the simulated feed-axis plant: one frozen dataclass per physical effect.

Every effect has an ``enabled`` switch, so a test or the diagnosis room can hide one effect at a
time (:func:`switch_effect`). Units are in the field names where they are not SI. The model
equations that use these parameters are in ``docs/simulate_plant.md`` and in the docstrings of
:mod:`spindlewatch.simulate.plant_kernel`.

Defaults describe a mid-size machining-centre axis within the typical ranges of
``/work/shared/DOMAIN.md`` §1 (lead 16 mm, i = 1, rotor 2.5e-3 kg m^2, 600 kg table,
Coulomb ~0.5 N*m at the motor, Kv = 2 (m/min)/mm, 125 us speed loop, 2 ms position loop).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

FrictionModel = Literal["lugre", "static"]
PositionFeedback = Literal["motor", "load"]
TorqueSignal = Literal["actual", "setpoint"]


@dataclass(frozen=True)
class Mechanics:
    """Two-mass transmission: motor side (rotor, pulleys, screw) and load side (table or head).

    motor_inertia_kgm2 : rotor + motor pulley J_m [kg m^2]
    screw_inertia_kgm2 : screw + driven pulley J_s, at the screw [kg m^2]; reflected as J_s / i^2
    load_mass_kg : moved mass m (table + workpiece, saddle, or spindle head) [kg]
    stiffness_n_per_um : axial stiffness k of screw, nut, bearings and belt, referred to the
        load [N/um]
    damping_ratio : zeta of the two-mass mode; c = 2 zeta sqrt(k m_red) [-]
    """

    motor_inertia_kgm2: float = 2.5e-3
    screw_inertia_kgm2: float = 1.5e-3
    load_mass_kg: float = 600.0
    stiffness_n_per_um: float = 200.0
    damping_ratio: float = 0.05


@dataclass(frozen=True)
class Control:
    """Sinumerik-like cascade: P position loop, PI speed loop, PT1 current loop, torque limit.

    kv_per_s : position-loop gain Kv [1/s] (1 (m/min)/mm = 16.67 1/s)
    position_period_s : position-loop clock; setpoint and feedback sampled and held [s]
    speed_ff_gain : speed feedforward from the setpoint difference quotient, 0..1 [-]
    ff_equiv_time_s : with feedforward on, PT1 on the setpoint of the P controller with the speed
        loop's equivalent time constant (Sinumerik MD32810), 0 = none [s]
    speed_kp_nms_per_rad : speed-loop gain Kp [N*m*s/rad]
    speed_tn_s : speed-loop integral time Tn [s]
    speed_period_s : speed-loop clock (speed = encoder angle difference / period) [s]
    current_time_constant_s : closed current loop as a first-order lag T_i [s]
    torque_limit_nm : |torque setpoint| limit (conditional-integration anti-windup) [N*m]
    position_feedback : "motor" (indirect, motor encoder) or "load" (direct, linear scale)
    encoder_counts_per_rev : motor encoder resolution [1/rev]
    scale_resolution_mm : linear-scale resolution (direct measuring system) [mm]
    """

    kv_per_s: float = 33.3
    position_period_s: float = 2e-3
    speed_ff_gain: float = 1.0
    ff_equiv_time_s: float = 4e-3
    speed_kp_nms_per_rad: float = 2.2
    speed_tn_s: float = 20e-3
    speed_period_s: float = 125e-6
    current_time_constant_s: float = 0.25e-3
    torque_limit_nm: float = 30.0
    position_feedback: PositionFeedback = "motor"
    encoder_counts_per_rev: int = 2**22
    scale_resolution_mm: float = 1e-5


@dataclass(frozen=True)
class PositionFriction:
    """Position-dependent Coulomb level along travel: dF_c(x) = sum A_k cos(2 pi x / L_k + phi_k).

    amplitudes_n [N], wavelengths_mm [mm], phases_rad [rad]; sum |A_k| must stay below c1.
    """

    enabled: bool = False
    amplitudes_n: tuple[float, ...] = ()
    wavelengths_mm: tuple[float, ...] = ()
    phases_rad: tuple[float, ...] = ()


@dataclass(frozen=True)
class NormalLoadFriction:
    """Load-dependent Coulomb level: dF_c = mu_n * |F_perp|, F_perp the process force on the tool
    perpendicular to this axis (the other axes' components), seed 001 eq. 6 scaled by F_N.

    mu_n : friction coefficient per unit normal force [-]
    """

    enabled: bool = False
    mu_n: float = 0.0


@dataclass(frozen=True)
class ThermalDrift:
    """Friction drift with elapsed time (lubricant warming): load friction scaled by
    f(t) = 1 + drift_fraction * (1 - exp(-(t + start_s) / time_constant_s)).

    drift_fraction [-] (negative: friction falls as the axis warms), time_constant_s [s],
    start_s : elapsed warm-up time at the first sample [s]
    """

    enabled: bool = False
    drift_fraction: float = -0.2
    time_constant_s: float = 1800.0
    start_s: float = 0.0


@dataclass(frozen=True)
class LoadFriction:
    """Guideway + screw-nut friction on the load, seed 001 eq. 6 in steady state:
    F(v) = sgn(v) (c1 + c2 exp(-c3 |v|)) + c4 v.

    model : "lugre" (bristle state z: real stick-slip and pre-sliding, Canudas de Wit et al.
        1995) or "static" (eq. 6 with sgn regularised by tanh(v / static_eps_mm_s), no
        sticking: standstill friction is zero)
    coulomb_n : c1 [N]; stribeck_n : c2 [N]; stribeck_decay_s_per_mm : c3 [s/mm];
    viscous_ns_per_mm : c4 [N*s/mm]
    coulomb_asymmetry : a_c, Coulomb level c1 (1 + a_c sgn v): direction-dependent friction
        (e.g. a vertical axis' seals or the screw's back-driving), 0 = symmetric [-]
    presliding_um : bristle deflection at breakaway, sigma0 = (c1 + c2) / presliding [um]
    bristle_damping_ratio : sigma1 = 2 zeta_b sqrt(sigma0 m) [-]
    """

    enabled: bool = True
    model: FrictionModel = "lugre"
    coulomb_n: float = 150.0
    stribeck_n: float = 50.0
    stribeck_decay_s_per_mm: float = 0.5
    viscous_ns_per_mm: float = 0.4
    coulomb_asymmetry: float = 0.0
    presliding_um: float = 2.0
    bristle_damping_ratio: float = 0.5
    static_eps_mm_s: float = 1.0
    position: PositionFriction = field(default_factory=PositionFriction)
    normal_load: NormalLoadFriction = field(default_factory=NormalLoadFriction)
    thermal: ThermalDrift = field(default_factory=ThermalDrift)


@dataclass(frozen=True)
class MotorFriction:
    """Motor-bearing friction (rotor bearings, belt, screw support bearings) on the motor side:
    T(w) = sgn(w) T_c + b w, as LuGre in rotation (or static tanh, see :class:`LoadFriction`).

    coulomb_nm : T_c [N*m]; viscous_nms_per_rad : b [N*m*s/rad]; presliding_mrad [mrad]
    """

    enabled: bool = True
    model: FrictionModel = "lugre"
    coulomb_nm: float = 0.15
    viscous_nms_per_rad: float = 1e-3
    presliding_mrad: float = 0.5
    bristle_damping_ratio: float = 0.5
    static_eps_rad_s: float = 0.5


@dataclass(frozen=True)
class Gravity:
    """Weight of the load on a vertical axis minus a counterbalance (counterweight or hydraulic).

    F_g = up_sign * (m g - counterbalance_n) is the force the drive must push; up_sign = +1 when
    the axis' positive direction points up. Only allowed on axes the machine marks vertical.
    """

    enabled: bool = False
    counterbalance_n: float = 0.0
    up_sign: float = 1.0


@dataclass(frozen=True)
class Ripple:
    """Periodic torque on the motor: T = sum A_k sin(h_k * angle + phi_k).

    For cogging the angle is the motor angle (h_k per motor rev, e.g. LCM(slots, poles)); for the
    screw ripple it is the screw angle (h_k per screw rev: lead errors, nut preload variation).
    amplitudes_nm [N*m] at the motor, harmonics [1/rev], phases_rad [rad]
    """

    enabled: bool = False
    harmonics: tuple[float, ...] = ()
    amplitudes_nm: tuple[float, ...] = ()
    phases_rad: tuple[float, ...] = ()


@dataclass(frozen=True)
class PitchError:
    """Periodic lead error of the ball screw: nut position = r theta + e_p, with
    e_p = sum A_k sin(h_k * screw_angle + phi_k) (kinematic; seen by a direct measuring system,
    not by the motor encoder).

    harmonics [1/screw rev], amplitudes_um [um], phases_rad [rad]
    """

    enabled: bool = False
    harmonics: tuple[float, ...] = ()
    amplitudes_um: tuple[float, ...] = ()
    phases_rad: tuple[float, ...] = ()


@dataclass(frozen=True)
class EncoderError:
    """Periodic error of the measured motor angle (encoder interpolation, eccentricity):
    theta_meas = theta + sum B_k sin(h_k * theta + phi_k); enters speed and indirect position
    feedback, hence the torque through the loop.

    harmonics [1/motor rev], amplitudes_urad [urad], phases_rad [rad]
    """

    enabled: bool = False
    harmonics: tuple[float, ...] = ()
    amplitudes_urad: tuple[float, ...] = ()
    phases_rad: tuple[float, ...] = ()


@dataclass(frozen=True)
class Backlash:
    """Reversal dead zone in the transmission: no spring force while |q| < width / 2.

    width_um : total lost motion referred to the load [um]
    """

    enabled: bool = False
    width_um: float = 0.0


@dataclass(frozen=True)
class Measurement:
    """What the control records: torque smoothing, noise and quantisation, position quantisation.

    torque_noise_nm : std of white noise on the torque [N*m]; torque_quant_nm : step [N*m]
    torque_smoothing_s : PT1 on the actual torque before sampling (0 = none) [s]
    pos_quant_mm : quantisation of the recorded positions [mm]
    torque_signal : "actual" (current-loop output, e.g. Heidenhain, Sinumerik actual-torque drive
        parameter) or "setpoint" (speed-controller output after the limit, Sinumerik
        $AA_TORQUE); DOMAIN.md §5
    """

    enabled: bool = True
    torque_noise_nm: float = 0.02
    torque_quant_nm: float = 0.001
    torque_smoothing_s: float = 0.0
    pos_quant_mm: float = 1e-4
    torque_signal: TorqueSignal = "actual"


@dataclass(frozen=True)
class AxisPlant:
    """Every hidden parameter of one feed axis."""

    mechanics: Mechanics = field(default_factory=Mechanics)
    control: Control = field(default_factory=Control)
    friction: LoadFriction = field(default_factory=LoadFriction)
    motor_friction: MotorFriction = field(default_factory=MotorFriction)
    gravity: Gravity = field(default_factory=Gravity)
    cogging: Ripple = field(default_factory=Ripple)
    screw_ripple: Ripple = field(default_factory=Ripple)
    pitch_error: PitchError = field(default_factory=PitchError)
    encoder_error: EncoderError = field(default_factory=EncoderError)
    backlash: Backlash = field(default_factory=Backlash)
    measurement: Measurement = field(default_factory=Measurement)


@dataclass(frozen=True)
class Daq:
    """Data-acquisition anti-alias filter of the machine's measurement chain (seed 001, Appendix:
    "All the signals (currents, tachogenerator voltages, force signals) are low-pass filtered
    using a 6th order Butterworth filter with a cut-off frequency of 800 Hz", then sampled at
    2.5 kHz).

    Every recorded signal of every axis (measured torque and positions, the reference process
    force, the truth channels) passes H(s) = 1 / B_n(s / w_c), w_c = 2 pi antialias_hz, B_n the
    n-th order Butterworth polynomial, discretised at the integrator's step rate 1/h (bilinear,
    prewarped at w_c: ``scipy.signal.butter(order, antialias_hz, fs=1/h, output="sos")``),
    causal, before sampling at fs_out; noise and quantisation come after it.

    antialias_hz : cut-off f_c (-3 dB) [Hz], must stay below the step rate's Nyquist frequency
    order : Butterworth order n (1..12) [-]
    setpoint : the position setpoint is recorded through the same chain (True: every column of
        the trace shares the filter's delay, 0.77 ms at 800 Hz / 6th order; False: the
        control's digital setpoint next to DAQ-filtered measurements, skewed by that delay)
    """

    antialias_hz: float = 800.0
    order: int = 6
    setpoint: bool = True


@dataclass(frozen=True)
class PlantParams:
    """The plant of a machine: per axis its :class:`AxisPlant`; integration step bound;
    ``daq`` the measurement chain's anti-alias filter (None: the records point-sample the
    integrator's states at fs_out)."""

    axes: Mapping[str, AxisPlant]
    name: str = "plant"
    max_step_s: float = 62.5e-6
    meta: Mapping[str, Any] = field(default_factory=dict)
    daq: Daq | None = None


EFFECTS: dict[str, tuple[str, ...]] = {
    "friction": ("friction",),
    "stick_slip": ("friction", "model"),
    "position_friction": ("friction", "position"),
    "normal_load_friction": ("friction", "normal_load"),
    "thermal_drift": ("friction", "thermal"),
    "motor_friction": ("motor_friction",),
    "gravity": ("gravity",),
    "cogging": ("cogging",),
    "screw_ripple": ("screw_ripple",),
    "pitch_error": ("pitch_error",),
    "encoder_error": ("encoder_error",),
    "backlash": ("backlash",),
    "measurement": ("measurement",),
}
"""Switchable effects: name -> path of the sub-dataclass whose ``enabled`` flag it sets
(``stick_slip`` switches both frictions between "lugre" and "static")."""


def switch_effect(
    plant: PlantParams, effect: str, on: bool, axes: tuple[str, ...] | None = None
) -> PlantParams:
    """A copy of ``plant`` with ``effect`` (a key of :data:`EFFECTS`) on or off on ``axes``.

    Raises KeyError naming the valid effects for an unknown name, and the plant's axes for an
    unknown axis.
    """
    if effect not in EFFECTS:
        raise KeyError(f"unknown effect {effect!r}; valid: {', '.join(EFFECTS)}")
    unknown = [a for a in (axes or ()) if a not in plant.axes]
    if unknown:
        raise KeyError(f"switch_effect({effect!r}): axis {', '.join(map(repr, unknown))} not in "
                       f"plant {plant.name!r} (axes {', '.join(plant.axes)})")
    new_axes = dict(plant.axes)
    for a in axes if axes is not None else tuple(plant.axes):
        ap = plant.axes[a]
        if effect == "stick_slip":
            model: FrictionModel = "lugre" if on else "static"
            ap = dataclasses.replace(
                ap,
                friction=dataclasses.replace(ap.friction, model=model),
                motor_friction=dataclasses.replace(ap.motor_friction, model=model),
            )
        else:
            path = EFFECTS[effect]
            if len(path) == 1:
                sub = getattr(ap, path[0])
                ap = dataclasses.replace(ap, **{path[0]: dataclasses.replace(sub, enabled=on)})
            else:
                fr = ap.friction
                sub = getattr(fr, path[1])
                fr = dataclasses.replace(fr, **{path[1]: dataclasses.replace(sub, enabled=on)})
                ap = dataclasses.replace(ap, friction=fr)
        new_axes[a] = ap
    return dataclasses.replace(plant, axes=new_axes)
