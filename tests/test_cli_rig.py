"""``--rig FILE`` on ``soie robot-robot`` and ``soie human-robot``: the rig's handles reach
the simulation, and a bad rig file is one line and exit status 2."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from soie.cli import main
from soie.rig import write_rig_template


def _rig(tmp_path: Path, **replace: str) -> Path:
    path = write_rig_template(tmp_path / "rig.toml")
    text = path.read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    path.write_text(text)
    return path


SOFT = {
    "coupling_stiffness_Nm_per_rad = 17.32": "coupling_stiffness_Nm_per_rad = 12.5",
    "control_period_s = 0.001": "control_period_s = 0.002",
    "inertia_kg_m2 = 0.008": "inertia_kg_m2 = 0.012",
    "max_torque_Nm = 15.38": "max_torque_Nm = 9.5",
}


def test_robot_robot_simulates_the_rig(tmp_path: Path, capsys: Any) -> None:
    rig = _rig(tmp_path, **SOFT)
    argv = ["robot-robot", "--quick", "--json", "--out"]
    assert main([*argv, str(tmp_path / "rig"), "--rig", str(rig)]) == 0
    s = json.loads(capsys.readouterr().out)["settings"]
    assert s["spring_Nm_per_rad"] == 12.5 and s["control_period_s"] == 0.002
    assert main([*argv, str(tmp_path / "plain")]) == 0
    d = json.loads(capsys.readouterr().out)["settings"]
    assert d["spring_Nm_per_rad"] == 17.2 and d["control_period_s"] == 0.001
    # the map is the rig's SOIE model (heavier handle, softer coupling): other lambdas
    assert s["lambda_max"] != d["lambda_max"]


def test_human_robot_takes_the_rig_settings(tmp_path: Path, monkeypatch: Any) -> None:
    import soie.experiments.human_robot as hr

    seen: dict[str, Any] = {}

    class Seen(Exception):
        pass

    def capture(**kw: Any) -> Any:
        seen.update(kw)
        raise Seen

    monkeypatch.setattr(hr, "run_human_robot", capture)
    rig = _rig(tmp_path, **SOFT)
    with pytest.raises(Seen):
        main(["human-robot", "--quick", "--out", str(tmp_path / "o"), "--rig", str(rig)])
    s = seen["settings"]
    assert s.spring_Nm_per_rad == 12.5 and s.hi5.control_period_s == 0.002
    assert s.hi5.inertia_kgm2 == 0.012 and s.hi5.motor_max_torque_Nm == 9.5
    assert s.soie.agent.inertia_kgm2 == 0.012
    assert s.soie.agent.coupling_stiffness_Nm_per_rad == 12.5
    assert s.hic == "sn"  # the flags still set what they set
    with pytest.raises(Seen):
        main(["human-robot", "--quick", "--out", str(tmp_path / "o"), "--hic", "map_max"])
    assert seen["settings"].hic == "map_max" and seen["settings"].spring_Nm_per_rad == 17.2


@pytest.mark.parametrize("command", ["robot-robot", "human-robot"])
def test_a_bad_rig_is_one_line(tmp_path: Path, capsys: Any, command: str) -> None:
    rig = _rig(tmp_path, **{"inertia_kg_m2 = 0.008": 'inertia_kg_m2 = "heavy"'})
    assert main([command, "--quick", "--out", str(tmp_path / "o"), "--rig", str(rig)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "inertia_kg_m2" in err
    assert not (tmp_path / "o").exists()
