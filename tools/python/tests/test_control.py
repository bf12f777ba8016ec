"""The control law from Python: `simulate` equal to `rac sim` to the last digit (the real
binary, its JSON and its CSV), with and without overrides; the `Controller` stepped from
Python reproduces the torques of the run; errors carry what `rac` prints."""

import json
import subprocess

import numpy as np
import pytest

import udq_rac


def rac_sim(binary, scenario, csv, *flags):
    out = subprocess.run([binary("rac"), "sim", "--scenario", scenario, "--csv", csv, *flags],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def csv_columns(path):
    with open(path) as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return names, data


@pytest.mark.parametrize("overrides,flags", [
    ({}, []),
    ({"integrator": "rk4", "physics_rate_hz": 1000.0}, ["--integrator", "rk4", "--physics-rate-hz", "1000"]),
])
def test_simulate_is_rac_sim_to_the_last_digit(root, binary, tmp_path, overrides, flags):
    scenario = str(root / "configs/scenarios/paper_mismatch.toml")
    printed = rac_sim(binary, scenario, tmp_path / "run.csv", *flags)
    run = udq_rac.simulate(scenario, **overrides)
    assert run["json"] == printed
    assert {"summary": run["summary"], "fault": run["fault"],
            "beyond_limits": run["beyond_limits"]} == json.loads(printed)

    names, data = csv_columns(tmp_path / "run.csv")
    n = len(run["joints"])
    assert names[:2] == ["t", "state_sequence"] and len(data) == len(run["t"]) == 4001
    ours = np.column_stack([
        run["t"], run["state_sequence"], run["desired"], run["actual"], run["pose_error"],
        run["velocity_error"], run["q"], run["qd"], run["tau"], run["saturated"],
    ])
    assert ours.shape == data.shape == (4001, 2 + 7 + 7 + 6 + 6 + 3 * n + 1)
    np.testing.assert_array_equal(ours, data)


def test_overrides_change_the_run_as_the_scenario_s_keys_would(root, tmp_path):
    base = root / "configs/scenarios/paper.toml"
    a = udq_rac.simulate(base, law="decoupled", kp=270.0, kv=8.0, duration=3.0)
    text = base.read_text().replace('law = "coupled"', 'law = "decoupled"')
    assert 'law = "decoupled"' in text
    scenario = tmp_path / "decoupled.toml"
    text = text.replace("kp = 190.0", "kp = 270.0").replace("kv = 6.0", "kv = 8.0")
    text = text.replace('urdf = "../robots/', f'urdf = "{root}/configs/robots/')
    assert "[run]" not in text
    scenario.write_text(text + "\n[run]\nduration = 3.0\n")
    b = udq_rac.simulate(scenario)
    assert len(a["t"]) == 601
    np.testing.assert_array_equal(a["tau"], b["tau"])
    assert a["summary"] == b["summary"]


def test_the_controller_stepped_from_python_gives_the_run_s_torques(root):
    scenario = root / "configs/scenarios/paper.toml"  # exact model: the controller sees the truth
    run = udq_rac.simulate(scenario, duration=2.0)
    c = udq_rac.Controller.from_scenario(scenario)
    assert c.dof == 7
    for k in range(0, len(run["t"]), 37):
        cmd = c.step(run["q"][k], run["qd"][k], float(run["t"][k]))
        np.testing.assert_array_equal(cmd["tau"], run["tau"][k])
        np.testing.assert_array_equal(cmd["pose_error"], run["pose_error"][k])
        assert cmd["saturated"] == run["saturated"][k]


def test_a_fault_latches_until_cleared(root):
    c = udq_rac.Controller.from_scenario(root / "configs/scenarios/paper.toml")
    q = np.zeros(7)
    # Joints counted from 1, as the URDF's names do (the third joint, index 2).
    with pytest.raises(udq_rac.FaultError, match="joint 3: measured position or velocity is not finite"):
        c.step(q, [0, 0, np.inf, 0, 0, 0, 0], 0.0)
    assert c.fault == "joint 3: measured position or velocity is not finite (q = 0, q̇ = inf)"
    with pytest.raises(udq_rac.FaultError, match="joint 3"):
        c.step(q, q, 0.005)  # latched: a good state does not clear it
    c.clear_fault()
    assert c.fault is None and np.isfinite(c.step(q, q, 0.005)["tau"]).all()


def test_errors_carry_what_rac_prints(root, binary, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((root / "configs/scenarios/paper.toml").read_text().replace("kp = 190.0", "kp = -1.0")
                   .replace('urdf = "../robots/', f'urdf = "{root}/configs/robots/'))
    out = subprocess.run([binary("rac"), "sim", "--scenario", bad], capture_output=True, text=True)
    assert out.returncode == 2
    printed = out.stderr.strip().splitlines()[-1]
    with pytest.raises(udq_rac.ConfigError) as e:
        udq_rac.simulate(bad)
    assert printed.endswith(str(e.value)) and "control.kp" in str(e.value)
    with pytest.raises(udq_rac.ConfigError, match="integrator: unknown variant `euler`"):
        udq_rac.simulate(root / "configs/scenarios/paper.toml", integrator="euler")
    with pytest.raises(TypeError, match="unknown override 'gain'"):
        udq_rac.simulate(root / "configs/scenarios/paper.toml", gain=3)
