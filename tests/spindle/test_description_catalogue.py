"""The [spindle] section: default, validation messages, catalogue, stiffness derivation."""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest

from spindlewatch.machine import MachineDescription
from spindlewatch.spindle import bearing_stiffness as bs
from spindlewatch.spindle.catalogue import designations, load_catalogue, lookup
from spindlewatch.spindle.catalogue_estimate import CATALOGUE_PATH, rows
from spindlewatch.spindle.description import (
    DEFAULT_SPINDLE_PATH,
    SpindleDescription,
    SpindleDescriptionError,
)


def _raw() -> dict:  # type: ignore[type-arg]
    return tomllib.loads(DEFAULT_SPINDLE_PATH.read_text())["spindle"]


def test_default_is_the_paper_spindle(paper_spindle) -> None:  # type: ignore[no-untyped-def]
    assert [b.designation for b in paper_spindle.bearings] == ["71914 ACD/P4A"] * 4
    assert all(b.d_mm == 70 and b.D_mm == 100 and b.contact_angle_deg == 25
               for b in paper_spindle.bearings)
    assert [s.arrangement for s in paper_spindle.bearing_sets] == ["back_to_back"] * 2
    assert paper_spindle.bearings[0].position_m < 0.01   # front pair at the nose
    b = paper_spindle.bearings[0]
    # FAG 71914 medium: 250.6 N/um per pair -> 125.3 per bearing; radial x cot²(25°)/2 = 2.2995
    assert b.axial_stiffness_n_per_m == pytest.approx(125.3e6)
    assert b.radial_stiffness_n_per_m == pytest.approx(125.3e6 * 2.2995, rel=1e-4)
    assert SpindleDescription.from_dict(None).bearing_names == ("B1", "B2", "B3", "B4")


def test_radial_over_axial_ratio_from_ball_sum() -> None:
    """cot²(alpha)/2 against a direct sum of Z ball springs k_n n nᵀ (independent assembly)."""
    for alpha_deg in (15.0, 25.0, 40.0):
        a = math.radians(alpha_deg)
        psi = 2 * math.pi * np.arange(23) / 23
        n = np.stack([np.cos(a) * np.cos(psi), np.cos(a) * np.sin(psi),
                      np.full_like(psi, math.sin(a))], axis=1)
        K = n.T @ n  # k_n = 1
        assert K[0, 0] / K[2, 2] == pytest.approx(bs.radial_over_axial(alpha_deg), rel=1e-12)
    assert bs.radial_over_axial(25.0) == pytest.approx(2.30, abs=0.005)
    assert bs.radial_over_axial(15.0) == pytest.approx(6.96, abs=0.005)


def test_hertz_preload_scaling_matches_fag_classes() -> None:
    """k ∝ F0^(1/3): light->medium->heavy of the FAG 71914 stiffness within 10 % (catalogue
    values include contact-angle growth; DOMAIN.md §2)."""
    pre, ka = (234.0, 890.0, 1917.0), (151.6, 250.6, 342.8)
    for i in (0, 2):
        assert bs.scale_with_preload(ka[1], pre[1], pre[i]) == pytest.approx(ka[i], rel=0.10)
    spec = _raw()
    spec["bearings"][0]["preload_n"] = 1917.0
    sp = SpindleDescription.from_dict(spec)
    assert sp.bearings[0].axial_stiffness_n_per_m == pytest.approx(
        125.3e6 * (1917 / 890) ** (1 / 3), rel=1e-12)


def test_palmgren_consistent_with_fag_pair_stiffness() -> None:
    """Palmgren's formula with the estimated ball set gives the FAG pair stiffness within 10 %."""
    b = lookup("71914 ACD")
    assert b is not None
    k = bs.palmgren_axial_stiffness_n_per_m(890.0, b.n_balls, b.ball_diameter_mm, 25.0)
    assert 2 * k / 1e6 == pytest.approx(250.6, rel=0.10)


def test_catalogue_rows_reproducible_and_sourced() -> None:
    cat = load_catalogue()
    assert next(iter(cat.values())).designation == designations()[0]
    with open(CATALOGUE_PATH, encoding="utf-8") as f:
        n_lines = sum(1 for _ in f) - 1
    assert n_lines == len(rows()) == len(cat)
    for r, b in zip(rows(), cat.values(), strict=True):
        assert r["designation"] == b.designation and float(r["C_n"]) == b.C_n
        assert b.confirmed in ("yes", "partial", "no") and b.source
    for code in range(8, 21):
        for kind in ("ACD", "CD"):
            assert lookup(f"719{code:02d} {kind}/P4A") is not None
            assert lookup(f"70{code:02d} {kind.lower()}") is not None
    b = lookup("B71914-E-T-P4S")
    assert b is not None and b.C_n == 31500 and b.C0_n == 31000 and b.confirmed == "partial"
    assert lookup("6205-2RS") is None


def _ibc_rows() -> list:  # type: ignore[type-arg]
    return [b for b in load_catalogue().values() if b.designation.startswith("IBC ")]


def test_ibc_rows_are_the_printed_table_values() -> None:
    """IBC TI-I-5050.0/E 2.3: C, C0, Cu copied; the catalogue prints Cu = C0/27, which fixes the
    columns of the scrambled text copy (tolerance: Cu is printed to 1 N). Spot values re-typed
    from the table: 71914.E 26.8/26.5 kN, 7014.E 46.5/41.5 kN, 7016.E 59.5/55.0 kN."""
    ibc = _ibc_rows()
    assert len(ibc) == 33
    for b in ibc:
        assert b.Pu_n == pytest.approx(b.C0_n / 27.0, abs=1.0), b.designation
        assert b.confirmed == "partial" and "TI-I-5050.0/E" in b.source
        assert b.contact_angle_deg == (25.0 if b.designation.endswith(".E") else 15.0)
    for name, c, c0 in (("71914.E", 26800, 26500), ("7014.E", 46500, 41500),
                        ("7016.E", 59500, 55000), ("71914.C", 28500, 28000),
                        ("7014.C", 50500, 43500), ("7016.C", 62500, 58000)):
        b = lookup(f"ibc {name}/P4A")
        assert b is not None and (b.C_n, b.C0_n) == (c, c0)
    # same size, 15 deg rates higher than 25 deg in the table (radial rating ~ cos(alpha)^0.7)
    by_name = {b.designation: b for b in ibc}
    for n, b in by_name.items():
        if n.endswith(".C") and n[:-2] + ".E" in by_name:
            assert b.C_n > by_name[n[:-2] + ".E"].C_n


def test_estimated_rows_against_the_ibc_table() -> None:
    """The ACD/CD estimates (calibrated to FAG's 71914, 17.5 % above IBC's) against IBC's
    same-size table values: C and C0 8-33 % high (bar 0-35 %), and the size scaling of C
    relative to the 71914 within 8 % (bar 15 %; 7008.E, the smallest, is 11 % off)."""
    ref_est, ref_ibc = lookup("71914 ACD"), lookup("IBC 71914.E")
    assert ref_est is not None and ref_ibc is not None
    ibc = _ibc_rows()
    # the IBC table's 33 rows are in the catalogue (a loop over none would assert nothing)
    assert len(ibc) == 33, len(ibc)
    for b in ibc:
        code = b.designation[4:].split(".")[0]
        est = lookup(f"{code} {'ACD' if b.designation.endswith('.E') else 'CD'}")
        assert est is not None and est.d_mm == b.d_mm and est.D_mm == b.D_mm
        assert 1.0 < est.C_n / b.C_n < 1.35 and 1.0 < est.C0_n / b.C0_n < 1.35, b.designation
        scale = (est.C_n / ref_est.C_n) / (b.C_n / ref_ibc.C_n)
        assert scale == pytest.approx(1.0, abs=0.15), b.designation


def test_validation_reports_every_problem_with_key_path() -> None:
    spec = copy.deepcopy(_raw())
    spec["segments"][1]["bore_diameter_mm"] = 90.0
    spec["bearings"][2]["designation"] = "XYZ 123"
    spec["bearings"][3]["seat_mm"] = 9999.0
    spec["bearings"][1]["position_mm"] = 50.0
    spec["bearing_sets"][0]["arrangement"] = "o_arrangement"
    spec["pulley"]["belt_force_n"] = [1.0, 2.0]
    spec["colour"] = "red"
    spec["default_tool_length_mm"] = 40.0
    with pytest.raises(SpindleDescriptionError) as e:
        SpindleDescription.from_dict(spec)
    msg = "\n".join(e.value.problems)
    for expect in ("spindle.segments[1].bore_diameter_mm: 90 must be smaller",
                   "spindle.bearings[2].C_n: missing and designation 'XYZ 123' is not in the",
                   "spindle.bearings[3].seat_mm: 9999 mm lies beyond the shaft end",
                   "spindle.bearings[1]: give position_mm (load centre) or seat_mm",
                   "spindle.bearing_sets[0].arrangement: must be one of",
                   "spindle.pulley.belt_force_n: must be three numbers",
                   "spindle.colour: unknown key",
                   "spindle.default_tool_length_mm: 40 mm must exceed the tool holder length"):
        assert expect in msg, msg


def test_pairs_and_tandem_rules() -> None:
    spec = copy.deepcopy(_raw())
    spec["bearing_sets"] = [{"arrangement": "back_to_back", "bearings": ["B1", "B2", "B3"]},
                            {"arrangement": "tandem", "bearings": ["B4"]}]
    with pytest.raises(SpindleDescriptionError) as e:
        SpindleDescription.from_dict(spec)
    msg = "\n".join(e.value.problems)
    assert "a back_to_back pair has exactly 2 bearings, got 3" in msg
    assert "spindle.bearing_sets[1].direction: a tandem set needs direction" in msg
    spec["bearing_sets"] = [{"arrangement": "face_to_face", "bearings": ["B1", "B2"]},
                            {"arrangement": "floating", "bearings": ["B3", "B4"]}]
    sp = SpindleDescription.from_dict(spec)
    assert [b.axial_sign for b in sp.bearings] == [-1, 1, 0, 0]
    assert sp.bearings[3].axial_stiffness_n_per_m == 0.0


def test_machine_description_spindle_section_round_trip() -> None:
    data = {"sample_rate_hz": 250, "axes": {"x": {"screw_lead_mm": 10, "gear_ratio": 1,
                                                  "moves": "workpiece"}},
            "spindle": _raw()}
    m = MachineDescription.from_dict(data)
    sp = SpindleDescription.from_dict(m.spindle)
    assert sp.bearing_names == ("B1", "B2", "B3", "B4")


def test_seats_to_load_centres(paper_spindle) -> None:  # type: ignore[no-untyped-def]
    """a = (d + D)/4 tan(alpha) = 42.5 mm · tan 25° = 19.82 mm, outward in back-to-back pairs,
    inward face-to-face."""
    a = 42.5 * math.tan(math.radians(25.0))
    pos = [b.position_m * 1e3 for b in paper_spindle.bearings]
    assert np.allclose(pos, [23 - a, 39 + a, 262 - a, 278 + a], rtol=0, atol=1e-9)
    spec = copy.deepcopy(_raw())
    spec["bearing_sets"][1]["arrangement"] = "face_to_face"
    sp = SpindleDescription.from_dict(spec)
    assert np.allclose([b.position_m * 1e3 for b in sp.bearings][2:], [262 + a, 278 - a],
                       rtol=0, atol=1e-9)
