"""Effects registered by another room load from a model file without importing that room first
(entry point group ``spindlewatch.drive_effects``, drive/registry.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from spindlewatch.diagnosis.effects.thermal import ThermalDriftParams
from spindlewatch.drive.effects.friction import FrictionParams
from spindlewatch.drive.model import AxisModel, DriveModel


def test_model_with_a_diagnosis_effect_loads_in_a_fresh_interpreter(tmp_path: Path) -> None:
    drift = ThermalDriftParams(coulomb_drift_nm=0.25, viscous_drift_nm_s_per_mm=0.0,
                               time_constant_s=600.0, t0_s=0.0, t_end_s=200.0)
    model = DriveModel(axes={"x": AxisModel({"friction": FrictionParams(coulomb_nm=0.5),
                                             "thermal_drift": drift})},
                       fs_hz=250.0, trace_sha256="0" * 64)
    path = tmp_path / "model.json"
    model.save(path)
    probe = (
        "import sys\n"
        "from spindlewatch.drive.model import DriveModel\n"
        "assert 'spindlewatch.diagnosis' not in sys.modules\n"
        f"m = DriveModel.load({str(path)!r})\n"
        "e = m.axes['x'].effects['thermal_drift']\n"
        "print(type(e).__name__, e.coulomb_drift_nm, e.time_constant_s)\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=False, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["ThermalDriftParams", "0.25", "600.0"]


def test_an_effect_nobody_provides_names_the_entry_point_group() -> None:
    d = DriveModel(axes={"x": AxisModel({"friction": FrictionParams(coulomb_nm=0.5)})}, fs_hz=250.0,
                   trace_sha256="0" * 64).to_dict()
    d["axes"]["x"]["chain"].append({"name": "no_such_effect", "params": {}})
    try:
        DriveModel.from_dict(d)
    except ValueError as e:
        assert "no_such_effect" in str(e) and "spindlewatch.drive_effects" in str(e)
    else:
        raise AssertionError("an unknown effect loaded")
