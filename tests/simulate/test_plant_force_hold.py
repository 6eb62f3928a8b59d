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

from benchmarks.bench_dolen import (
    FS,
    MACHINE,
    PLANT,
    block_errors,
    machine_at,
    stiff_plant,
    truth_floor,
)

from spindlewatch.simulate.plant import load_plant
from spindlewatch.simulate.scenarios import run_scenario


def test_true_state_force_balance_matches_the_reference() -> None:
    """The benchmark's own true-state estimator (``truth_floor``) against the trace's reference
    on the stiff plant (transmission 100x stiffer, rigid below ~900 Hz), 3 kN blocks."""
    machine = machine_at(MACHINE, FS)
    plant = stiff_plant(load_plant(PLANT))
    opts = {"rpms": [2400.0, 4800.0], "levels_n": [3000.0]}
    tr = run_scenario("dolen-benchmark", machine, plant, 11, fs_out=FS, **opts)
    rows = block_errors(tr, truth_floor(machine, plant, 11, "x", opts), "x")
    errs = [r["err"] for r in rows]
    assert len(errs) == 2
    assert max(errs) < 0.02, errs
