"""A fake effort-controlled ros2_control arm on Cyclone DDS, the DDS of ROS 2's
rmw_cyclonedds_cpp, speaking ROS 2's wire conventions: what `rac-ros2-bridge` is tested
against (plant/ros2/tests/ros2_arm.rs), independent of the bridge's DDS (RustDDS).

- physics: MuJoCo (PyPI's `mujoco`) on the scenario's URDF, the chain's joints free and
  every other joint welded at zero (as the project's model holds them), no joint stops,
  friction or armature, the URDF's joint damping (Baxter: 0.7 N·m·s/rad per joint, as a
  real arm has: without it the paper law's undamped self-motion of the redundant arm,
  with the delays of a DDS loop on a loaded host, spun the wrist up to 400 rad/s in 2-5 s;
  `--no-joint-damping` leaves it out), RK4 at 1 ms in real time;
- `joint_states` (`sensor_msgs/msg/JointState`, topic `rt/joint_states`) every
  `--rate` period, as ros2_control's `joint_state_broadcaster` publishes them (QoS
  `SystemDefaultsQoS()`, which rmw_cyclonedds_cpp makes RELIABLE, KEEP_LAST 1, VOLATILE);
- efforts from an effort `forward_command_controller` (`std_msgs/msg/Float64MultiArray`
  on `rt/<controller>/commands`, the same QoS), one per `--joints` entry in that order,
  applied as generalized forces and held until the next (as the controller does); a
  message of another size or with a non-finite value is dropped (as it does).

Like an arm whose brakes release when its controller activates, the joints stay locked at
`--q0` until the first effort arrives. `--gravity-compensation` makes the arm cancel its
own gravity (MuJoCo's body gravcomp), like a robot that compensates itself. SIGUSR1 stops
the joint states (the process keeps running); SIGTERM ends it, printing a JSON summary on
stdout. `--log FILE` writes one CSV row per effort received: receive time, the latency
from the newest joint state published before it, and the state and effort.
"""

import argparse
import json
import math
import random
import signal
import sys
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
from cyclonedds.core import Listener
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

# ROS 2's messages and QoS as Cyclone DDS puts them on the wire, shared with the gateway's
# test client: tools/test-support/ros2_msgs.py.
sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools" / "test-support"))
from ros2_msgs import ROS_SYSTEM_DEFAULT, Float64MultiArray, Header, JointState, Time  # noqa: E402


def model_of(urdf, chain, gravity_compensation=False, joint_damping=True):
    """MuJoCo's model of `urdf` with only `chain`'s joints free; the other movable joints,
    listed in URDF order, are returned too (they are welded at zero). With
    `gravity_compensation` every body's weight is cancelled (MuJoCo's gravcomp, a passive
    force: set in the spec, since the compiled model skips it unless a body had it)."""
    root = ET.parse(urdf).getroot()
    welded = []
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    for joint in root.findall("joint"):
        if joint.get("type") != "fixed" and joint.get("name") not in chain:
            welded.append(joint.get("name"))
            joint.set("type", "fixed")
    missing = set(chain) - {j.get("name") for j in root.findall("joint")}
    if missing:
        sys.exit(f"fake_arm: the URDF has no joints {sorted(missing)}")
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", fusestatic="false", discardvisual="true")
    spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    if gravity_compensation:
        for body in spec.bodies:
            body.gravcomp = 1.0
    model = spec.compile()
    model.opt.timestep = 0.001
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.jnt_limited[:] = 0
    if not joint_damping:
        model.dof_damping[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    model.dof_armature[:] = 0.0
    return model, welded


def percentiles(values):
    if not values:
        return {"count": 0}
    v = sorted(values)
    at = lambda p: v[min(len(v) - 1, int(p * len(v)))]
    return {"count": len(v), "p50_us": at(0.5), "p99_us": at(0.99), "max_us": v[-1]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--urdf", required=True)
    ap.add_argument("--joints", required=True, help="the chain's joints, comma-separated, in the effort controller's order")
    ap.add_argument("--q0", required=True, help="start positions [rad], comma-separated")
    ap.add_argument("--rate", type=float, default=500.0, help="joint states per second")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--joint-states-topic", default="/joint_states")
    ap.add_argument("--command-topic", default="/effort_controller/commands")
    ap.add_argument("--shuffle", action="store_true", help="joint states in a shuffled order")
    ap.add_argument("--extra-joints", action="store_true", help="the welded joints in the joint states too (at 0)")
    ap.add_argument("--omit", action="append", default=[], help="leave this chain joint out of the joint states")
    ap.add_argument("--gravity-compensation", action="store_true", help="the arm cancels its own gravity")
    ap.add_argument("--no-joint-damping", action="store_true", help="leave the URDF's joint damping out")
    ap.add_argument("--log", help="CSV of the efforts received")
    ap.add_argument("--states-log", help="CSV of the joint states published (chain order)")
    a = ap.parse_args()

    chain = a.joints.split(",")
    q0 = [float(v) for v in a.q0.split(",")]
    assert len(q0) == len(chain), "one q0 per joint"
    model, welded = model_of(a.urdf, chain, a.gravity_compensation, not a.no_joint_damping)
    data = mujoco.MjData(model)
    scratch = mujoco.MjData(model)
    qadr = [model.joint(j).qposadr[0] for j in chain]
    vadr = [model.joint(j).dofadr[0] for j in chain]
    for adr, q in zip(qadr, q0):
        data.qpos[adr] = q
    mujoco.mj_forward(model, data)

    names = [j for j in chain if j not in a.omit]
    if a.extra_joints:
        names += welded
    if a.shuffle:
        random.Random(26).shuffle(names)
    index = {j: i for i, j in enumerate(chain)}

    dp = DomainParticipant(a.domain)
    states = DataWriter(dp, Topic(dp, "rt" + a.joint_states_topic, JointState, qos=ROS_SYSTEM_DEFAULT), qos=ROS_SYSTEM_DEFAULT)
    command_topic = Topic(dp, "rt" + a.command_topic, Float64MultiArray, qos=ROS_SYSTEM_DEFAULT)

    lock = threading.Lock()
    shared = {"effort": None, "efforts": 0, "rejected": 0, "published_ns": 0, "latency_us": []}
    log = open(a.log, "w") if a.log else None
    if log:
        log.write("t_s,latency_us," + ",".join(f"q{i}" for i in range(len(chain))) + ","
                  + ",".join(f"qd{i}" for i in range(len(chain))) + ","
                  + ",".join(f"effort{i}" for i in range(len(chain))) + "\n")
    t0 = time.monotonic_ns()
    states_log = open(a.states_log, "w") if a.states_log else None
    if states_log:
        states_log.write("t_s," + ",".join(f"q{i}" for i in range(len(chain))) + ","
                         + ",".join(f"qd{i}" for i in range(len(chain))) + "\n")
    last_state = {"q": list(q0), "qd": [0.0] * len(chain)}

    class OnEffort(Listener):
        def on_data_available(self, reader):
            rx = time.monotonic_ns()
            for msg in reader.take(16):
                if not isinstance(msg, Float64MultiArray):
                    continue  # a writer gone (an instance-state change), no data
                data_ = list(msg.data)
                with lock:
                    if len(data_) != len(chain) or not all(math.isfinite(v) for v in data_):
                        shared["rejected"] += 1
                        continue
                    shared["effort"] = data_
                    shared["efforts"] += 1
                    lat = (rx - shared["published_ns"]) / 1e3 if shared["published_ns"] else float("nan")
                    shared["latency_us"].append(lat)
                    if log:
                        log.write(f"{(rx - t0) / 1e9:.6f},{lat:.1f}," + ",".join(
                            f"{v:.17g}" for v in last_state["q"] + last_state["qd"] + data_) + "\n")

    commands = DataReader(dp, command_topic, qos=ROS_SYSTEM_DEFAULT, listener=OnEffort())

    stopping = threading.Event()
    silent = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    signal.signal(signal.SIGINT, lambda *_: stopping.set())
    signal.signal(signal.SIGUSR1, lambda *_: silent.set())

    period_ns = int(1e9 / a.rate)
    steps = max(1, round(period_ns / 1e6))  # 1 ms physics steps per period
    published = 0
    late = 0
    deadline = time.monotonic_ns()
    print(f"fake_arm: {len(chain)} joints, {len(names)} names, {a.rate} Hz, domain {a.domain}, "
          f"welded {welded}, gravity compensation {a.gravity_compensation}, "
          f"joint damping {list(model.dof_damping[vadr]) if vadr else []}", file=sys.stderr, flush=True)
    while not stopping.is_set():
        deadline += period_ns
        now = time.monotonic_ns()
        if deadline > now:
            time.sleep((deadline - now) / 1e9)
        # A late wake-up runs the periods it missed: the arm does not pause.
        periods = 1
        now = time.monotonic_ns()
        if now - deadline >= period_ns:
            periods += (now - deadline) // period_ns
            late += periods - 1
            deadline += (periods - 1) * period_ns
        with lock:
            effort = shared["effort"]
        if effort is not None:
            data.qfrc_applied[:] = 0.0
            for v, e in zip(vadr, effort):
                data.qfrc_applied[v] = e
            for _ in range(periods * steps):
                mujoco.mj_step(model, data)
        q = [float(data.qpos[i]) for i in qadr]
        qd = [float(data.qvel[i]) for i in vadr]
        if not all(math.isfinite(v) for v in q + qd):
            sys.exit("fake_arm: the simulation diverged")
        if silent.is_set():
            continue
        stamp = time.time_ns()
        pos = [q[index[n]] if n in index else 0.0 for n in names]
        vel = [qd[index[n]] if n in index else 0.0 for n in names]
        msg = JointState(
            header=Header(stamp=Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000), frame_id=""),
            name=names, position=pos, velocity=vel, effort=[0.0] * len(names))
        with lock:
            last_state["q"], last_state["qd"] = q, qd
            shared["published_ns"] = time.monotonic_ns()
        states.write(msg)
        published += 1
        if states_log:
            states_log.write(f"{(shared['published_ns'] - t0) / 1e9:.6f}," + ",".join(f"{v:.17g}" for v in q + qd) + "\n")

    def gravity_at(q):
        """G(q) of MuJoCo's model [N m], chain order: the bias force at rest."""
        scratch.qpos[:] = data.qpos
        for adr, v in zip(qadr, q):
            scratch.qpos[adr] = v
        scratch.qvel[:] = 0.0
        mujoco.mj_forward(model, scratch)
        return [float(scratch.qfrc_bias[v]) for v in vadr]

    final_q = [float(data.qpos[i]) for i in qadr]
    with lock:
        summary = {
            "states": published,
            "late_periods": late,
            "efforts": shared["efforts"],
            "rejected": shared["rejected"],
            "latency": percentiles([v for v in shared["latency_us"] if math.isfinite(v)]),
            "final": {
                "q": final_q,
                "qd": [float(data.qvel[i]) for i in vadr],
                "gravity": gravity_at(final_q),
                "effort": shared["effort"],
            },
            "last_published": {
                "q": last_state["q"],
                "qd": last_state["qd"],
                "gravity": gravity_at(last_state["q"]),
            },
        }
    for f in (log, states_log):
        if f:
            f.close()
    print(json.dumps(summary), flush=True)
    commands.set_listener(None)


if __name__ == "__main__":
    main()
