"""Shared set-up of udq_rac's tests: the repository, the project's binaries (built by
`cargo test --workspace --release`, or `cargo build --release --workspace`), a scratch
directory per test, and a real local Ray cluster for the distributed sweep.

Environment: UDQ_RAC_BIN_DIR (the binaries' directory; default target/release), CI (a
missing tool fails instead of skipping, as everywhere in the project)."""

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

# Ray on loopback only: it otherwise swaps 127.0.0.1 for the host's own address (found by
# a UDP socket "connected" to a public one). Read when ray is imported, so set before any
# test imports it; `ray start`, the driver (this process) and the workers all inherit it.
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
BIN_DIR = Path(os.environ.get("UDQ_RAC_BIN_DIR", ROOT / "target" / "release"))


def on_ci() -> bool:
    return bool(os.environ.get("CI"))


def need(condition: bool, why: str) -> None:
    """Skips (fails on CI) when `condition` is false."""
    if not condition:
        if on_ci():
            pytest.fail(f"{why} (on CI nothing may be missing: run tools/setup and cargo build --release --workspace)")
        pytest.skip(why)


def module(name: str):
    """`import name`, or a skip (a failure on CI) naming what is missing."""
    try:
        return __import__("importlib").import_module(name)
    except ImportError as e:
        need(False, f"Python module {name} missing ({e}): run tools/setup")


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def binary():
    def find(name: str) -> Path:
        path = BIN_DIR / name
        need(path.is_file(), f"{path} missing: build with cargo build --release --workspace")
        return path

    return find


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def ray_cluster(tmp_path_factory):
    """A real local Ray cluster: `ray start --head --num-cpus 2 --block` in a session of
    its own, stopped after the tests by its process group (never `ray stop`, which would
    stop every Ray of the machine). Its workers inherit this process's environment
    (PYTHONPATH: this checkout's udq_rac). Yields the address."""
    found = Path(sys.executable).with_name("ray")
    ray_exe = str(found) if found.is_file() else shutil.which("ray")
    need(ray_exe is not None, "ray missing (pip install ray; tools/setup)")
    temp = tmp_path_factory.mktemp("ray")
    port = free_port()
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    head = subprocess.Popen(
        [ray_exe, "start", "--head", "--block", "--num-cpus", "2", "--port", str(port),
         "--node-ip-address", "127.0.0.1", "--temp-dir", str(temp),
         "--include-dashboard", "false", "--disable-usage-stats",
         "--node-manager-port", str(free_port()), "--object-manager-port", str(free_port())],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
    )
    lines = []
    ready = threading.Event()

    def read():
        for line in head.stdout:
            lines.append(line)
            if "Ray runtime started" in line:
                ready.set()

    threading.Thread(target=read, daemon=True).start()
    try:
        if not ready.wait(180):
            pytest.fail("ray start did not come up in 180 s:\n" + "".join(lines))
        yield f"127.0.0.1:{port}"
    finally:
        import ray

        if ray.is_initialized():
            ray.shutdown()
        head.send_signal(signal.SIGTERM)
        try:
            head.wait(60)
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(head.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


class System:
    """A running system: `rac-plant` and `rac-controller` on `scenario` (default the
    paper's) and a prefix of this test run's own (ending in `name`), the controller
    recording MCAP for `seconds` s. The plant's watchdog and the controller's state-age
    limit are `stall` control periods (test_support::STALL_TOLERANT: the host stalls now
    and then; these tests check behaviour, not the machine's jitter)."""

    def __init__(self, binary, directory: Path, seconds: float, scenario: str = "paper.toml", name: str = "pytest",
                 stall: int = 20):
        self.prefix = f"rac/test/{os.getpid()}/{name}"
        self.mcap = directory / "run.mcap"
        self.scenario = ROOT / "configs/scenarios" / scenario
        scenario = str(self.scenario)
        common = ["--scenario", scenario, "--prefix", self.prefix]
        self.logs = [open(directory / f"{n}.log", "w") for n in ("plant", "controller")]
        self.plant = subprocess.Popen(
            [binary("rac-plant"), *common, "--command-timeout-periods", str(stall)],
            stdout=self.logs[0], stderr=subprocess.STDOUT)
        self.controller = subprocess.Popen(
            [binary("rac-controller"), *common, "--max-state-age-periods", str(stall),
             "--duration", str(seconds), "--record", str(self.mcap)],
            stdout=self.logs[1], stderr=subprocess.STDOUT)

    def finish(self, timeout: float = 60.0) -> int:
        """Waits for the controller's end; its exit status."""
        return self.controller.wait(timeout)

    def log(self, which: int) -> str:
        self.logs[which].flush()
        return Path(self.logs[which].name).read_text()

    def stop(self):
        for p in (self.controller, self.plant):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(20)
                except subprocess.TimeoutExpired:
                    p.kill()
        for f in self.logs:
            f.close()


@pytest.fixture(scope="session")
def running_system(binary, tmp_path_factory):
    """The plant and the controller running for 4 s (the monitor attaches meanwhile),
    recording; stopped after the session."""
    system = System(binary, tmp_path_factory.mktemp("system"), 4.0)
    try:
        yield system
    finally:
        system.stop()


@pytest.fixture(scope="module")
def idle_system(binary, tmp_path_factory):
    """The plant and an idle controller (`paper_idle.toml`: it holds the tip and waits for
    goals) running for up to 120 s, for the goal client's tests; stopped after the module
    (so that they load no other test). Stalls of up to 60 periods (0.3 s) tolerated: these tests run for a minute
    while the machine builds, and a stale-state fault would abort every goal after it."""
    system = System(binary, tmp_path_factory.mktemp("idle"), 120.0, "paper_idle.toml", "goals", stall=60)
    try:
        yield system
    finally:
        system.stop()
