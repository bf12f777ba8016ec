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
