"""The process force acts as written: first-order hold between the simulator's input samples.

Independent truth: Newton's law on the simulator's own TRUE states. An estimator handed every
true state and parameter, F = s (k_F (tau - T_fric,M - T_fric,L - T_g - T_cog - T_scr
- J alpha) - m_L a_L) with alpha, a_L by the 9-point central difference of the recorded
2.5 kHz speeds (gain error (wT)^8/630: 0.2 % at 400 Hz), must reproduce the reference force the
trace carries. With the force held constant over each 100 us input sample (zero-order hold) it
acted T_s/2 = 50 us after the sample written as the reference: 4.4 / 9.9 % error on the 2400 /
4800 1/min blocks (+1.3 % apparent inertia, +4 deg at 320 Hz); interpolated, 0.6 / 1.3 %.
Bound 2 %: what is left is the differentiation of point-sampled speeds (friction switching at
reversals aliases), growing with the tooth frequency."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from spindlewatch.machine import MachineDescription
from spindlewatch.simulate.plant import load_plant, simulate_axes
from spindlewatch.simulate.scenarios import build_program, fs_sim_for

ROOT = Path(__file__).resolve().parents[2]
FS = 2500.0


def _deriv9(x: np.ndarray) -> np.ndarray:
    c = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
    out = np.gradient(x, 1.0 / FS)
    out[4:-4] = np.convolve(x, c[::-1], mode="valid") * FS
    return out


def test_true_state_force_balance_matches_the_reference() -> None:
    d = MachineDescription.load(ROOT / "examples/dmc850v.toml").to_dict()
    d["sample_rate_hz"] = FS
    machine = MachineDescription.from_dict(d)
    plant = load_plant(ROOT / "examples/dmc850v.plant.toml")
    # the transmission 100x stiffer (rigid below ~900 Hz, as seed 001's simulated feed drive)
    plant = replace(plant, axes={a: replace(ap, mechanics=replace(
        ap.mechanics, stiffness_n_per_um=ap.mechanics.stiffness_n_per_um * 100.0))
        for a, ap in plant.axes.items()}, max_step_s=plant.max_step_s / 5.0)
    fs_sim = fs_sim_for(FS)
    prog = build_program("dolen-benchmark", machine, 11, fs_sim, plant=plant, fs_out=FS,
                         rpms=[2400.0, 4800.0], levels_n=[3000.0])
    smp = prog.samples
    forces = {a: smp.force_n[:, k] for k, a in enumerate("xyz") if a in machine.axes}
    o = simulate_axes({"x": smp.path.pos_mm[:, 0]}, forces, fs_sim, machine, plant, fs_out=FS,
                      seed=11)["x"]
    tr, cfg, mech = o.truth, machine.axes["x"], plant.axes["x"].mechanics
    j = mech.motor_inertia_kgm2 + mech.screw_inertia_kgm2 / cfg.gear_ratio ** 2
    tau = (tr["torque_nm"] - tr["friction_motor_nm"] - tr["friction_load_nm"]
           - tr["gravity_nm"] - tr["cogging_nm"] - tr["screw_ripple_nm"]
           - j * _deriv9(tr["motor_speed_rad_s"]))
    est = cfg.tool_force_sign * (tau * cfg.force_per_torque
                                 - mech.load_mass_kg * _deriv9(tr["load_vel_mm_s"] * 1e-3))
    t = np.arange(est.size) / FS
    errs = []
    for blk in prog.meta["blocks"]:
        if "steady_start_s" not in blk:
            continue
        idx = (t >= blk["steady_start_s"]) & (t < blk["steady_stop_s"])
        ref = o.process_force_n[idx]
        errs.append(float(np.sqrt(np.mean((est[idx] - ref) ** 2) / np.mean(ref ** 2))))
    assert len(errs) == 2
    assert max(errs) < 0.02, errs
