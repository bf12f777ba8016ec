"""Recordings read back into arrays: `rac sim --csv`'s file equals `simulate`'s arrays,
and a real controller's MCAP recording equals what the independent `mcap` reader decodes
from the same file."""

import json
import subprocess

import numpy as np
import pytest

import udq_rac
from conftest import module


def test_a_csv_time_series_reads_back_as_simulate_gives_it(root, binary, tmp_path):
    scenario = root / "configs/scenarios/paper_mismatch.toml"
    csv = tmp_path / "run.csv"
    subprocess.run([binary("rac"), "sim", "--scenario", scenario, "--csv", csv], check=True,
                   capture_output=True, timeout=300)
    r, run = udq_rac.read_recording(csv), udq_rac.simulate(scenario)
    assert r["columns"] == "tracking" and r["joints"] == run["joints"]
    for key in ("t", "state_sequence", "desired", "actual", "pose_error", "velocity_error", "q", "qd", "tau", "saturated"):
        np.testing.assert_array_equal(r[key], run[key], err_msg=key)
    assert "desired_twist" not in r  # not in a CSV file


def test_an_mcap_recording_reads_back_as_the_mcap_reader_decodes_it(running_system):
    mcap_reader = module("mcap.reader")
    assert running_system.finish() == 0, running_system.log(1)
    r = udq_rac.read_recording(running_system.mcap)
    assert r["columns"] == "tracking" and len(r["joints"]) == 7 and r["truncated"] is None
    assert r["metadata"]["scenario"].endswith("paper.toml")
    assert len(r["t"]) > 700 and r["times_ns"].shape == (len(r["t"]), 4)
    assert any(kind for _, kind, _ in r["events"])
    with open(running_system.mcap, "rb") as f:
        messages = [json.loads(m.data) for _, _, m in mcap_reader.make_reader(f).iter_messages(topics=["/joint_states"])]
    assert len(messages) == len(r["t"])
    np.testing.assert_array_equal(r["q"], np.array([m["position"] for m in messages]))
    np.testing.assert_array_equal(r["qd"], np.array([m["velocity"] for m in messages]))
    assert [m["name"] for m in messages[:1]] == [r["joints"]]


def test_a_file_that_is_no_recording_is_refused_by_name(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not mcap")
    with pytest.raises(udq_rac.RunError, match="bad.mcap"):
        udq_rac.read_recording(bad)
