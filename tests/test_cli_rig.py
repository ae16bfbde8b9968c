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
    "own_std_deg = 0.05": "own_std_deg = 0.08",
}


def test_robot_robot_simulates_the_rig(tmp_path: Path, capsys: Any) -> None:
    rig = _rig(tmp_path, **SOFT)
    argv = ["robot-robot", "--quick", "--json", "--out"]
    assert main([*argv, str(tmp_path / "rig"), "--rig", str(rig)]) == 0
    s = json.loads(capsys.readouterr().out)["settings"]
    assert s["spring_Nm_per_rad"] == 12.5 and s["control_period_s"] == 0.002
    assert s["sigma_deg"] == 0.08  # the rig's own_std_deg: the robots' sensing noise
    assert main([*argv, str(tmp_path / "plain")]) == 0
    d = json.loads(capsys.readouterr().out)["settings"]
    assert d["spring_Nm_per_rad"] == 17.2 and d["control_period_s"] == 0.001
    assert d["sigma_deg"] == 0.05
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
    assert s.robot_std_deg == 0.08  # the rig's own_std_deg: the robot's sensing noise
    assert s.soie.agent.inertia_kgm2 == 0.012
    assert s.soie.agent.coupling_stiffness_Nm_per_rad == 12.5
    assert s.hic == "sn"  # the flags still set what they set
    with pytest.raises(Seen):
        main(["human-robot", "--quick", "--out", str(tmp_path / "o"), "--hic", "map_max"])
    assert seen["settings"].hic == "map_max" and seen["settings"].spring_Nm_per_rad == 17.2


def _captured(monkeypatch: Any, module: Any, name: str, argv: list[str]) -> dict[str, Any]:
    """The keywords the CLI hands ``module.name`` for ``argv`` (the run itself skipped)."""
    seen: dict[str, Any] = {}

    class Seen(Exception):
        pass

    def capture(**kw: Any) -> Any:
        seen.update(kw)
        raise Seen

    monkeypatch.setattr(module, name, capture)
    with pytest.raises(Seen):
        main(argv)
    return seen


def test_robot_robot_hands_the_rig_to_the_simulation_and_the_flag_wins(
    tmp_path: Path, monkeypatch: Any
) -> None:
    import soie.experiments.robot_robot as rr

    rig = _rig(tmp_path, **SOFT)
    argv = ["robot-robot", "--quick", "--out", str(tmp_path / "o"), "--rig", str(rig)]
    kw = _captured(monkeypatch, rr, "run_robot_robot", argv)
    dyad = kw["dyad"]
    assert dyad.hi5.inertia_kgm2 == 0.012 and dyad.hi5.control_period_s == 0.002
    assert dyad.hi5.motor_max_torque_Nm == 9.5  # the simulated motor saturates there
    assert dyad.limits.max_torque_Nm == 9.5  # ... and the controllers' safety limit too
    assert dyad.spring_Nm_per_rad == 12.5 and kw["sigma_deg"] == 0.08
    assert kw["impedance_map"].lambda_max > 0
    # --sensing-std overlaps the rig's own_std_deg: the flag wins, the rest stays the rig's.
    kw = _captured(monkeypatch, rr, "run_robot_robot", [*argv, "--sensing-std", "0.2"])
    assert kw["sigma_deg"] == 0.2 and kw["dyad"].limits.max_torque_Nm == 9.5
    kw = _captured(monkeypatch, rr, "run_robot_robot", [*argv[:4], "--sensing-std", "0.2"])
    assert kw["sigma_deg"] == 0.2 and "dyad" not in kw  # without a rig: the flag alone
    assert "sigma_deg" not in _captured(monkeypatch, rr, "run_robot_robot", argv[:4])


def test_human_robot_sensing_std_flag_wins_over_the_rig(tmp_path: Path, monkeypatch: Any) -> None:
    import soie.experiments.human_robot as hr

    rig = _rig(tmp_path, **SOFT)
    argv = ["human-robot", "--quick", "--out", str(tmp_path / "o"), "--rig", str(rig)]
    s = _captured(monkeypatch, hr, "run_human_robot", argv)["settings"]
    assert s.robot_std_deg == 0.08
    s = _captured(monkeypatch, hr, "run_human_robot", [*argv, "--sensing-std", "0.3"])["settings"]
    assert s.robot_std_deg == 0.3  # the flag over the rig's own_std_deg
    assert s.hi5.inertia_kgm2 == 0.012 and s.hi5.control_period_s == 0.002  # still the rig's
    s = _captured(monkeypatch, hr, "run_human_robot", argv[:4])["settings"]
    assert s.robot_std_deg == 0.05 and s.hi5.inertia_kgm2 == 0.008  # no rig, no flag


@pytest.mark.parametrize("command", ["robot-robot", "human-robot"])
@pytest.mark.parametrize("std", ["-1", "nan", "200"])
def test_a_bad_sensing_std_is_one_line(tmp_path: Path, capsys: Any, command: str, std: str) -> None:
    assert main([command, "--quick", "--out", str(tmp_path / "o"), "--sensing-std", std]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--sensing-std" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", ["robot-robot", "human-robot"])
def test_a_bad_rig_is_one_line(tmp_path: Path, capsys: Any, command: str) -> None:
    rig = _rig(tmp_path, **{"inertia_kg_m2 = 0.008": 'inertia_kg_m2 = "heavy"'})
    assert main([command, "--quick", "--out", str(tmp_path / "o"), "--rig", str(rig)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "inertia_kg_m2" in err
    assert not (tmp_path / "o").exists()
