"""A human-human pair's EMG: four channels of one LSL stream, two per participant."""

from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np
import pytest

from soie._errors import InputError
from soie.analysis.emg import CalibrationProtocol
from soie.data.store import SessionStore
from soie.device.lsl import configure_lsl, liblsl_problem
from soie.session.pair_emg import parse_pair_channels

PROBLEM = liblsl_problem()
SID = "human-human-P01-P02"
SHORT = CalibrationProtocol(levels_Nm=(1.0, 2.0), hold_s=1.0, rest_s=0.2)  # 5.0 s
FS = 1000.0


def test_pair_channels() -> None:
    assert parse_pair_channels(None) == ((0, 1), (2, 3))
    assert parse_pair_channels("FCR1,ECRL1,4,5") == (("FCR1", "ECRL1"), (4, 5))
    for bad in ("0,1,2", "0,1,2,2", "0,,2,3"):
        with pytest.raises(InputError, match="four different channels"):
            parse_pair_channels(bad)


@pytest.mark.slow
@pytest.mark.skipif(PROBLEM is not None, reason=f"liblsl cannot load: {PROBLEM}")
def test_each_participant_gets_their_two_channels(tmp_path: Path) -> None:
    """Calibration of each from their channels, then one 20 s trial with both EMGs."""
    from soie.device.lsl_outlets import SimulatedEmgOutlet, synthetic_wrist_emg
    from soie.session.human_human import run_human_human_session

    configure_lsl(known_peers=["127.0.0.1"], resolve_scope="machine")
    name = f"soie-test-emg4-{uuid.uuid4().hex[:10]}"
    n = 60.0
    data = np.hstack([synthetic_wrist_emg(n, fs_hz=FS, seed=s) for s in (1, 2)])
    with SimulatedEmgOutlet(name, data, fs_hz=FS) as outlet:
        outlet.start()
        res = run_human_human_session(
            tmp_path,
            "P01",
            "P02",
            trials=1,
            emg=f"lsl:{name}",
            emg_channels=((2, 3), (0, 1)),  # partner 0 on channels 2, 3
            lsl_options={
                "calibration": SHORT,
                "marker_name": f"m-{name}",
                "state_name": f"s-{name}",
            },
        )
        t0 = outlet._t0
        sent = outlet.emg_mV.copy()
    assert res.stopped is None and res.recorded == [0]
    st = SessionStore(tmp_path)
    cals = st.calibrations(SID)
    assert [c["reason"] for c in cals] == ["first P01", "first P02"]
    assert t0 is not None
    for c, cols in zip(cals, ((2, 3), (0, 1)), strict=True):
        d = st.read_calibration_data(SID, c["version"])
        k = np.rint((d["lsl_time_s"].to_numpy() - t0) * FS).astype(int)
        assert len(d) > 4.5 * FS
        np.testing.assert_array_equal(d[["emg_flexor_mV", "emg_extensor_mV"]], sent[k][:, cols])
    emg = st.read_trial_emg(SID, 0)
    assert emg is not None and set(emg["partner"]) == {1, 2}
    for partner, cols in ((1, (2, 3)), (2, (0, 1))):
        e = emg[emg["partner"] == partner]
        assert len(e) > 19 * FS  # a 20 s trial at 1 kHz
        k = np.rint((e["lsl_time_s"].to_numpy() - t0) * FS).astype(int)
        np.testing.assert_array_equal(e[["emg_flexor_mV", "emg_extensor_mV"]], sent[k][:, cols])
    row = st.trial_table(SID).iloc[0]
    assert bool(row["flag_valid"])
    assert np.isfinite(row["emg_cocontraction_Nm_1"]) and np.isfinite(row["emg_cocontraction_Nm_2"])
