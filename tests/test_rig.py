"""The rig file: its template, its one-line errors, and ``--rig FILE`` with flags over it."""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

import soie.rig
from soie._errors import InputError
from soie.cli import main
from soie.params import paper_defaults
from soie.rig import RIG_TEMPLATE, Rig, load_rig, write_rig_template

FAST = ["--horizon", "2"]  # a short horizon keeps each optimisation quick
WITH_UNIT = 'coupling_stiffness_Nm_per_rad = "17.32 Nm/rad"'


def _optimize(capsys: pytest.CaptureFixture[str], *args: str) -> dict:
    assert main(["optimize", *FAST, *args, "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return json.loads(out)


def _rig(tmp_path: Path, replace: dict[str, str] | None = None, extra: str = "") -> Path:
    text = RIG_TEMPLATE
    for old, new in (replace or {}).items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "rig.toml"
    path.write_text(text + extra, encoding="utf-8")
    return path


def test_the_template_is_the_papers_hi5(tmp_path: Path) -> None:
    rig = load_rig(write_rig_template(tmp_path / "rig.toml"))
    assert rig.soie_params() == paper_defaults()
    assert rig.spring_Nm_per_rad == rig.coupling_stiffness_Nm_per_rad == 17.32
    assert rig.udp_address == "udp://127.0.0.1:9870" and rig.name == "hi5"
    assert rig.emg_stream == "EMG" and rig.emg_channels() == ("FCR", "ECRL")
    assert rig.noise_conditions() == {
        "SN": (0.0, 3.67),
        "SS": (0.0, 2.56),
        "NS": (7.01, 2.56),
        "NN": (7.01, 3.67),
    }
    assert math.isinf(rig.max_angle_rad) and rig.control_period_s == 0.001
    assert "sets BOTH the model's H" in RIG_TEMPLATE and "spring k" in RIG_TEMPLATE
    for section, keys in soie.rig._SCHEMA.items():  # every key is in the template
        assert f"[{section}]" in RIG_TEMPLATE
        for key in keys:
            assert f"{key} = " in RIG_TEMPLATE, key
    json.dumps(rig.to_dict(), allow_nan=True)  # plain values


def test_plain_values_build_the_devices_objects(tmp_path: Path) -> None:
    from soie.control.safety import SafetyLimits
    from soie.sim.hi5 import Hi5Params

    rig = load_rig(_rig(tmp_path, {"max_torque_Nm = 15.38": "max_torque_Nm = 5"}))
    assert SafetyLimits(**rig.safety_limits()).max_torque_Nm == 5.0
    hi5 = Hi5Params(**rig.hi5_params())
    assert hi5.motor_max_torque_Nm == 5.0 and hi5.inertia_kgm2 == rig.inertia_kg_m2


def test_rig_is_a_core_module() -> None:
    tree = ast.parse(Path(soie.rig.__file__).read_text(encoding="utf-8"))
    imported = {
        node.module
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("soie")
    }
    assert imported <= {"soie._errors", "soie._io", "soie._validate", "soie.params"}


def test_init_does_not_overwrite(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rig.toml"
    assert main(["rig", "init", "--out", str(out)]) == 0
    out.write_text("# mine\n")
    assert main(["rig", "init", "--out", str(out)]) == 2
    assert "exists: pass --force" in capsys.readouterr().err
    assert out.read_text() == "# mine\n"
    assert main(["rig", "init", "--out", str(out), "--force"]) == 0
    assert out.read_text() == RIG_TEMPLATE


@pytest.mark.parametrize(
    ("replace", "extra", "message"),
    [
        (
            {"inertia_kg_m2 = 0.008": "inertia_kgm2 = 0.008"},
            "",
            "[plant] inertia_kgm2: a rig file gives this in kg m^2 as inertia_kg_m2",
        ),
        (
            {"coupling_stiffness_Nm_per_rad = 17.32": "coupling_stiffness_Nm_per_deg = 0.3"},
            "",
            "[plant] coupling_stiffness_Nm_per_deg: a rig file gives this in Nm/rad as",
        ),
        (
            {
                "coupling_stiffness_Nm_per_rad = 17.32": WITH_UNIT,
            },
            "",
            "[plant] coupling_stiffness_Nm_per_rad must be a number in Nm/rad",
        ),
        (
            {"max_torque_Nm = 15.38": "max_torque_Nm = true"},
            "",
            "[limits] max_torque_Nm must be a number",
        ),
        ({"inertia_kg_m2 = 0.008\n": ""}, "", "[plant] inertia_kg_m2 (kg m^2) is missing"),
        ({"control_period_s = 0.001\n": ""}, "", "[control] control_period_s (s) is missing"),
        ({"inertia_kg_m2 = 0.008": "inertia_kg_m2 = -1"}, "", "[plant] inertia_kg_m2 must be > 0"),
        (
            {"partner_bias_deg = 0.0": "partner_bias_deg = 1e200"},
            "",
            "[noise] partner_bias_deg must be within -180..180 deg",
        ),
        (
            {"own_std_deg = 0.05": "own_std_deg = 200"},
            "",
            "[noise] own_std_deg must be within 0..180",
        ),
        ({"own_std_deg = 0.05": "own_std_deg = nan"}, "", "[noise] own_std_deg must be finite"),
        (
            {"record_period_s = 0.01": "record_period_s = 0.0015"},
            "",
            "record_period_s must be a whole multiple of control_period_s",
        ),
        (
            {'udp_address = "udp://127.0.0.1:9870"': 'udp_address = "tcp://host:1"'},
            "",
            "[control] udp_address must be udp://HOST:PORT",
        ),
        ({'flexor_channel = "FCR"': "flexor_channel = -1"}, "", "[emg] flexor_channel must be"),
        ({}, "\n[pump]\nrate = 1\n", "[pump] is not a section of a rig file"),
        ({}, "\n[plant]\n", "is not valid TOML"),  # a table declared twice
        ({"[rig]\n": 'colour = "red"\n[rig]\n'}, "", "colour = ... lies outside a section"),
        (
            {},
            "\n[conditions.XY]\nown_bias_deg = 1.0\n",
            "[conditions.XY] partner_bias_deg (deg) is missing",
        ),
        (
            {},
            "\n[conditions.XY]\nown_bias_rad = 1.0\npartner_bias_deg = 1.0\n",
            "[conditions.XY] own_bias_rad: a rig file gives this in deg as own_bias_deg",
        ),
        (
            {"[sensors]": "[sensors]\ntorque_sensor_rnage_Nm = 1"},
            "",
            "[sensors] torque_sensor_rnage_Nm is not a key of a rig file: did you mean",
        ),
    ],
)
def test_bad_rig_files_are_one_line_naming_the_key(
    tmp_path: Path, replace: dict[str, str], extra: str, message: str
) -> None:
    path = _rig(tmp_path, replace, extra)
    with pytest.raises(InputError) as info:
        load_rig(path)
    text = str(info.value)
    assert "\n" not in text and text.startswith("rig.toml"), text
    assert message in text, text


def test_a_missing_rig_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist: write one with `soie rig init`"):
        load_rig(tmp_path / "none.toml")


def test_rig_object_checks_its_values() -> None:
    with pytest.raises(InputError, match=r"\[plant\] inertia_kg_m2 must be > 0"):
        Rig(inertia_kg_m2=0.0)
    with pytest.raises(InputError, match=r"\[conditions.A\] own_bias_deg"):
        Rig(conditions=(("A", 500.0, 0.0),))


def test_optimize_with_a_rig_and_flags_over_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    template = write_rig_template(tmp_path / "paper.toml")
    assert _optimize(capsys, "--rig", str(template)) == _optimize(capsys)
    mine = _rig(
        tmp_path,
        {
            "coupling_stiffness_Nm_per_rad = 17.32": "coupling_stiffness_Nm_per_rad = 10.0",
            "inertia_kg_m2 = 0.008": "inertia_kg_m2 = 0.01",
            "own_bias_deg = 0.0\nown_std_deg": "own_bias_deg = 3.0\nown_std_deg",
        },
    )
    by_rig = _optimize(capsys, "--rig", str(mine))
    by_flags = _optimize(
        capsys, "--coupling-stiffness", "10", "--inertia", "0.01", "--own-bias", "3"
    )
    assert by_rig == by_flags and by_rig["own_bias_deg"] == 3.0
    assert by_rig["lambda"] != _optimize(capsys)["lambda"]
    # flags given explicitly win over the file, even when they equal the paper's defaults
    back = _optimize(
        capsys,
        "--rig",
        str(mine),
        "--coupling-stiffness",
        "17.32",
        "--inertia",
        "0.008",
        "--own-bias",
        "0",
    )
    assert back == _optimize(capsys)


def test_optimize_rig_in_a_subprocess(tmp_path: Path) -> None:
    rig = write_rig_template(tmp_path / "rig.toml")
    base = [sys.executable, "-m", "soie", "optimize", *FAST, "--json"]
    runs = [
        subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
        for cmd in (base, [*base, "--rig", str(rig)])
    ]
    for p in runs:
        assert p.returncode == 0 and p.stderr == "", p.stderr
    assert runs[0].stdout == runs[1].stdout  # byte for byte
    bad = _rig(tmp_path, {"partner_bias_deg = 0.0": "partner_bias_deg = 1e200"})
    p = subprocess.run(
        [*base, "--rig", str(bad)], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.startswith("soie: error: rig.toml: [noise] partner_bias_deg must be within")
    assert len(p.stderr.splitlines()) == 1


def test_rig_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rig = write_rig_template(tmp_path / "rig.toml")
    assert main(["rig", "check", str(rig), "--json"]) == 0
    values = json.loads(capsys.readouterr().out)
    assert values["coupling_stiffness_Nm_per_rad"] == 17.32
    assert values["max_angle_rad"] is None  # off (infinite), as JSON null
    assert values["conditions"]["NS"] == [7.01, 2.56]


def test_parameter_range_errors_name_the_rig_key(tmp_path: Path, monkeypatch) -> None:
    def refuse(**kw: float) -> None:
        raise InputError(f"inertia_kgm2 must be in [1e-05, 1000] kg m^2, got {kw['inertia_kgm2']}")

    monkeypatch.setattr(soie.rig, "AgentParams", refuse)  # as a tighter parameter check would
    with pytest.raises(InputError) as info:
        load_rig(_rig(tmp_path))
    assert (
        str(info.value)
        == "rig.toml: [plant] inertia_kg_m2 must be in [1e-05, 1000] kg m^2, got 0.008"
    )
