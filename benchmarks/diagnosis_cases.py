"""Simulated cases for the diagnosis tests and benchmark: an otherwise basic plant with ONE (or
two) hidden effects drawn at random, and the truth to compare the report with.

Basic plant: the example machine's X axis (examples/dmc850v.plant.toml) with static friction
(Coulomb + viscous, sign regularised over 0.1 mm/s), no Stribeck hump, no position-dependent
friction, no cogging/screw ripple, no pitch/encoder error, no backlash, no thermal drift, no
normal-load friction; mechanics, control loop and measurement noise as in the example.
Program: X-only air cut, twice: four slow reversals (+-0.5 mm at 30 mm/min), then back and forth
at 20 ... 20 000 mm/min with travel growing with the speed (1 ... 300 mm) and 0.3 s dwells;
about 128 s; the process trace is the ``stalled-axis``
scenario (straight milling cuts along X).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spindlewatch.machine import MachineDescription
from spindlewatch.simulate.path import Dwell, Linear, Rapid, Segment
from spindlewatch.simulate.plant import load_plant
from spindlewatch.simulate.plant_params import AxisPlant, PlantParams
from spindlewatch.simulate.scenarios import run_scenario
from spindlewatch.traces.trace import Trace

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SWEEPS = ((20, 1), (60, 3), (200, 10), (600, 30), (1500, 100), (3000, 200), (6000, 300),
          (12000, 300), (20000, 300))
REVERSALS = 4
EFFECT_NAMES = ("stribeck_friction", "position_dependent_friction", "position_periodic_ripple",
                "reversal_hysteresis", "thermal_drift", "load_dependent_friction",
                "inertia_mismatch")


def air_moves(x0: float = -150.0, repeats: int = 2) -> list[Segment]:
    """The X air-cut program of the module doc (``repeats`` times)."""
    moves: list[Segment] = [Rapid((x0, 0.0, 0.0))]
    for _ in range(repeats):
        for _k in range(REVERSALS):
            moves += [Linear((x0 + 0.5, 0.0, 0.0), 30.0), Dwell(0.1),
                      Linear((x0, 0.0, 0.0), 30.0), Dwell(0.1)]
        for f, L in SWEEPS:
            moves += [Linear((x0 + L, 0.0, 0.0), float(f)), Dwell(0.3),
                      Linear((x0, 0.0, 0.0), float(f)), Dwell(0.3)]
    return moves


def machines() -> tuple[MachineDescription, MachineDescription]:
    """(the full dmc850v machine, its X axis alone)."""
    m = MachineDescription.load(EXAMPLES / "dmc850v.toml")
    return m, dataclasses.replace(m, axes={"x": m.axes["x"]})


def basic_axis(ap: AxisPlant, eps_mm_s: float = 0.1) -> AxisPlant:
    """The basic plant of the module doc from an example axis (static friction sign regularised
    over ``eps_mm_s``; the plant's step check needs 0.2 on the heavier Z)."""
    fr = ap.friction
    fr = dataclasses.replace(
        fr, model="static", stribeck_n=0.0, static_eps_mm_s=eps_mm_s,
        position=dataclasses.replace(fr.position, enabled=False),
        normal_load=dataclasses.replace(fr.normal_load, enabled=False),
        thermal=dataclasses.replace(fr.thermal, enabled=False))
    mf = dataclasses.replace(ap.motor_friction, model="static", static_eps_rad_s=0.5 * eps_mm_s)
    off = {k: dataclasses.replace(getattr(ap, k), enabled=False)
           for k in ("cogging", "screw_ripple", "pitch_error", "encoder_error", "backlash")}
    return dataclasses.replace(ap, friction=fr, motor_friction=mf, **off)


def basic_plant() -> PlantParams:
    """Every axis of the example plant made basic."""
    pl = load_plant(EXAMPLES / "dmc850v.plant.toml")
    return dataclasses.replace(pl, axes={a: basic_axis(ap, 0.2 if a == "z" else 0.1)
                                         for a, ap in pl.axes.items()},
                               name="basic")


@dataclass
class Case:
    """A hidden-effect case: plant, the truth of each hidden effect (name -> figures)."""

    effects: tuple[str, ...]
    seed: int
    plant: PlantParams
    truth: dict[str, dict[str, float]] = field(default_factory=dict)
    base_plant: PlantParams | None = None
    scales: tuple[float, ...] = ()


def _kf(m: MachineDescription) -> float:
    return m.axes["x"].force_per_torque


def hide(plant: PlantParams, effect: str, rng: np.random.Generator, machine: MachineDescription,
         scale: float = 1.0) -> tuple[PlantParams, dict[str, float]]:
    """``plant`` with ``effect`` switched on at random parameters on X; its truth figures.

    scale multiplies the drawn amplitude (to order two effects by importance)."""
    ap = plant.axes["x"]
    fr = ap.friction
    kf = _kf(machine)
    truth: dict[str, float]
    if effect == "stribeck_friction":
        c2 = float(rng.uniform(0.3, 0.8)) * fr.coulomb_n * scale
        c3 = float(np.exp(rng.uniform(math.log(0.2), math.log(2.0))))
        ap = dataclasses.replace(ap, friction=dataclasses.replace(
            fr, stribeck_n=c2, stribeck_decay_s_per_mm=c3))
        truth = {"amplitude_nm": c2 / kf, "stribeck_speed_mm_s": 1.0 / c3}
    elif effect == "position_dependent_friction":
        k = int(rng.integers(1, 3))
        amps = tuple(float(rng.uniform(0.1, 0.3)) * fr.coulomb_n * scale / k for _ in range(k))
        lams = tuple(float(rng.uniform(100.0, 600.0)) for _ in range(k))
        phs = tuple(float(rng.uniform(0, 2 * math.pi)) for _ in range(k))
        ap = dataclasses.replace(ap, friction=dataclasses.replace(fr, position=(
            dataclasses.replace(fr.position, enabled=True, amplitudes_n=amps,
                                wavelengths_mm=lams, phases_rad=phs))))
        x = np.linspace(-150.0, 150.0, 3001)
        g = sum(A * np.cos(2 * math.pi * x / L + p) for A, L, p in zip(amps, lams, phs,
                                                                       strict=True))
        truth = {"amplitude_nm": 0.5 * float(np.max(g) - np.min(g)) / kf}
    elif effect == "position_periodic_ripple":
        lam = float(np.exp(rng.uniform(math.log(0.8), math.log(16.0))))
        amp = float(rng.uniform(0.04, 0.12)) * scale
        cfg = machine.axes["x"]
        h = cfg.screw_lead_mm / (cfg.gear_ratio * lam)
        ap = dataclasses.replace(ap, cogging=dataclasses.replace(
            ap.cogging, enabled=True, harmonics=(h,), amplitudes_nm=(amp,),
            phases_rad=(float(rng.uniform(0, 2 * math.pi)),)))
        truth = {"amplitude_nm": amp, "period_mm": lam}
    elif effect == "reversal_hysteresis":
        w = float(rng.uniform(20.0, 150.0)) * scale
        ap = dataclasses.replace(ap, backlash=dataclasses.replace(ap.backlash, enabled=True,
                                                                  width_um=w))
        # the trace's position is the load's: while the motor crosses the gap the load stands
        # still, the basic model (friction on the LOAD speed) predicts no friction there, and the
        # motor's own friction is what the gap shows
        truth = {"amplitude_nm": ap.motor_friction.coulomb_nm, "extent_um": w}
    elif effect == "thermal_drift":
        frac = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.15, 0.4)) * scale
        tau = float(rng.uniform(20.0, 120.0))
        ap = dataclasses.replace(ap, friction=dataclasses.replace(fr, thermal=(
            dataclasses.replace(fr.thermal, enabled=True, drift_fraction=frac,
                                time_constant_s=tau, start_s=0.0))))
        truth = {"drift_fraction": frac, "time_constant_s": tau,
                 "coulomb_drift_nm": frac * fr.coulomb_n / kf}
    elif effect == "load_dependent_friction":
        mu = float(rng.uniform(0.03, 0.1)) * scale
        ap = dataclasses.replace(ap, friction=dataclasses.replace(fr, normal_load=(
            dataclasses.replace(fr.normal_load, enabled=True, mu_n=mu))))
        truth = {"mu_n": mu}
    elif effect == "inertia_mismatch":
        dm = float(rng.uniform(150.0, 450.0)) * scale
        ap = dataclasses.replace(ap, mechanics=dataclasses.replace(
            ap.mechanics, load_mass_kg=ap.mechanics.load_mass_kg + dm))
        truth = {"added_mass_kg": dm}
    else:
        raise KeyError(f"no hidden-effect recipe for {effect!r}; have {EFFECT_NAMES}")
    return dataclasses.replace(plant, axes={**plant.axes, "x": ap}), truth


def make_case(effects: tuple[str, ...], seed: int, machine: MachineDescription,
              scales: tuple[float, ...] | None = None) -> Case:
    """A case with ``effects`` hidden at random (seeded) parameters."""
    rng = np.random.default_rng([seed, 4242])
    base = basic_plant()
    plant = base
    truth = {}
    for i, e in enumerate(effects):
        plant, truth[e] = hide(plant, e, rng, machine, 1.0 if scales is None else scales[i])
    return Case(effects, seed, plant, truth, base,
                tuple(1.0 for _ in effects) if scales is None else tuple(scales))


def air_trace(machine: MachineDescription, plant: PlantParams, seed: int,
              repeats: int = 2) -> Trace:
    """The X air cut on ``plant``."""
    return run_scenario("air-cut", machine, plant, seed=seed, moves=air_moves(repeats=repeats))


def process_trace(machine: MachineDescription, plant: PlantParams, seed: int) -> Trace:
    """The stalled-axis milling trace (reference force = the true process force)."""
    return run_scenario("stalled-axis", machine, plant, seed=seed)


LOAD_FEEDS_MM_MIN = (300.0, 450.0, 600.0)
LOAD_CUT_S = 20.0
LOAD_PASSES: tuple[tuple[str, float, float], ...] = (
    # (engagement, ae_mm, ap_mm)
    ("slot", 16.0, 3.0), ("down", 8.0, 6.0), ("up", 6.0, 8.0), ("slot", 16.0, 5.0),
    ("down", 4.0, 10.0), ("up", 10.0, 4.0))


def load_process_trace(machine: MachineDescription, plant: PlantParams, seed: int,
                       passes: int = 5) -> Trace:
    """Milling passes in which every axis moves while it cuts (for ``load_dependent_friction``).

    ``passes`` straight passes (end mill D16, 4 teeth, 30 deg helix, 2387 1/min, structural
    steel; engagements drawn from :data:`LOAD_PASSES` without repetition), each at a random
    feed of :data:`LOAD_FEEDS_MM_MIN` and in a random XY direction 15-60 deg off the X axis
    (alternately +X and -X, random +-Y) while Z ramps 4-8 deg; each cut lasts ``LOAD_CUT_S``
    (its length is feed x 20 s: 100-200 mm), so it spans five 4 s blocks and every fold of the
    diagnosis' cross-validation holds cutting. Before each cut the same XY path is run 5 mm
    higher in air at the same feed in the opposite direction. So X, Y and Z all move at
    constant feed while the process force acts (no axis stalled: the drive sees each
    component), the same speeds occur with and without load (a friction level that grows with
    the load is not a speed effect), and the force perpendicular to X varies at constant X
    speed. Reference force = the true process force. Random by ``seed`` (directions, feeds,
    engagements, tool phase); about 45 s per pass."""
    from spindlewatch.simulate.cutting import STRUCTURAL_STEEL, Engagement, MillingCut
    from spindlewatch.simulate.milling_setup import MillingTool, ToolCondition
    from spindlewatch.simulate.program import ProgramBuilder
    from spindlewatch.simulate.scenarios import run_blocks

    rng = np.random.default_rng([seed, 8008])
    tool = MillingTool(16.0, 4, 30.0, 95.0)
    cond = ToolCondition.new(4, 0.005, float(rng.uniform(0, 2 * math.pi)))
    r = tool.diameter_mm / 2.0
    b = ProgramBuilder((0.0, 0.0, 50.0))
    b.tool_change(2387.0, tool.length_mm, 3.0)
    z = 0.0
    names = {}
    order = rng.permutation(len(LOAD_PASSES))[:passes]
    for k, j in enumerate(order, start=1):
        kind, ae, ap = LOAD_PASSES[int(j)]
        feed = float(rng.choice(LOAD_FEEDS_MM_MIN))
        length = feed / 60.0 * LOAD_CUT_S
        sx = 1.0 if k % 2 else -1.0
        ang = math.radians(float(rng.uniform(15.0, 60.0)))
        sy = float(rng.choice([-1.0, 1.0]))
        dx, dy = sx * length * math.cos(ang), sy * length * math.sin(ang)
        dz = length * math.tan(math.radians(float(rng.uniform(4.0, 8.0))))
        xa, ya = -dx / 2.0, -dy / 2.0  # the cut runs from A to B, the air pass from B to A
        xb, yb = dx / 2.0, dy / 2.0
        z -= 1.0
        b.step = 0
        b.rapid(z=z + dz + 10.0)
        b.rapid(x=xb, y=yb)
        b.rapid(z=z + 5.0)
        b.line(x=xa, y=ya, z=z + 5.0 + dz, feed=feed)
        b.dwell(0.3)
        b.line(z=z + dz, feed=feed)
        b.step = k
        eng = (Engagement.slot() if kind == "slot" else Engagement.down(ae, tool.diameter_mm)
               if kind == "down" else Engagement.up(ae, tool.diameter_mm))
        cut = MillingCut(tool, eng, ap, STRUCTURAL_STEEL, cond, ramp_in_mm=r, ramp_out_mm=r)
        b.line(x=xb, y=yb, z=z, feed=feed, cut=cut)
        names[k] = f"{kind} ae {ae:g} ap {ap:g} at {feed:g} mm/min"
        b.step = 0
        b.dwell(0.3)
    b.rapid(z=50.0)
    b.dwell(0.5)
    return run_blocks(b, machine, plant, seed, step_names=names,
                      theta0_rad=float(rng.uniform(0, 2 * math.pi)))


def x_only(trace: Trace) -> Trace:
    """The trace's X axis alone (with its reference force)."""
    return Trace(time_s=trace.time_s, axes={"x": trace.axes["x"]}, spindle_rpm=trace.spindle_rpm,
                 tool_length_mm=trace.tool_length_mm,
                 ref_force_n=None if trace.ref_force_n is None else
                 {"x": trace.ref_force_n["x"]}, meta=trace.meta)


def summary_of(rep: Any, name: str) -> dict[str, float] | None:
    """The summary of the first finding ``name`` in a DiagnosisReport (or None)."""
    for f in rep.findings:
        if f.name == name:
            return dict(f.summary)
    return None
