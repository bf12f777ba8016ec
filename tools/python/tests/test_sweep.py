"""The sweep from Python: locally the same files as `rac sweep`, and split into shards run
as Ray tasks on a real local Ray cluster (`ray start --head --num-cpus 2`, started by the
test) merged into the same runs.csv, summary.json and pareto.png, byte for byte; from the
function and from `python -m udq_rac.sweep --ray ADDRESS`."""

import subprocess
import sys

import pytest

import udq_rac

FILES = ("runs.csv", "summary.json", "pareto.png")


@pytest.fixture(scope="module")
def local(root, binary, tmp_path_factory):
    config = root / "tools/tests/fixtures/sweep/small.toml"
    out = tmp_path_factory.mktemp("rac-sweep")
    subprocess.run([binary("rac"), "sweep", "--quiet", "--config", config, "--out", out],
                   check=True, capture_output=True, timeout=300)
    return config, out


def same_files(a, b):
    for f in FILES:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f"{f} differs"


def test_a_local_sweep_writes_what_rac_sweep_writes(local, tmp_path):
    config, rac_out = local
    r = udq_rac.sweep(config, out=tmp_path, threads=1)
    same_files(rac_out, tmp_path)
    assert r["runs"] == 36 and r["shards"] is None
    assert [b["law"] for b in r["summary"]["best"]] == ["coupled", "decoupled"]
    assert "best gains" in r["report"]


def test_shards_on_a_ray_cluster_merge_into_the_local_run_byte_for_byte(local, ray_cluster, tmp_path):
    config, rac_out = local
    for shards in (None, 5):
        out = tmp_path / f"ray-{shards}"
        r = udq_rac.sweep(config, backend="ray", out=out, address=ray_cluster, shards=shards)
        assert r["shards"] == (8 if shards is None else 5)  # 4 per CPU of the 2-CPU cluster
        same_files(rac_out, out)


def test_a_large_sweep_is_split_into_shards_of_at_most_250_runs():
    from udq_rac._sweep import default_shards
    assert default_shards(36, 2) == 8 and default_shards(4000, 2) == 16
    assert default_shards(40_000, 2) == 160 and default_shards(40_001, 2) == 161
    assert default_shards(40_000, 64) == 256 and default_shards(10, 0) == 4


def test_the_ray_launcher_on_the_command_line(local, ray_cluster, tmp_path):
    config, rac_out = local
    out = subprocess.run([sys.executable, "-m", "udq_rac.sweep", "--ray", ray_cluster, str(config),
                          "--out", str(tmp_path), "--shards", "3"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "36 runs 3 shards on Ray" in out.stdout and "best gains" in out.stdout
    same_files(rac_out, tmp_path)


def test_overrides_and_errors_are_rac_sweep_s(root, tmp_path):
    config = root / "tools/tests/fixtures/sweep/small.toml"
    assert udq_rac.sweep.__module__ == "udq_rac._sweep"
    from udq_rac import sweep as run_sweep
    r = run_sweep(config, out=tmp_path, draws=1, grid_points=2, duration=1.0, seed=3)
    assert r["runs"] == 2 * 4 * 1 and r["summary"]["settings"]["seed"] == 3
    with pytest.raises(udq_rac.ConfigError, match="draws"):
        run_sweep(config, out=tmp_path, draws=0)
    with pytest.raises(TypeError, match="unknown override 'gains'"):
        run_sweep(config, out=tmp_path, gains=2)
    with pytest.raises(ValueError, match="backend: expected 'local' or 'ray'"):
        run_sweep(config, backend="dask", out=tmp_path)
    out = subprocess.run([sys.executable, "-m", "udq_rac.sweep", str(tmp_path / "missing.toml")],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "missing.toml" in out.stderr
