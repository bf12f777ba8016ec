"""The worked example runs as a user runs it and draws its figure."""

import subprocess
import sys

from conftest import module


def test_the_worked_example_runs_and_draws_its_figure(root, tmp_path):
    module("matplotlib")
    out = tmp_path / "tour.png"
    r = subprocess.run([sys.executable, str(root / "tools/python/examples/model_tour.py"), "--out", str(out)],
                       capture_output=True, text=True, timeout=300, cwd=root)
    assert r.returncode == 0, r.stderr
    assert "coupled  : RMSE pos" in r.stdout and "decoupled: RMSE pos" in r.stdout
    assert "FK against the run's recorded tip" in r.stdout
    assert out.stat().st_size > 20_000 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_goal_sequence_example_drives_the_simulator_and_plots_the_tracking_error(root, binary, tmp_path):
    module("matplotlib")
    binary("rac-plant"), binary("rac-controller")
    out = tmp_path / "goals.png"
    # It starts its own plant and idle controller; stalls of up to 0.3 s tolerated (a
    # loaded host), as the goal tests do.
    r = subprocess.run([sys.executable, str(root / "tools/python/examples/goal_sequence.py"), "--out", str(out),
                        "--bin-dir", str(binary("rac-plant").parent), "--stall-periods", "60"],
                       capture_output=True, text=True, timeout=300, cwd=root)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = [line for line in r.stdout.splitlines() if ": reached, planned" in line]
    assert [line.split(":")[0].strip() for line in lines] == ["goto 1", "goto 2", "goto 3", "waypoints"], r.stdout
    for line in lines:  # each goal's end within 1 mm by FK of the measured joints
        assert float(line.split("tip (FK of the measured q) ")[1].split(" mm")[0]) < 1.0, line
    assert "telemetry: " in r.stdout
    assert out.stat().st_size > 20_000 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
