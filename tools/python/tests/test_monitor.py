"""The read side of the running system against the real `rac-plant` and `rac-controller`
over iceoryx2: telemetry, histograms and joint states as `rac monitor` reads them."""

import time

import numpy as np
import pytest

import udq_rac


def test_the_monitor_reads_telemetry_histograms_and_states_of_a_running_controller(running_system):
    m = udq_rac.Monitor(prefix=running_system.prefix, states=True)
    m.wait(timeout=15.0)
    first = m.telemetry
    deadline = time.monotonic() + 1.5
    while time.monotonic() < deadline:
        m.poll()
        time.sleep(0.05)
    t = m.telemetry
    assert t["controller_instance"] == first["controller_instance"] != 0
    assert t["ticks"] > first["ticks"] > 0 and t["sequence"] > first["sequence"]
    assert t["control_rate_hz"] == 200.0 and t["law"] == "coupled" and not t["faulted"]
    assert 0 <= t["position_error_m"] < 0.01 and t["tip_position_actual_m"].shape == (3,)
    assert m.telemetry_received >= 5  # about 10 Hz for 1.5 s (a loaded host may lose some)
    qd, qa = t["tip_orientation_desired"], t["tip_orientation_actual"]
    assert qd.shape == qa.shape == (4,) and qd[0] >= 0 and qa[0] >= 0
    assert abs(np.linalg.norm(qd) - 1) < 1e-9 and abs(np.linalg.norm(qa) - 1) < 1e-9
    # The angle between them is the orientation error the same sample reports.
    angle = 2 * np.arccos(min(1.0, abs(float(qd @ qa))))
    assert abs(angle - t["orientation_error_rad"]) < 1e-6
    # The simulator reports no contact.
    assert t["contact_ticks"] == 0 and t["contact_force_n"] == t["max_contact_force_n"] == 0.0

    s = m.summary()
    assert s["ticks"] == t["ticks"] and s["faults"] == 0
    assert s["snapshots"]["received"] >= 5  # latencies from the rebuilt histograms
    assert s["snapshots"]["invalid"] == 0 and 150 < s["rate_hz"] < 250
    values, counts = m.histogram("compute_time")
    assert values.dtype == np.uint64 and len(values) == len(counts) > 0
    assert np.all(np.diff(values.astype(np.int64)) > 0)
    assert counts.sum() == s["counts"]["compute_time"]
    with pytest.raises(ValueError, match="metric: expected one of wake_lateness, compute_time"):
        m.histogram("latency")

    st = m.state
    assert st is not None and m.states_received > 0
    assert st["q"].shape == (7,) and np.isfinite(st["q"]).all()


def test_waiting_for_no_controller_says_so_as_rac_monitor_does():
    m = udq_rac.Monitor(prefix="rac/test/nobody/here")
    with pytest.raises(udq_rac.MonitorError, match="no controller answered on prefix 'rac/test/nobody/here' within 0.3 s"):
        m.wait(timeout=0.3)
    assert m.telemetry is None and m.summary() is None and m.histogram("compute_time") is None
    with pytest.raises(udq_rac.ConfigError, match="prefix"):
        udq_rac.Monitor(prefix="bad prefix!")
