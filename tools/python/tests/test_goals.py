"""The goal client against the real `rac-plant` and an idle `rac-controller`
(`paper_idle.toml`) over iceoryx2: goals sent from Python as `rac goto` sends them, seen
reached in the telemetry and in the plant's joint states (the tip by the URDF's forward
kinematics, an independent reference for the controller's own figure), refusals raised
with their reason codes, a goal sequence, preemption, a stop and a stream."""

import math
import time

import numpy as np
import pytest

import udq_rac

MM = 1e-3


class Arm:
    """The running arm as a script sees it: a monitor with joint states, the chain of the
    scenario's URDF, and a goal client of its own."""

    def __init__(self, system):
        self.monitor = udq_rac.Monitor(prefix=system.prefix, states=True)
        self.monitor.wait(timeout=20.0)
        self.chain = udq_rac.Chain.from_scenario(system.scenario)
        self.client = udq_rac.GoalClient(prefix=system.prefix, connect=10.0)

    def fresh(self, after: float = 0.0):
        """The telemetry and joint state of a sample taken at least `after` s from now."""
        start = time.monotonic()
        self.monitor.poll()
        seen = self.monitor.telemetry["sequence"]
        while True:
            time.sleep(0.02)
            self.monitor.poll()
            t = self.monitor.telemetry
            if time.monotonic() - start >= after and t["sequence"] > seen:
                return t, self.monitor.state
            assert time.monotonic() - start < after + 5.0, "no telemetry for 5 s"

    def tip(self, state) -> np.ndarray:
        """The tip pose (4, 4) in B by the URDF's FK of the measured joint positions."""
        return self.chain.fk(state["q"])

    def assert_at(self, target, settle: float = 0.4):
        """The reference is at `target` [m] and, after `settle` s, the tip is within 1 mm
        of it: in the telemetry (the controller's figure) and by FK of the plant's state."""
        t, s = self.fresh(settle)
        desired = t["tip_position_desired_m"]
        assert np.linalg.norm(desired - target) < 1e-6, (desired, target)
        actual = t["tip_position_actual_m"]
        assert np.linalg.norm(actual - target) < MM, (actual, target)
        assert np.linalg.norm(self.tip(s)[:3, 3] - target) < MM, (self.tip(s)[:3, 3], target)
        return t


@pytest.fixture(scope="module")
def arm(idle_system):
    return Arm(idle_system)


def test_a_goto_from_python_is_reached_within_a_millimetre(arm):
    t, s = arm.fresh()
    assert t["law"] == "coupled" and not t["faulted"] and t["ticks"] > 0
    start = t["tip_position_desired_m"]
    # Relative: an offset from the reference pose in B's axes, the orientation kept.
    offset = np.array([0.05, -0.03, 0.04])
    g = arm.client.goto(position=offset, frame="relative")
    assert g >= 1
    reached = arm.client.wait(g, timeout=30.0)
    assert reached["state"] == "reached" and reached["goal_id"] == g
    assert reached["progress"] == 1.0 and reached["duration_s"] > 0.5
    assert reached["client_instance"] == arm.client.instance
    assert reached["controller_instance"] == t["controller_instance"]
    assert arm.client.status(g)["state"] == "reached"
    arm.assert_at(start + offset)

    # Base frame, a 4×4 pose: where FK says the tip is, moved 4 cm in -x; the orientation
    # the tip has now (from the URDF), so the goal is one the arm can hold.
    _, s = arm.fresh()
    pose = arm.tip(s)
    pose[:3, 3] += [-0.04, 0.0, 0.0]
    g = arm.client.goto(pose, limits={"velocity": [0.08, 0.3]})
    done = arm.client.wait(g, timeout=30.0)
    # 4 cm at ≤ 0.08 m/s: at least 0.5 s of motion.
    assert done["state"] == "reached" and done["duration_s"] >= 0.5
    arm.assert_at(pose[:3, 3])


def test_a_refused_goal_raises_with_its_reason_code_and_the_arm_stays(arm):
    t, _ = arm.fresh()
    before = t["tip_position_desired_m"]
    # paper_idle's workspace: x in [-0.4, 0.8] m.
    g = arm.client.goto(position=[1.5, -0.5, 0.3], quaternion=[1, 0, 0, 0])
    with pytest.raises(udq_rac.RejectedError, match=r"goal \d+ rejected: reason 5 OutsideWorkspace, value 1.5") as e:
        arm.client.wait(g, timeout=5.0)
    err = e.value
    assert isinstance(err, udq_rac.GoalError) and isinstance(err, udq_rac.UdqRacError)
    assert (err.goal_id, err.state, err.code, err.reason) == (g, "rejected", 5, "OutsideWorkspace")
    assert (err.index, err.value, err.lower, err.upper) == (1, 1.5, -0.4, 0.8)
    assert "outside the workspace [-0.4, 0.8] m" in err.reason_message
    assert err.status["reason_code"] == 5 and arm.client.status(g)["state"] == "rejected"

    g = arm.client.goto(np.array([0.1, -0.9, 0.3, 1.0, 1.0, 0.0, 0.0]))
    with pytest.raises(udq_rac.RejectedError) as e:
        arm.client.wait(g, timeout=5.0)
    assert e.value.reason == "NotUnitQuaternion" and e.value.code == 2
    assert math.isclose(e.value.value, math.sqrt(2.0), rel_tol=1e-12)

    g = arm.client.goto(position=[0.0, 0.0, 0.1], frame="relative", duration=0.01)
    with pytest.raises(udq_rac.RejectedError) as e:
        arm.client.wait(g, timeout=5.0)
    assert e.value.reason == "DurationTooShort" and e.value.value == 0.01 and e.value.lower > 0.1

    g = arm.client.goto(position=[0.0, 0.0, 0.01], frame="relative", limits={"velocity": 5.0})
    with pytest.raises(udq_rac.RejectedError) as e:
        arm.client.wait(g, timeout=5.0)
    assert (e.value.reason, e.value.index, e.value.value, e.value.upper) == ("LimitAboveMaximum", 1, 5.0, 0.5)

    t, _ = arm.fresh()
    assert np.array_equal(t["tip_position_desired_m"], before), "a refused goal moved the reference"


def test_a_client_keeps_the_final_statuses_of_its_newest_finished_goals_only(idle_system, arm):
    """Of the finished goals a client keeps the final statuses of the newest
    `keep_finished` by id (the default 4096), so a long script's client stays bounded; an
    older one's `status` and `wait` raise a ValueError that says so."""
    client = udq_rac.GoalClient(prefix=idle_system.prefix, connect=10.0, keep_finished=3)
    ids = []
    for _ in range(5):
        # Outside paper_idle's workspace: rejected at once, a final status.
        g = client.goto(position=[1.5, -0.5, 0.3], quaternion=[1, 0, 0, 0])
        with pytest.raises(udq_rac.RejectedError):
            client.wait(g, timeout=5.0)
        ids.append(g)
    for g in ids[:2]:
        with pytest.raises(ValueError, match=rf"goal id {g}: finished and forgotten \(this client keeps the final "
                                             r"status of its newest 3 finished goals"):
            client.status(g)
        with pytest.raises(ValueError, match=rf"goal id {g}: finished and forgotten"):
            client.wait(g, timeout=1.0)
    assert [client.status(g)["state"] for g in ids[2:]] == ["rejected"] * 3
    with pytest.raises(ValueError, match="keep_finished: expected at least 1 finished goal kept, got 0"):
        udq_rac.GoalClient(prefix=idle_system.prefix, keep_finished=0)


def test_a_sequence_of_goals_waypoints_a_preemption_a_stop_and_a_stream(arm):
    t, s = arm.fresh()
    home = arm.tip(s)
    # A square of 5 cm in the base frame's x-z plane, one goto per corner, each waited for.
    for corner in ([0.05, 0, 0], [0.05, 0, 0.05], [0, 0, 0.05], [0, 0, 0]):
        pose = home.copy()
        pose[:3, 3] += corner
        g = arm.client.goto(pose)
        assert arm.client.wait(g, timeout=30.0)["state"] == "reached"
        arm.assert_at(pose[:3, 3], settle=0.2)

    # The same square as one Waypoints goal, (N, 7) rows [x, y, z, qw, qx, qy, qz].
    q = udq_rac.UDQ.from_matrix(home).to_array()[:4]  # the rotation part: (w, x, y, z)
    rows = np.array([[*(home[:3, 3] + c), *q] for c in ([0.05, 0, 0], [0.05, 0, 0.05], [0, 0, 0.05])])
    g = arm.client.waypoints(rows, durations=1.0)
    seen = set()
    while (st := arm.client.status(g)) is None or st["state"] not in ("reached", "rejected", "aborted"):
        if st is not None and st["state"] == "active":
            seen.add(st["waypoint"])
        time.sleep(0.02)
    assert arm.client.wait(g, timeout=1.0)["state"] == "reached"
    assert seen <= {1, 2, 3} and len(seen) >= 2, seen  # statuses every 100 ms name the waypoint
    arm.assert_at(rows[-1, :3], settle=0.2)

    # A newer goal preempts a moving one; a stop cancels one and is itself reached.
    slow = arm.client.goto(position=[0.0, 0.0, -0.05], frame="relative", duration=4.0)
    time.sleep(0.5)
    newer = arm.client.goto(position=[0.0, 0.03, 0.0], frame="relative")
    with pytest.raises(udq_rac.SupersededError, match="preempted") as e:
        arm.client.wait(slow, timeout=10.0)
    assert e.value.state == "preempted"
    assert arm.client.wait(newer, timeout=30.0)["state"] == "reached"
    slow = arm.client.goto(home, duration=4.0)
    time.sleep(0.5)
    stop = arm.client.stop()
    with pytest.raises(udq_rac.SupersededError) as e:
        arm.client.wait(slow, timeout=10.0)
    assert e.value.state == "canceled"
    assert arm.client.wait(stop, timeout=10.0)["state"] == "reached"

    # A stream at the control rate (200 Hz), 1 cm up over 1 s relative to the reference
    # at its start, with its twist; then no setpoint: aborted by the stream's timeout
    # (paper_idle: 0.25 s), the arm holding the last setpoint.
    t, _ = arm.fresh()
    start = t["tip_position_desired_m"]
    ids = stream_up(arm.client, rate=200.0, rise=0.01, twist=True)
    assert len(ids) == 1  # one stream: every setpoint under its goal id
    with pytest.raises(udq_rac.AbortedError, match="StreamTimeout") as e:
        arm.client.wait(ids.pop(), timeout=5.0)
    assert (e.value.code, e.value.state, e.value.upper) == (23, "aborted", 0.25)
    # Held within 1 mm of the last setpoint (it is predicted for up to two periods).
    arm_at = arm.fresh(0.5)[0]
    assert np.linalg.norm(arm_at["tip_position_desired_m"] - (start + [0, 0, 0.01])) < MM
    assert np.linalg.norm(arm_at["tip_position_actual_m"] - (start + [0, 0, 0.01])) < MM


def stream_up(client, rate: float, rise: float, twist: bool) -> set:
    """Streams `rise` [m] up in B's z over 1 s at `rate` [Hz], relative to the reference at
    the stream's start (orientation kept), paced by the monotonic clock; the goal ids."""
    n = int(rate)
    ids = set()
    t0 = time.monotonic()
    for k in range(n + 1):
        pose = np.array([0.0, 0.0, rise * k / n, 1.0, 0.0, 0.0, 0.0])
        tw = [0.0, 0.0, 0.0, 0.0, 0.0, rise] if twist and k < n else None
        ids.add(client.stream(pose, tw, frame="relative"))
        while time.monotonic() < t0 + (k + 1) / rate:
            time.sleep(0.0005)
    return ids


def test_bad_arguments_are_named_before_anything_is_sent(arm):
    c = arm.client
    with pytest.raises(udq_rac.ConfigError, match="a goal in the base frame needs its orientation"):
        c.goto(position=[0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match=r"pose: expected shape \(7,\) \[x, y, z, qw, qx, qy, qz\] or \(4, 4\), got \(3,\)"):
        c.goto([0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="frame: expected 'base', 'relative' or 'tip', got 'world'"):
        c.goto(position=[0, 0, 0.01], frame="world")
    with pytest.raises(ValueError, match="limits: unknown key 'speed', expected velocity, acceleration or jerk"):
        c.goto(position=[0, 0, 0.01], frame="relative", limits={"speed": 0.1})
    with pytest.raises(ValueError, match="pose: expected a homogeneous transform"):
        c.goto(np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(udq_rac.ConfigError, match="poses: 17 waypoints, expected 1 to 16"):
        c.waypoints(np.tile([0.1, -0.9, 0.3, 1, 0, 0, 0], (17, 1)))
    with pytest.raises(ValueError, match=r"durations: expected a number or shape \(2,\), got \(3,\)"):
        c.waypoints(np.tile([0.1, -0.9, 0.3, 1, 0, 0, 0], (2, 1)), durations=[1, 2, 3])
    with pytest.raises(ValueError, match="goal id 999: not a goal of this client"):
        c.wait(999)


def test_no_controller_is_peer_lost():
    with pytest.raises(udq_rac.PeerLostError, match="no controller takes goals on prefix 'rac/test/nobody/here' \\(waited 0.2 s\\)"):
        udq_rac.GoalClient(prefix="rac/test/nobody/here", connect=0.2)
    with pytest.raises(udq_rac.ConfigError, match="prefix"):
        udq_rac.GoalClient(prefix="bad prefix!")


def test_a_stream_at_50_hz_is_followed(arm):
    # A stream slower than the control rate (here 4 periods apart) once ran away (the
    # correction was read against the target still moving; fixed in the stream filter,
    # controller/src/plan/stream.rs). Last in this module: were it back, it leaves the arm
    # far from where it was.
    t, _ = arm.fresh()
    start = t["tip_position_desired_m"]
    ids = stream_up(arm.client, rate=50.0, rise=0.01, twist=False)
    with pytest.raises(udq_rac.AbortedError, match="StreamTimeout"):
        arm.client.wait(ids.pop(), timeout=5.0)
    t, _ = arm.fresh(0.5)
    assert np.linalg.norm(t["tip_position_desired_m"] - (start + [0, 0, 0.01])) < MM
