"""``soie session run --rig FILE``: the rig's device, EMG and safety settings; flags win."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from soie.cli import main
from soie.cli.session_commands import session_run_settings
from soie.rig import write_rig_template


def _rig(tmp_path: Path, **replace: str) -> Path:
    path = write_rig_template(tmp_path / "rig.toml")
    text = path.read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    path.write_text(text)
    return path


def _settings(argv: list[str]) -> dict[str, Any]:
    from soie.cli import build_parser

    args = build_parser().parse_args(["session", "run", "--store", "x", *argv])
    return session_run_settings(args)


def test_the_rig_reaches_the_session_and_flags_override_it(tmp_path: Path) -> None:
    rig = _rig(
        tmp_path,
        **{
            "max_torque_Nm = 15.38": "max_torque_Nm = 9.5",
            "control_period_s = 0.001": "control_period_s = 0.002",
            'udp_address = "udp://127.0.0.1:9870"': 'udp_address = "udp://10.0.0.2:5005"',
        },
    )
    d = _settings(["--participant", "P01", "--rig", str(rig)])
    assert d["device"] == "udp://10.0.0.2:5005"
    assert d["emg"] == "lsl:EMG" and d["emg_channels"] == ("FCR", "ECRL")
    assert d["limits"]["max_torque_Nm"] == 9.5 and d["period_s"] == 0.002
    d = _settings(
        [
            "--participant",
            "P01",
            "--rig",
            str(rig),
            "--device",
            "sim",
            "--emg",
            "lsl:Other",
            "--emg-channels",
            "2,3",
        ]
    )
    assert d["device"] == "sim" and d["emg"] == "lsl:Other" and d["emg_channels"] == (2, 3)
    assert _settings(["--participant", "P01"]) == {
        "device": "sim",
        "emg": None,
        "emg_channels": (0, 1),
        "limits": None,
        "period_s": 0.001,
    }


def test_a_session_runs_with_a_rig_file(tmp_path: Path, capsys: Any) -> None:
    rig = _rig(
        tmp_path,
        **{
            'udp_address = "udp://127.0.0.1:9870"': 'udp_address = ""',
            'stream = "EMG"': 'stream = ""',
        },
    )
    argv = ["session", "run", "--store", str(tmp_path / "s"), "--participant", "P01"]
    assert (
        main([*argv, "--rig", str(rig), "--quick", "--trials", "2", "--speed", "0", "--json"]) == 0
    )
    assert json.loads(capsys.readouterr().out)["completed_trials"] == 2


def test_a_bad_rig_is_one_line(tmp_path: Path, capsys: Any) -> None:
    rig = _rig(tmp_path, **{"max_torque_Nm = 15.38": 'max_torque_Nm = "a lot"'})
    argv = ["session", "run", "--store", str(tmp_path / "s"), "--participant", "P01"]
    assert main([*argv, "--rig", str(rig)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "max_torque_Nm" in err


def test_rt_and_the_sim_server_take_the_rig_and_flags_override_it(tmp_path: Path) -> None:
    from soie.cli import build_parser
    from soie.cli.device_commands import server_settings
    from soie.cli.sim_commands import rt_settings

    rig = _rig(
        tmp_path,
        **{
            "control_period_s = 0.001": "control_period_s = 0.002",
            "coupling_stiffness_Nm_per_rad = 17.32": "coupling_stiffness_Nm_per_rad = 12.5",
        },
    )
    p = build_parser()
    d = rt_settings(p.parse_args(["rt", "--rig", str(rig)]))
    assert d["device"] == "udp://127.0.0.1:9870" and d["period_s"] == 0.002
    d = rt_settings(p.parse_args(["rt", "--rig", str(rig), "--device", "sim", "--own-bias", "2"]))
    assert d["device"] == "sim" and d["own_bias_deg"] == 2.0
    s = server_settings(p.parse_args(["udp-sim-server", "--rig", str(rig)]))
    assert (s["host"], s["port"], s["period_s"]) == ("127.0.0.1", 9870, 0.002)
    assert s["spring_Nm_per_rad"] == 12.5
    s = server_settings(p.parse_args(["udp-sim-server", "--rig", str(rig), "--port", "0"]))
    assert s["port"] == 0
    assert server_settings(p.parse_args(["udp-sim-server", "--port", "5"])) == {
        "host": "127.0.0.1",
        "port": 5,
    }


def test_rt_with_a_rig_clips_the_commanded_torque_at_the_rig_limit(
    tmp_path: Path, monkeypatch: Any, capsys: Any
) -> None:
    import soie.device
    from soie.sim.hi5 import SimDevice

    written: list[float] = []

    class Recording(SimDevice):
        def write(self, torque_Nm: float) -> None:
            written.append(torque_Nm)
            super().write(torque_Nm)

    monkeypatch.setattr(soie.device, "open_device_url", lambda url, **kw: Recording())
    argv = ["rt", "--device", "sim", "--seconds", "0.3", "--json"]
    assert main(argv) == 0
    free = max(abs(u) for u in written)
    assert free > 0.01  # without the rig the controller asks for more than the limit below
    rig = _rig(tmp_path, **{"max_torque_Nm = 15.38": "max_torque_Nm = 0.002"})
    written.clear()
    assert main([*argv, "--rig", str(rig)]) == 0
    capsys.readouterr()
    assert max(abs(u) for u in written) == 0.002  # clipped at the rig's limit, not the Hi5's
