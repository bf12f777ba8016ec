"""A ROS 2 goal client and observer on Cyclone DDS (the DDS of rmw_cyclonedds_cpp),
speaking ROS 2's conventions (topics `rt/<name>`, type names `<pkg>::msg::dds_::<T>_`,
XCDR1): what `rac-ros2-gateway` is tested against (tests/ros2_gateway.rs), independent of
the gateway's DDS (RustDDS).

It waits for the tip's actual pose, sends a goal in a frame the gateway must refuse, then
a PoseStamped goal in the base frame (the tip moved by --offset, its orientation kept), a
PoseArray of two waypoints (out and back) and a `stop` (with --stream, then a stream of
setpoints), each waited for until its final
status; it keeps every /tf, /tf_static, tip pose, tracking error and /diagnostics message
it decodes, composes /tf and /tf_static from the base link to the tip link, and prints
one JSON summary on stdout. Exit status 0 unless DDS itself failed; the Rust test judges.
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

# ROS 2's messages and QoS as Cyclone DDS puts them on the wire, shared with the bridge's
# fake arm: tools/test-support/ros2_msgs.py.
sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools" / "test-support"))
from ros2_msgs import (  # noqa: E402
    DiagnosticArray,
    Float64MultiArray,
    Header,
    Point,
    Pose,
    PoseArray,
    PoseStamped,
    Quaternion,
    String,
    TFMessage,
    Time,
    qos,
)


def qmul(a, b):
    """Hamilton product of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def rotate(q, v):
    x, y, z, _ = qmul(qmul(q, (v[0], v[1], v[2], 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return (x, y, z)


def compose(a, b):
    """(p, q) of frame b given in frame a's, composed: a ∘ b."""
    pa, qa = a
    pb, qb = b
    r = rotate(qa, pb)
    return ((pa[0] + r[0], pa[1] + r[1], pa[2] + r[2]), qmul(qa, qb))


def angle(qa, qb):
    d = abs(sum(x * y for x, y in zip(qa, qb)))
    return 2.0 * math.acos(min(1.0, d))


def tq(t):
    return (
        (t.translation.x, t.translation.y, t.translation.z),
        (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w),
    )


def pq(p):
    return (
        (p.position.x, p.position.y, p.position.z),
        (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w),
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--namespace", default="/rac")
    ap.add_argument("--base", default="base")
    ap.add_argument("--tip", default="right_hand")
    ap.add_argument("--offset", default="0.05,0,0.04")
    ap.add_argument("--timeout", type=float, default=60.0)
    # The stream (the test passes --stream; it once diverged in every run, ROS2.md
    # "Limits"): --stream, in the tip frame with --stream-tool, with
    # the quaternion negated by --stream-sign -1, without header stamps by
    # --stream-unstamped.
    ap.add_argument("--stream", action="store_true")
    ap.add_argument("--only-stream", action="store_true")
    ap.add_argument("--stream-sign", type=float, default=1.0)
    ap.add_argument("--stream-unstamped", action="store_true")
    ap.add_argument("--stream-tool", action="store_true")
    args = ap.parse_args()
    ns = args.namespace.strip("/")
    offset = [float(x) for x in args.offset.split(",")]

    dp = DomainParticipant(0)

    def reader(name, t, q):
        return DataReader(dp, Topic(dp, "rt/" + name, t, qos=q), qos=q)

    def writer(name, t, q):
        return DataWriter(dp, Topic(dp, "rt/" + name, t, qos=q), qos=q)

    r_status = reader(f"{ns}/goal/status", String, qos(depth=64, transient=True))
    r_tf = reader("tf", TFMessage, qos(depth=100))
    r_tf_static = reader("tf_static", TFMessage, qos(depth=1, transient=True))
    r_actual = reader(f"{ns}/tip/actual", PoseStamped, qos())
    r_desired = reader(f"{ns}/tip/desired", PoseStamped, qos())
    r_error = reader(f"{ns}/tracking_error", Float64MultiArray, qos())
    r_diag = reader("diagnostics", DiagnosticArray, qos())
    w_pose = writer(f"{ns}/goal/pose", PoseStamped, qos())
    w_waypoints = writer(f"{ns}/goal/waypoints", PoseArray, qos())
    w_command = writer(f"{ns}/goal/command", String, qos())
    w_stream = writer(f"{ns}/goal/stream", PoseStamped, qos(reliable=False, depth=1))

    seen = {
        "statuses": [],
        "tf": 0,
        "tf_children": set(),
        "tf_static_children": [],
        "actual": 0,
        "desired": 0,
        "errors": [],
        "diagnostics": [],
    }
    latest = {"tf": {}, "static": {}, "actual": None, "actual_frame": None, "desired": None,
              "desired_q": None, "desired_frame": None}

    def pump():
        for s in r_status.take(N=100):
            seen["statuses"].append(json.loads(s.data))
        for m in r_tf.take(N=100):
            seen["tf"] += 1
            for t in m.transforms:
                seen["tf_children"].add(t.child_frame_id)
                latest["tf"][t.child_frame_id] = (t.header.frame_id, tq(t.transform))
        for m in r_tf_static.take(N=10):
            for t in m.transforms:
                seen["tf_static_children"].append(t.child_frame_id)
                latest["static"][t.child_frame_id] = (t.header.frame_id, tq(t.transform))
        for m in r_actual.take(N=100):
            seen["actual"] += 1
            latest["actual"] = pq(m.pose)
            latest["actual_frame"] = m.header.frame_id
        for m in r_desired.take(N=100):
            seen["desired"] += 1
            latest["desired"], latest["desired_q"] = pq(m.pose)
            latest["desired_frame"] = m.header.frame_id
        for m in r_error.take(N=100):
            seen["errors"].append(list(m.data))
        for m in r_diag.take(N=10):
            seen["diagnostics"].append(
                [
                    {
                        "level": int(s.level),
                        "name": s.name,
                        "message": s.message,
                        "keys": [v.key for v in s.values],
                    }
                    for s in m.status
                ]
            )

    def wait_for(what, cond, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            pump()
            if cond():
                return True
            time.sleep(0.01)
        print(f"ros2_goal_client: timed out waiting for {what}", file=sys.stderr)
        return False

    out = {"ok": True}
    if not wait_for("the tip's actual pose", lambda: latest["actual"] is not None, args.timeout):
        out["ok"] = False
    for w in (w_pose, w_waypoints, w_command, w_stream):
        wait_for("a matched gateway subscription", lambda: len(w.get_matched_subscriptions()) > 0, 10)
    # Reliable matching on both sides takes a moment after discovery.
    time.sleep(0.5)

    def stamped_pose(frame, p, q, stamp=None):
        sec, nsec = divmod(stamp, 1_000_000_000) if stamp else (0, 0)
        return PoseStamped(
            header=Header(stamp=Time(sec, nsec), frame_id=frame),
            pose=Pose(Point(*p), Quaternion(*q)),
        )

    def final_of(goal_id):
        for s in seen["statuses"]:
            if s.get("from_this_gateway") and s.get("goal_id") == goal_id and s.get("state") in (
                "Rejected", "Reached", "Preempted", "Canceled", "Aborted"
            ):
                return s
        return None

    def states_of(goal_id):
        return [
            s["state"] for s in seen["statuses"]
            if s.get("from_this_gateway") and s.get("goal_id") == goal_id
        ]

    p0, q0 = latest["actual"] or ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    out["start"] = {"position": p0, "orientation": q0, "frame": latest["actual_frame"]}

    if not args.only_stream:
        # A frame the gateway must refuse: nothing sent, the reason on the status topic.
        w_pose.write(stamped_pose("world", p0, q0))
        wait_for(
            "the gateway's refusal",
            lambda: any(s.get("state") == "RefusedByGateway" for s in seen["statuses"]),
            10,
        )
        out["refusal"] = next((s for s in seen["statuses"] if s.get("state") == "RefusedByGateway"), None)

        # Goal ids are the gateway's: 1, 2, 3 in the order sent (the refusal took none).
        target = (p0[0] + offset[0], p0[1] + offset[1], p0[2] + offset[2])
        w_pose.write(stamped_pose(args.base, target, q0))
        wait_for("goal 1's final status", lambda: final_of(1) is not None, args.timeout)
        time.sleep(0.5)
        pump()
        p, q = latest["actual"]
        out["move_to"] = {
            "states": states_of(1),
            "target": target,
            "reached": p,
            "position_error_m": math.dist(p, target),
            "orientation_error_rad": angle(q, q0),
        }

        out_and_back = PoseArray(
            header=Header(stamp=Time(0, 0), frame_id=args.base),
            poses=[
                Pose(Point(p0[0], p0[1] + 0.05, p0[2]), Quaternion(*q0)),
                Pose(Point(*p0), Quaternion(*q0)),
            ],
        )
        w_waypoints.write(out_and_back)
        wait_for("goal 2's final status", lambda: final_of(2) is not None, args.timeout)
        time.sleep(0.5)
        pump()
        p, q = latest["actual"]
        out["waypoints"] = {
            "states": states_of(2),
            "position_error_m": math.dist(p, p0),
            "orientation_error_rad": angle(q, q0),
            "waypoints_seen": sorted({s.get("waypoint", 0) for s in seen["statuses"]
                                      if s.get("goal_id") == 2 and s.get("from_this_gateway")}),
        }

        w_command.write(String("stop"))
        wait_for("goal 3's final status", lambda: final_of(3) is not None, args.timeout)
        out["stop"] = {"states": states_of(3), "kind_final": final_of(3)}

    if args.stream or args.only_stream:
        sid = 1 if args.only_stream else 4
        # A stream: setpoints at 50 Hz along y for 1 s, stamped (the sample times the
        # controller predicts by), then none: the controller ends it (Aborted, StreamTimeout)
        # and holds the last setpoint.
        last, far = p0, 0.0
        for k in range(1, 51):
            last = (p0[0], p0[1] + 0.02 * k / 50, p0[2])
            qs = tuple(args.stream_sign * x for x in q0)
            stamp = None if args.stream_unstamped else time.time_ns()
            if args.stream_tool:
                w_stream.write(stamped_pose(args.tip, (0.0, 0.02 * k / 50, 0.0), (0.0, 0.0, 0.0, 1.0), stamp=stamp))
            else:
                w_stream.write(stamped_pose(args.base, last, qs, stamp=stamp))
            pump()
            if latest["desired"] is not None:
                far = max(far, math.dist(latest["desired"], p0))
            time.sleep(0.02)
        wait_for("the stream's final status", lambda: final_of(sid) is not None, args.timeout)
        time.sleep(0.5)
        pump()
        p, q = latest["actual"]
        out["stream"] = {
            "states": states_of(sid),
            "final": final_of(sid),
            "position_error_m": math.dist(p, last),
            "desired_farthest_from_start_m": far,
            "orientation_error_rad": angle(q, q0),
        }

    wait_for("two diagnostics arrays", lambda: len(seen["diagnostics"]) >= 2, 5)
    pump()

    # The tip's orientations at rest at the end: the desired one (telemetry's, on
    # tip/desired) against the one the goals commanded and against tip/actual (the
    # gateway's forward kinematics of the joint states), beside the orientation error the
    # same telemetry reports on tracking_error.
    if latest["desired_q"] is not None and latest["actual"] is not None and seen["errors"]:
        qd, qa = latest["desired_q"], latest["actual"][1]
        out["tip_orientations"] = {
            "desired_frame": latest["desired_frame"],
            "desired_norm": math.sqrt(sum(x * x for x in qd)),
            "desired_vs_commanded_rad": angle(qd, q0),
            "desired_vs_actual_rad": angle(qd, qa),
            "reported_error_rad": seen["errors"][-1][1],
        }
    else:
        out["tip_orientations"] = None

    # /tf and /tf_static composed from the tip up to the base, against the tip pose.
    frames = dict(latest["static"])
    frames.update(latest["tf"])
    link, pose, hops = args.tip, ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)), 0
    while link != args.base and link in frames and hops < 100:
        parent, t = frames[link]
        pose = compose(t, pose)
        link, hops = parent, hops + 1
    if link == args.base and latest["actual"] is not None:
        p, q = latest["actual"]
        out["tf_vs_actual"] = {
            "position_m": math.dist(pose[0], p),
            "orientation_rad": angle(pose[1], q),
            "hops": hops,
        }
    else:
        out["tf_vs_actual"] = None

    out["statuses"] = seen["statuses"]
    out["tf_messages"] = seen["tf"]
    out["tf_children"] = sorted(seen["tf_children"])
    out["tf_static_children"] = seen["tf_static_children"]
    out["actual_messages"] = seen["actual"]
    out["desired_messages"] = seen["desired"]
    out["tracking_errors"] = seen["errors"][-5:]
    out["tracking_error_messages"] = len(seen["errors"])
    out["diagnostics"] = seen["diagnostics"][-1:]
    out["diagnostics_messages"] = len(seen["diagnostics"])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
