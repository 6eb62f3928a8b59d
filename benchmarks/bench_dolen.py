"""Seed 001 §4 benchmark: mean relative error of the disturbance-force estimators at 2.5 kHz.

Simulator scenario ``dolen-benchmark`` (seed 001 eq. 7: one axis at constant feed, harmonic
disturbance at DC, spindle and tooth-passing frequency, amplitudes U(-F, F), F in {1, 3, 5} kN,
random phases, spindle speeds 600 ... 6000 1/min, 4 teeth) on the example machine's X axis. Per
block the relative error A = RMS(F^ - F) / RMS(F) over its steady window (seed 001 eq. 8 as we
read it: the printed equation is lost in our copy), averaged over the blocks. Paper: estimator
3.29 %, observer 8.14 %. Bar for the main chain (issue 3): <= 2 %.

Parameters of both seed 001 estimators are fitted (``fit_feed_params``) on TRAINING runs of the
same scenario with other seeds (the paper: "acceleration, constant speed and machining tests on the
simulated drives"); the observer from the light (1 kN) runs without load terms, the estimator from
all levels. The chain is identified on the ``identification`` air-cut scenario (its transfer
stage selects the two-mass or rigid inverse from the chirp's closed-loop FRF); "chain,
calibrated" is that chain with its transfer stage calibrated (drive/calibrate.py) on the same
training runs, known force, the seed 001 estimators are fitted on; "chain, TRUE
two-mass" is the same chain with the plant's own split and antiresonance in that stage (the
floor of the chain's two-mass estimator, regularised at zeta_r 0.1 as identified); "chain, TRUE
incl. zeta" also with the plant's damping (the cost of the regularisation, docs/drive.md).
Evaluation seeds differ from the training seeds.
Run: ``python -m benchmarks dolen`` (~15 min per plant on a loaded machine;
``BENCH_DOLEN_PLANT=example|stiff``, ``BENCH_QUICK=1`` 3 speeds, ``BENCH_NO_FLOOR=1``,
``BENCH_DOLEN_IDENT_SEED=N`` the identification air cut's seed, default 202; ``BENCH_NO_AUDIT=1``
skips the floor-2 audit at the integration step).
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from typing import Any

import numpy as np

from spindlewatch.drive.dolen import estimate_dolen, segment_banks
from spindlewatch.drive.feed_model import fit_feed_params
from spindlewatch.drive.observer import estimate_observer
from spindlewatch.drive.periodic import PeriodicOptions, periodic_force
from spindlewatch.drive.two_mass import TwoMassParams, fit_two_mass
from spindlewatch.machine import MachineDescription
from spindlewatch.simulate.plant import PlantParams, load_plant, simulate_axes
from spindlewatch.simulate.scenarios import build_program, fs_sim_for, run_scenario
from spindlewatch.traces.trace import Trace

FS = 2500.0
TRAIN_SEEDS = (101,)
EVAL_SEEDS = (11, 12)
MACHINE = "examples/dmc850v.toml"
PLANT = "examples/dmc850v.plant.toml"


def machine_at(path: str, fs: float) -> MachineDescription:
    """The example machine with its trace rate set to ``fs`` [Hz]."""
    d = MachineDescription.load(path).to_dict()
    d["sample_rate_hz"] = fs
    return MachineDescription.from_dict(d)


def block_errors(trace: Trace, est: np.ndarray, axis: str) -> list[dict[str, Any]]:
    """A = RMS(est - ref) / RMS(ref) per benchmark block over its steady window."""
    assert trace.ref_force_n is not None
    ref = trace.ref_force_n[axis]
    out = []
    for blk in trace.meta["blocks"]:
        if "steady_start_s" not in blk:
            continue
        idx = np.flatnonzero((trace.time_s >= blk["steady_start_s"])
                             & (trace.time_s < blk["steady_stop_s"]))
        e = float(np.sqrt(np.mean((est[idx] - ref[idx]) ** 2)) / np.sqrt(np.mean(ref[idx] ** 2)))
        # amplitude-only error at the three disturbance harmonics (integer number of periods)
        per = trace.fs * 60.0 / blk["rpm"]
        k = int(idx.size // per)
        n = round(k * per)
        seg = idx[:n]
        bins = [0, k, k * int(blk["teeth"])]
        A = np.abs(np.fft.rfft(ref[seg]))[bins]
        B = np.abs(np.fft.rfft(est[seg]))[bins]
        ea = float(np.sqrt(np.sum((A - B) ** 2) / np.sum(A ** 2)))
        out.append({"rpm": blk["rpm"], "level": blk["level_n"], "err": e, "amp": ea})
    return out


def _chain(ident: Trace, machine: MachineDescription, true_tm: TwoMassParams | None = None,
           motor_inertia_kgm2: float | None = None, plant_damping: bool = False,
           calibration: list[Trace] | None = None) -> Any:
    """The main chain identified on the air cut; with ``true_tm`` its transfer stage gets the
    plant's TRUE split m_M / m_tot, f_z and d / k in the two-mass mode (the rest identified,
    regularisation as identified; with ``plant_damping`` the plant's own zeta instead): the
    floor of the chain's own two-mass estimator; with
    ``motor_inertia_kgm2`` (rotor + screw / i^2, data-sheet values) identification holds the
    split at it (transfer fit option ``motor_inertia_kgm2``)."""
    try:
        from spindlewatch.drive.estimate import estimate
        from spindlewatch.drive.identify import identify
    except ImportError as e:
        print(f"  main chain: not available ({e})")
        return None
    opts = {} if motor_inertia_kgm2 is None else {
        "transfer": {"motor_inertia_kgm2": motor_inertia_kgm2}}
    res = identify(ident, machine, options=opts)
    model = res.model
    if calibration is not None:
        from spindlewatch.drive.calibrate import calibrate

        cal = calibrate(model, calibration, machine)
        model = cal.model
        print(f"  chain calibrated on the training runs (known force): X/transfer "
              f"{cal.axes['x'].note()}")
    elif true_tm is None:
        what = "identified" if motor_inertia_kgm2 is None else \
            f"identified, motor inertia {motor_inertia_kgm2:g} kg m^2 given"
        print(f"  chain transfer stage ({what}): {model.axes['x'].effects['transfer']}")
        for n in res.report.notes():
            if n.startswith("X/transfer") and "transmission" in n:
                print(f"    {n}")
    else:
        ax = model.axes["x"]
        tp = ax.effects["transfer"]
        tp = replace(tp, antiresonance_hz=true_tm.antiresonance_hz,
                     motor_share=true_tm.motor_mass_kg / (true_tm.motor_mass_kg
                                                          + true_tm.load_mass_kg),
                     tau_s=float(true_tm.tau_s), lookahead_samples=2)
        if plant_damping:
            # the plant's d / (2 sqrt(k m_M)) = tau w_z / 2 instead of the regularised zeta_r
            tp = replace(tp, zeta_z=float(true_tm.tau_s) * np.pi * true_tm.antiresonance_hz)
        model = replace(model, axes={**model.axes,
                                     "x": replace(ax, effects={**ax.effects, "transfer": tp})})
        print(f"  chain transfer stage (TRUE two-mass): {tp}")

    def run(tr: Trace, periodic: PeriodicOptions | None = None) -> dict[str, np.ndarray]:
        return dict(estimate(tr, machine, model, periodic=periodic).force_n)

    return run


def true_two_mass(machine: MachineDescription, plant: PlantParams, axis: str) -> TwoMassParams:
    """The plant's own two-mass parameters in the estimator's load-side force units:
    m_M = k_F J r (J = J_m + J_s / i^2, r = 2 pi i / p [rad/m]), m_L, w_z = sqrt(k / m_M),
    tau = d / k with d = 2 zeta sqrt(k m_M m_L / (m_M + m_L)) (simulate.plant_params.Mechanics)."""
    cfg = machine.axes[axis]
    mech = plant.axes[axis].mechanics
    r = 2.0 * np.pi * cfg.gear_ratio / (cfg.screw_lead_mm * 1e-3)
    J = mech.motor_inertia_kgm2 + mech.screw_inertia_kgm2 / cfg.gear_ratio ** 2
    m_m = cfg.force_per_torque * J * r
    k = mech.stiffness_n_per_um * 1e6
    m_red = m_m * mech.load_mass_kg / (m_m + mech.load_mass_kg)
    d = 2.0 * mech.damping_ratio * np.sqrt(k * m_red)
    return TwoMassParams(m_m, mech.load_mass_kg, float(np.sqrt(k / m_m) / (2 * np.pi)), d / k)


def _deriv8(x: np.ndarray, fs: float) -> np.ndarray:
    """d/dt by the 9-point central difference (edges: np.gradient) [units of x per s]."""
    c = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
    out = np.gradient(x, 1.0 / fs)
    out[4:-4] = np.convolve(x, c[::-1], mode="valid") * fs
    return np.asarray(out, np.float64)


def truth_floor(machine: MachineDescription, plant: PlantParams, seed: int, axis: str,
                opts: dict[str, Any]) -> np.ndarray:
    """Force on the tool [N] from the simulator's TRUE states of the same run, sampled at FS:
    F_drive = k_F (tau - tau_fric,M - tau_fric,L - tau_cog - tau_screw - J alpha) - m_L a_L,
    alpha and a_L by the 9-point (8th-order) central difference of the true motor and load speeds
    (gain error (wT)^8/630: 0.2 % at 400 Hz, where np.gradient's sin(wT)/(wT) loses 16 %). What
    an estimator with perfect knowledge of every parameter AND every state reaches at FS."""
    fs_sim = fs_sim_for(FS)
    prog = build_program("dolen-benchmark", machine, seed, fs_sim, plant=plant, fs_out=FS,
                         **opts)
    smp = prog.samples
    i = ("x", "y", "z").index(axis)
    forces = {a: smp.force_n[:, k] for k, a in enumerate(("x", "y", "z")) if a in machine.axes}
    o = simulate_axes({axis: smp.path.pos_mm[:, i]}, forces, fs_sim, machine, plant, fs_out=FS,
                      seed=seed)[axis]
    tr = o.truth
    cfg = machine.axes[axis]
    mech = plant.axes[axis].mechanics
    J = mech.motor_inertia_kgm2 + mech.screw_inertia_kgm2 / cfg.gear_ratio ** 2
    alpha = _deriv8(tr["motor_speed_rad_s"], FS)
    a_load = _deriv8(tr["load_vel_mm_s"] * 1e-3, FS)
    tau = tr["torque_nm"] - tr["friction_motor_nm"] - tr["friction_load_nm"] \
        - tr["gravity_nm"] - tr["cogging_nm"] - tr["screw_ripple_nm"] - J * alpha
    return np.asarray(cfg.tool_force_sign * (tau * cfg.force_per_torque
                                             - mech.load_mass_kg * a_load), np.float64)


def floor_audit(machine: MachineDescription, plant: PlantParams, seed: int, axis: str,
                opts: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """Audit of floor 2 on the plant recorded at EVERY integration step (h = 1/(fs_sim n_sub),
    20 kHz), per block A = RMS(F^ - F)/RMS(F) over the steady window, for

    - "identity": F = s (k_F (tau_used - T_fm - T_cog - T_scr - J alpha) - F_f - m_L a_L) with
      the exact per-step accelerations of the integrator (alpha = (w[j+1] - w[j]) / h) and the
      torque that acts in the step: zero to rounding (the equation of motion holds exactly);
    - "exact accelerations, point-sampled at FS": the same, taken at the FS instants: zero too,
      so what floor 2 loses is only the differentiation of FS-sampled speeds;
    - "8th-order differences at FS (floor 2)": the benchmark's floor 2 (torque recorded at the
      start of the step, one step before the current loop's update, as the trace has it);
    - "800 Hz anti-alias on every signal": seed 001's DAQ (Appendix: all signals, the force
      too, 6th-order Butterworth at 800 Hz, then 2.5 kHz sampling), a causal filter at 20 kHz on
      torque, speeds, frictions, ripple AND the reference force, then floor 2's differences.
    """
    from scipy.signal import butter, sosfilt

    from spindlewatch.simulate import plant_kernel as kn
    from spindlewatch.simulate.plant_pack import clocks, pack

    fs_sim = fs_sim_for(FS)
    prog = build_program("dolen-benchmark", machine, seed, fs_sim, plant=plant, fs_out=FS,
                         **opts)
    smp = prog.samples
    i = ("x", "y", "z").index(axis)
    cfg, ap = machine.axes[axis], plant.axes[axis]
    ck = clocks(fs_sim, plant.max_step_s, ap)
    pk = pack(axis, ap, cfg, ck)
    n = smp.path.t.shape[0]
    f_tool = np.ascontiguousarray(smp.force_n[:, i])
    steps = np.arange(n * ck.n_sub, dtype=np.int64)
    rec = kn.simulate_axis_kernel(np.ascontiguousarray(smp.path.pos_mm[:, i]) * 1e-3,
                                  cfg.tool_force_sign * f_tool, np.zeros(n), np.zeros(n), pk.p,
                                  pk.cog, pk.scr, pk.posf, pk.pitch, pk.enc, ck.n_sub,
                                  ck.n_speed, ck.n_pos, steps)
    f_step = fs_sim * ck.n_sub
    mech = ap.mechanics
    J = mech.motor_inertia_kgm2 + mech.screw_inertia_kgm2 / cfg.gear_ratio ** 2
    m, kF, sgn = mech.load_mass_kg, cfg.force_per_torque, cfg.tool_force_sign
    tau, w, v = rec[:, kn.CH_TAU], rec[:, kn.CH_W], rec[:, kn.CH_V]
    other = rec[:, kn.CH_TFM] + rec[:, kn.CH_COG] + rec[:, kn.CH_SCR]
    ff = rec[:, kn.CH_FF]
    ref = np.repeat(f_tool, ck.n_sub)
    del rec

    def force(tq: np.ndarray, ot: np.ndarray, al: np.ndarray, fr: np.ndarray,
              al_l: np.ndarray) -> np.ndarray:
        return np.asarray(sgn * ((tq - ot - J * al) * kF - fr - m * al_l), np.float64)

    def step_diff(x: np.ndarray) -> np.ndarray:
        d = np.empty_like(x)
        d[:-1] = np.diff(x) * f_step
        d[-1] = d[-2]
        return d

    tau_used = np.append(tau[1:], tau[-1])  # semi-implicit Euler: the updated torque acts
    alpha, a_l = step_diff(w), step_diff(v)
    dec = round(f_step / FS)
    sl = slice(0, None, dec)
    t_step = np.arange(steps.size) / f_step
    sos = butter(6, 800.0, fs=f_step, output="sos")

    def aa(x: np.ndarray) -> np.ndarray:
        return np.asarray(sosfilt(sos, x), np.float64)

    variants = {
        "identity": (force(tau_used, other, alpha, ff, a_l), ref, t_step),
        "exact accelerations, point-sampled at FS": (
            force(tau_used[sl], other[sl], alpha[sl], ff[sl], a_l[sl]), ref[sl], t_step[sl]),
        "8th-order differences at FS (floor 2)": (
            force(tau[sl], other[sl], _deriv8(w[sl], FS), ff[sl], _deriv8(v[sl], FS)), ref[sl],
            t_step[sl]),
        "800 Hz anti-alias on every signal": (
            force(aa(tau)[sl], aa(other)[sl], _deriv8(aa(w)[sl], FS), aa(ff)[sl],
                  _deriv8(aa(v)[sl], FS)), aa(ref)[sl], t_step[sl]),
        "800 Hz anti-alias, torque as it acts": (
            force(aa(tau_used)[sl], aa(other)[sl], _deriv8(aa(w)[sl], FS), aa(ff)[sl],
                  _deriv8(aa(v)[sl], FS)), aa(ref)[sl], t_step[sl]),
    }
    out: dict[str, list[dict[str, Any]]] = {}
    for name, (est, rf, t) in variants.items():
        rows = []
        for blk in prog.meta["blocks"]:
            if "steady_start_s" not in blk:
                continue
            idx = (t >= blk["steady_start_s"]) & (t < blk["steady_stop_s"])
            e = float(np.sqrt(np.mean((est[idx] - rf[idx]) ** 2) / np.mean(rf[idx] ** 2)))
            rows.append({"rpm": blk["rpm"], "level": blk["level_n"], "err": e, "amp": e})
        out[name] = rows
    return out


def chain_two_mass(ident: Trace, machine: MachineDescription, axis: str) -> tuple[Any, Any]:
    """Seed 001's harmonic (RDFT) network with parameters from the AIR CUT only: the chain's
    friction/inertia (``feed_params_from_model``) and a two-mass model from the same air cut
    (``two_mass_from_air_cut``, split beta from the chain's transfer stage)."""
    from spindlewatch.drive.estimate import estimate
    from spindlewatch.drive.feed_model import feed_params_from_model
    from spindlewatch.drive.identify import identify
    from spindlewatch.drive.two_mass import two_mass_from_air_cut

    model = identify(ident, machine).model
    c = estimate(ident, machine, model, components=True, stalled=None).components[axis]
    cfg = machine.axes[axis]
    fm = cfg.force_per_torque * (c["process"] + c["transfer"] + c["inertia"])
    moving = np.abs(np.gradient(ident.axes[axis].pos_set_mm)) > 0
    beta = model.axes[axis].effects["transfer"].setpoint_share
    tm = two_mass_from_air_cut(fm, ident.axes[axis].pos_mm, moving, ident.fs, beta)
    return feed_params_from_model(model, machine), {axis: tm}


def _summary(name: str, rows: list[dict[str, Any]]) -> float:
    errs = np.array([r["err"] for r in rows])
    amps = np.array([r["amp"] for r in rows])
    by_level = {lv: np.mean([r["err"] for r in rows if r["level"] == lv])
                for lv in sorted({r["level"] for r in rows})}
    lv = ", ".join(f"{k / 1000:g} kN {100 * v:.2f} %" for k, v in by_level.items())
    print(f"  {name:<22} time-domain mean {100 * errs.mean():6.2f} % (median "
          f"{100 * np.median(errs):.2f} %; {lv}); harmonic amplitudes mean "
          f"{100 * amps.mean():.2f} %")
    return float(errs.mean())


def stiff_plant(plant: PlantParams, factor: float = 100.0) -> PlantParams:
    """The plant with every axis' transmission ``factor`` times stiffer (a rigid drive, the
    model seed 001's simulated feed drive uses: eq. 4 has no compliance)."""
    axes = {a: replace(ap, mechanics=replace(
        ap.mechanics, stiffness_n_per_um=ap.mechanics.stiffness_n_per_um * factor))
        for a, ap in plant.axes.items()}
    return replace(plant, axes=axes, name=plant.name + f"-stiff{factor:g}",
                   max_step_s=plant.max_step_s / np.sqrt(factor) * 2.0)


def main() -> None:
    plant = load_plant(PLANT)
    if os.environ.get("BENCH_DOLEN_DAQ") == "1":  # seed 001's DAQ on every run of the machine
        from spindlewatch.simulate.plant_params import Daq

        plant = replace(plant, daq=Daq(antialias_hz=800.0, order=6), name=plant.name + "-daq800")
    variant = os.environ.get("BENCH_DOLEN_PLANT", "both")
    if variant in ("both", "example"):
        print(f"--- plant {plant.name} (two-mass transmission as in the example TOML)")
        run(plant)
    if variant in ("both", "stiff"):
        sp = stiff_plant(plant)
        print(f"--- plant {sp.name} (rigid drive, as seed 001's simulated feed drive)")
        run(sp)


def run(plant: PlantParams) -> None:
    t0 = time.perf_counter()
    machine = machine_at(MACHINE, FS)
    axis = "x"
    quick = os.environ.get("BENCH_QUICK") == "1"
    opts: dict[str, Any] = {"rpms": [600.0, 2400.0, 4800.0]} if quick else {}
    train = [run_scenario("dolen-benchmark", machine, plant, s, fs_out=FS, **opts)
             for s in TRAIN_SEEDS]
    light = [run_scenario("dolen-benchmark", machine, plant, s, fs_out=FS, levels_n=[1000.0],
                          **opts) for s in TRAIN_SEEDS]
    p_obs = fit_feed_params(light, machine, load_coupling=False, axes=[axis])
    p_est = fit_feed_params(train, machine, axes=[axis])
    # two-mass extension: DC part fitted below 5 Hz (rigid there), compliance from the phasors
    p_dc = fit_feed_params(train, machine, axes=[axis], lowpass_hz=5.0)
    # compliance fitted on all training levels (the light runs alone gave a degenerate fit,
    # m_M -> 1 kg, 43 % instead of 24 % in the quick run)
    banks = [segment_banks(tr, teeth=int(tr.meta["teeth"])) for tr in train]
    tm = {axis: fit_two_mass(train, machine, axis, banks, p_est[axis].mass_kg)}
    print(f"  fitted (observer): {p_obs[axis]}")
    print(f"  fitted (estimator): {p_est[axis]}")
    print(f"  fitted (two-mass): {tm[axis]}, DC part {p_dc[axis]}")
    chain = chain_cal = chain_true = chain_true_d = chain_js = None
    ct: Any = None
    tm_true = {axis: true_two_mass(machine, plant, axis)}
    print(f"  true two-mass (plant): {tm_true[axis]}")
    if os.environ.get("BENCH_NO_CHAIN") != "1":
        ident_seed = int(os.environ.get("BENCH_DOLEN_IDENT_SEED", "202"))
        print(f"  identification air cut: seed {ident_seed}")
        ident = run_scenario("identification", machine, plant, ident_seed, fs_out=FS)
        chain = _chain(ident, machine)
        chain_cal = _chain(ident, machine, calibration=train)
        chain_true = _chain(ident, machine, tm_true[axis])
        chain_true_d = _chain(ident, machine, tm_true[axis], plant_damping=True)
        mech = plant.axes[axis].mechanics
        j_m = mech.motor_inertia_kgm2 + mech.screw_inertia_kgm2 / machine.axes[axis].gear_ratio ** 2
        chain_js = _chain(ident, machine, motor_inertia_kgm2=j_m)
        try:
            ct = chain_two_mass(ident, machine, axis)
            print(f"  two-mass from the air cut (chain): {ct[1][axis]}")
        except ValueError as e:
            print(f"  two-mass from the air cut: {e}")
    rows: dict[str, list[dict[str, Any]]] = {"observer (seed 001)": [],
                                             "Dolen estimator": [], "Dolen + two-mass": [],
                                             "+ actual-speed friction": [], "main chain": [],
                                             "chain + periodic (z)": [],
                                             "chain + periodic (det.)": [],
                                             "chain, calibrated": [],
                                             "calibrated + per. (z)": [],
                                             "calibrated + per. (det.)": [],
                                             "chain, J_m from data sheet": [],
                                             "chain, TRUE two-mass": [],
                                             "chain, TRUE incl. zeta": [],
                                             "TRUE incl. zeta + per.": [],
                                             "air-cut params, RDFT 2-mass": [],
                                             "floor: TRUE two-mass": [],
                                             "floor: TRUE states": [],
                                             "floor 2 + periodic": []}
    audit: dict[str, list[dict[str, Any]]] = {}
    for s in EVAL_SEEDS:
        tr = run_scenario("dolen-benchmark", machine, plant, s, fs_out=FS, **opts)
        rows["observer (seed 001)"] += block_errors(
            tr, estimate_observer(tr, machine, p_obs)[axis], axis)
        est = estimate_dolen(tr, machine, p_est, teeth=int(tr.meta["teeth"]))
        rows["Dolen estimator"] += block_errors(tr, est[axis], axis)
        est2 = estimate_dolen(tr, machine, p_dc, teeth=int(tr.meta["teeth"]), compliance=tm)
        rows["Dolen + two-mass"] += block_errors(tr, est2[axis], axis)
        est3 = estimate_dolen(tr, machine, p_dc, teeth=int(tr.meta["teeth"]), compliance=tm,
                              friction_speed="actual")
        rows["+ actual-speed friction"] += block_errors(tr, est3[axis], axis)
        z = PeriodicOptions(teeth=int(tr.meta["teeth"]))
        if chain is not None:
            rows["main chain"] += block_errors(tr, chain(tr)[axis], axis)
            rows["chain + periodic (z)"] += block_errors(tr, chain(tr, z)[axis], axis)
            rows["chain + periodic (det.)"] += block_errors(tr, chain(tr, PeriodicOptions())[axis],
                                                            axis)
        if chain_cal is not None:
            rows["chain, calibrated"] += block_errors(tr, chain_cal(tr)[axis], axis)
            rows["calibrated + per. (z)"] += block_errors(tr, chain_cal(tr, z)[axis], axis)
            rows["calibrated + per. (det.)"] += block_errors(
                tr, chain_cal(tr, PeriodicOptions())[axis], axis)
        if chain_js is not None:
            rows["chain, J_m from data sheet"] += block_errors(tr, chain_js(tr)[axis], axis)
        if chain_true is not None:
            rows["chain, TRUE two-mass"] += block_errors(tr, chain_true(tr)[axis], axis)
        if chain_true_d is not None:
            rows["chain, TRUE incl. zeta"] += block_errors(tr, chain_true_d(tr)[axis], axis)
            rows["TRUE incl. zeta + per."] += block_errors(tr, chain_true_d(tr, z)[axis], axis)
        if ct is not None:
            est5 = estimate_dolen(tr, machine, ct[0], teeth=int(tr.meta["teeth"]),
                                  compliance=ct[1])
            rows["air-cut params, RDFT 2-mass"] += block_errors(tr, est5[axis], axis)
        # floors: (1) the exact per-harmonic inverse of the plant's own linear two-mass model
        # applied to the MEASURED signals (torque, load position); (2) every true state
        est4 = estimate_dolen(tr, machine, p_dc, teeth=int(tr.meta["teeth"]), compliance=tm_true)
        rows["floor: TRUE two-mass"] += block_errors(tr, est4[axis], axis)
        if os.environ.get("BENCH_NO_FLOOR") != "1":
            f2 = truth_floor(machine, plant, s, axis, opts)
            rows["floor: TRUE states"] += block_errors(tr, f2, axis)
            # the same through the periodic stage's projection (true states: no FIR to replace)
            rows["floor 2 + periodic"] += block_errors(
                tr, periodic_force(f2, np.zeros(tr.n), tr.spindle_rpm, FS, z), axis)
            if s == EVAL_SEEDS[0] and os.environ.get("BENCH_NO_AUDIT") != "1":
                for name, r in floor_audit(machine, plant, s, axis, opts).items():
                    audit.setdefault(name, []).extend(r)
    print(f"  {FS:g} Hz, seeds {EVAL_SEEDS}, {len(rows['Dolen estimator'])} blocks; "
          "paper: estimator 3.29 %, observer 8.14 %; bar (chain) <= 2 %")
    for name, r in rows.items():
        if r:
            _summary(name, r)
    print("  per spindle speed (mean over levels and seeds), "
          + " / ".join(k for k in rows if rows[k]) + " [%]:")
    for rpm in sorted({r["rpm"] for r in rows["Dolen estimator"]}):
        vals = [np.mean([r["err"] for r in rows[k] if r["rpm"] == rpm]) * 100
                for k in rows if rows[k]]
        print(f"    {rpm:6.0f} 1/min (tooth {rpm / 60 * 4:5.0f} Hz): "
              + " / ".join(f"{v:6.2f}" for v in vals))
    if audit:
        print(f"  floor-2 audit (seed {EVAL_SEEDS[0]}, plant recorded at every integration step; "
              "per spindle speed [%]):")
        for name, r in audit.items():
            per = " / ".join(f"{np.mean([q['err'] for q in r if q['rpm'] == rpm]) * 100:.2f}"
                             for rpm in sorted({q["rpm"] for q in r}))
            print(f"    {name:<44} mean {100 * np.mean([q['err'] for q in r]):6.2f} %  ({per})")
    print(f"  ({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
