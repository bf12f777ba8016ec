#!/usr/bin/env python3
"""The tests' franky-sim (PyPI franky-sim 1.0.4), patched for franka-rs, with a fault-injection port.

Used by plant/franka/tests/franky_sim.rs (see plant/franka/FRANKA.md, "The simulator").
Usage (same CLI as `franky-sim`, all args are passed through):

    target/ext/venv/bin/python -u plant/franka/tests/franky_sim_harness.py -s mujoco --hostname 127.0.0.2

Everything it prints goes to stderr (the tests keep stderr in a log file); it is serving once
it has printed franky-sim's "Connect to the server using". The control port is bound to the
same address as the simulator (--hostname), so that simulators on different loopback
addresses (the robot port 1337 is fixed) run side by side.

Patches applied before franky-sim's own `main()` runs (also: O_ddP_O gravity fix, a
SetGuidingMode handler -- unpatched, that command crashes franky-sim -- and SIGINT restored):

1. Connect reply: franky-sim answers `Connect` with 8 payload bytes `<HH4x` (u16 status,
   u16 version, 4 pad).  libfranka / franka-rs expect the packed
   `struct { uint8 status; uint16 version; }` = 3 bytes `<BH`.  franka-rs reads the version
   from bytes 1..3 of franky-sim's reply (0x0a00 = 2560) and refuses the connection.
   We replace `ConnectCommand.handle` so it sends the 3-byte reply.

2. Fault injection (for test harnesses).  A non-blocking UDP socket on 127.0.0.1:$FRANKY_CTRL_PORT
   (default 13370) is polled once per 1 ms sim tick, inside the sim thread.  Datagrams are
   JSON objects:

     {"cmd": "reflex", "errors": ["joint_reflex"]}
         Real-robot-like reflex: state gets robot_mode=kReflex (4), `errors` and
         `reflex_reason` flags set (franka-rs: state.current_errors / state.last_motion_errors),
         and if a motion is running the TCP `Move` reply with status kReflexAborted (8) is sent
         for its motion id, and the sim drops into its IDLE position hold.  Without that TCP
         reply a libfranka-style client blocks forever in throw_on_motion_error.
         Optional "status": any Move status int (e.g. 9 = kEmergencyAborted, 11 = kAborted),
         optional "robot_mode": int (default 4; 5 = kUserStopped).
     {"cmd": "set", "robot_mode": 4, "errors": [...], "reflex_reason": [...],
      "control_command_success_rate": 0.5}
         Raw state overrides only (no TCP reply).  Any FrankaRobotState field name works;
         for the flag fields a list of names or of indices is accepted.
     {"cmd": "clear"}            drop all overrides (also done by AutomaticErrorRecovery).
     {"cmd": "pause_udp", "ms": 1500}
         Stop sending UDP state for that many *wall* ms (the sim keeps stepping) -> lets a
         client hit its UDP receive timeout.
     {"cmd": "drop_client"}      close the client's TCP/UDP sockets (server keeps running).
     {"cmd": "mute_move"}        from now on, a `Move` gets no reply and starts nothing (the
         TCP connection stays up, states keep coming): a robot that stops answering
         commands, which a libfranka-style client waits for without a bound.
     {"cmd": "status"}           replies (to the sender) with a JSON status object.

   Env FRANKY_COMM_WATCHDOG_MS=N (default 0 = off): while a motion runs, N sim ticks without a
   UDP command -> the "reflex" above with communication_constraints_violation.
   Env FRANKY_CTRL_PORT / FRANKY_CTRL_HOST: control socket address (one per sim instance).
   Env FRANKY_FRICTION_SCALE=x (default 1): the arm joints' dry friction times x (0: off).

   Signals: SIGUSR1 = {"cmd": "reflex", "errors": ["joint_reflex"]}, SIGUSR2 = {"cmd": "clear"}.

   While a reflex override is active, a new `Move` is rejected with kCommandNotPossibleRejected
   (5), as on the real robot; `automatic_error_recovery()` clears the overrides and succeeds.
"""
from __future__ import annotations

import json
import os
import signal
import socket
import struct
import sys
import time

import franky_sim
from franky_sim import franka_server as fs
from franky_sim import franka_robot_protocol as frp
from franky_sim import mujoco_simulator as fs_mujoco
from franky_sim.franka_robot_server import FrankaRobotServer

# libfranka research_interface::robot::Error order (41 flags); same as franka-rs ERROR_NAMES.
ERROR_NAMES = [
    "joint_position_limits_violation",
    "cartesian_position_limits_violation",
    "self_collision_avoidance_violation",
    "joint_velocity_violation",
    "cartesian_velocity_violation",
    "force_control_safety_violation",
    "joint_reflex",
    "cartesian_reflex",
    "max_goal_pose_deviation_violation",
    "max_path_pose_deviation_violation",
    "cartesian_velocity_profile_safety_violation",
    "joint_position_motion_generator_start_pose_invalid",
    "joint_motion_generator_position_limits_violation",
    "joint_motion_generator_velocity_limits_violation",
    "joint_motion_generator_velocity_discontinuity",
    "joint_motion_generator_acceleration_discontinuity",
    "cartesian_position_motion_generator_start_pose_invalid",
    "cartesian_motion_generator_elbow_limit_violation",
    "cartesian_motion_generator_velocity_limits_violation",
    "cartesian_motion_generator_velocity_discontinuity",
    "cartesian_motion_generator_acceleration_discontinuity",
    "cartesian_motion_generator_elbow_sign_inconsistent",
    "cartesian_motion_generator_start_elbow_invalid",
    "force_controller_desired_force_tolerance_violation",
    "start_elbow_sign_inconsistent",
    "communication_constraints_violation",
    "power_limit_violation",
    "cartesian_motion_generator_joint_position_limits_violation",
    "cartesian_motion_generator_joint_velocity_limits_violation",
    "cartesian_motion_generator_joint_velocity_discontinuity",
    "cartesian_motion_generator_joint_acceleration_discontinuity",
    "cartesian_position_motion_generator_invalid_frame_flag",
    "controller_torque_discontinuity",
    "joint_p2p_insufficient_torque_for_planning",
    "tau_J_range_violation",
    "instability_detected",
    "joint_move_in_wrong_direction",
    "cartesian_spline_motion_generator_violation",
    "joint_via_motion_generator_planning_joint_limit_violation",
    "base_acceleration_initialization_timeout",
    "base_acceleration_invalid_reading",
]
assert len(ERROR_NAMES) == 41

# Optional communication watchdog (off by default): if a motion is running and no UDP command
# arrived for this many sim ticks (1 tick = 1 ms robot time), inject a reflex with
# communication_constraints_violation, like the real robot does when the client stalls.
WATCHDOG_TICKS = int(os.environ.get("FRANKY_COMM_WATCHDOG_MS", "0"))
CTRL_PORT = int(os.environ.get("FRANKY_CTRL_PORT", "13370"))
def _hostname_arg() -> str:
    for i, a in enumerate(sys.argv):
        if a == "--hostname" and i + 1 < len(sys.argv):
            return sys.argv[i + 1]
        if a.startswith("--hostname="):
            return a.split("=", 1)[1]
    return "127.0.0.1"


CTRL_HOST = os.environ.get("FRANKY_CTRL_HOST", _hostname_arg())
# Everything to stderr: the tests read stdout only at exit.
sys.stdout = sys.stderr


# --------------------------------------------------------------------------------------------
# 1. Connect reply: packed {u8 status; u16 version} (3 bytes) instead of "<HH4x" (8 bytes).
# --------------------------------------------------------------------------------------------
def _connect_handle(self, server, command_type_struct: str = "I"):
    if server.udp_connected:
        return
    payload = struct.pack("<BH", fs.ConnectStatus.kSuccess.value, server.library_version)
    header = fs.MessageHeader(self.command_type, self.command_id, len(payload))
    try:
        self.client_socket.sendall(header.to_bytes(command_type_struct=command_type_struct) + payload)
    except BlockingIOError:
        pass
    server._setup_udp_connection(self.network_udp_port)


fs.ConnectCommand.handle = _connect_handle


# --------------------------------------------------------------------------------------------
# 1b. SetGuidingMode (command 6) is not in franky-sim's command map: MessageHeader.from_bytes
#     raises KeyError(6) in the sim loop and the whole simulator process dies (the client sees
#     "server closed connection").  Register a handler that just acknowledges it.
# --------------------------------------------------------------------------------------------
class SetGuidingModeCommand(fs.BaseCommand):
    command_type = frp.RobotCommand.kSetGuidingMode

    @classmethod
    def from_bytes(cls, data, command_id, client_socket):
        return cls(command_id, client_socket)

    def handle(self, server):
        self.reply(0)  # kSuccess; guiding is not simulated


_orig_robot_server_init = FrankaRobotServer.__init__


def _robot_server_init(self, *args, **kwargs):
    _orig_robot_server_init(self, *args, **kwargs)
    self._FrankaServer__command_class_map[frp.RobotCommand.kSetGuidingMode] = SetGuidingModeCommand
    self._FrankaServer__command_type_map[int(frp.RobotCommand.kSetGuidingMode)] = (
        frp.RobotCommand.kSetGuidingMode
    )


FrankaRobotServer.__init__ = _robot_server_init


# --------------------------------------------------------------------------------------------
# 2. Fault injection.
# --------------------------------------------------------------------------------------------
def _flags(value) -> tuple[bool, ...]:
    out = [False] * 41
    for v in value or ():
        out[v if isinstance(v, int) else ERROR_NAMES.index(v)] = True
    return tuple(out)


class Injector:
    def __init__(self):
        self.overrides: dict = {}
        self.pending: list[dict] = []  # filled by signal handlers, drained in the sim thread
        self.udp_paused_until = 0.0
        self.mute_move = False
        self.ticks_since_cmd = 0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((CTRL_HOST, CTRL_PORT))
        self.sock.setblocking(False)

    @property
    def in_reflex(self) -> bool:
        return int(self.overrides.get("robot_mode", frp.RobotMode.kIdle)) in (
            frp.RobotMode.kReflex,
            frp.RobotMode.kUserStopped,
        )

    def poll(self, server: FrankaRobotServer):
        self.ticks_since_cmd += 1
        if (WATCHDOG_TICKS > 0 and server.current_motion_id
                and self.ticks_since_cmd > WATCHDOG_TICKS and not self.in_reflex):
            self.apply(server, {"cmd": "reflex",
                                "errors": ["communication_constraints_violation"]}, None)
        while self.pending:
            self.apply(server, self.pending.pop(0), None)
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except BlockingIOError:
                return
            try:
                self.apply(server, json.loads(data), addr)
            except Exception as e:  # never kill the sim loop
                print(f"[launcher] bad control message {data!r}: {e!r}", flush=True)
                self._reply(addr, {"ok": False, "error": repr(e)})

    def _reply(self, addr, obj):
        if addr is not None:
            try:
                self.sock.sendto(json.dumps(obj).encode(), addr)
            except OSError:
                pass

    def apply(self, server: FrankaRobotServer, msg: dict, addr):
        cmd = msg.get("cmd")
        t = time.monotonic()
        if cmd == "reflex":
            flags = _flags(msg.get("errors", ["joint_reflex"]))
            mode = int(msg.get("robot_mode", frp.RobotMode.kReflex))
            status = int(msg.get("status", frp.MoveStatus.kReflexAborted))
            self.overrides = {"robot_mode": mode, "errors": flags, "reflex_reason": flags}
            motion_id = server.current_motion_id
            if motion_id and server._tcp_socket is not None:
                fs.BaseCommand.send_response(
                    server._tcp_socket, frp.RobotCommand.kMove, motion_id, status
                )
                server.stop_motion(send_preemption_signal=False)
                server.reset_current_motion_id()
            print(f"[launcher] {t:.3f} reflex injected (motion_id={motion_id}, status={status})",
                  flush=True)
            self._reply(addr, {"ok": True, "motion_id": motion_id})
        elif cmd == "set":
            for k, v in msg.items():
                if k == "cmd":
                    continue
                if k in ("current_errors", "errors"):
                    self.overrides["errors"] = _flags(v)
                elif k in ("last_motion_errors", "reflex_reason"):
                    self.overrides["reflex_reason"] = _flags(v)
                else:
                    self.overrides[k] = v
            print(f"[launcher] {t:.3f} overrides set: {sorted(self.overrides)}", flush=True)
            self._reply(addr, {"ok": True})
        elif cmd == "clear":
            self.overrides = {}
            print(f"[launcher] {t:.3f} overrides cleared", flush=True)
            self._reply(addr, {"ok": True})
        elif cmd == "pause_udp":
            self.udp_paused_until = t + float(msg.get("ms", 1000)) / 1000.0
            print(f"[launcher] {t:.3f} UDP state paused for {msg.get('ms', 1000)} ms", flush=True)
            self._reply(addr, {"ok": True})
        elif cmd == "mute_move":
            self.mute_move = True
            print(f"[launcher] {t:.3f} Move commands muted", flush=True)
            self._reply(addr, {"ok": True})
        elif cmd == "drop_client":
            server.reset_state()
            print(f"[launcher] {t:.3f} client dropped", flush=True)
            self._reply(addr, {"ok": True})
        elif cmd == "status":
            self._reply(addr, {
                "ok": True,
                "overrides": {k: (list(v) if isinstance(v, tuple) else v)
                              for k, v in self.overrides.items()},
                "motion_id": server.current_motion_id,
                "udp_connected": server.udp_connected,
                "q": list(server.robot.state.q),
                "dq": list(server.robot.state.dq),
                "tau_J_d": list(server.robot.state.tau_J_d),
                "robot_mode": int(server.robot_state.robot_mode),
            })
        else:
            raise ValueError(f"unknown cmd {cmd!r}")


INJECTOR = Injector()

_orig_pre = FrankaRobotServer._pre_process_commands
_orig_state = FrankaRobotServer.robot_state.fget
_orig_send_state = fs.FrankaServer.send_state


def _pre_process_commands(self):
    _orig_pre(self)
    INJECTOR.poll(self)


# franky-sim leaves O_ddP_O (gravity in base frame) at (0, 0, 0); the real robot reports
# (0, 0, -9.81), and franka-rs' / libfranka's Model::gravity(&state) uses it -> all-zero gravity
# without this fix.  Set FRANKY_FIX_O_DDP_O=0 to keep franky-sim's value.
FIX_O_DDP_O = os.environ.get("FRANKY_FIX_O_DDP_O", "1") != "0"


def _robot_state(self):
    st = _orig_state(self)
    if FIX_O_DDP_O:
        st = st.replace(O_ddP_O=(0.0, 0.0, -9.81))
    if INJECTOR.overrides:
        st = st.replace(**INJECTOR.overrides)
    return st


def _send_state(self):
    # FrankaServer.send_state is also used by the gripper server; only pause the robot's.
    if isinstance(self, FrankaRobotServer) and time.monotonic() < INJECTOR.udp_paused_until:
        return
    _orig_send_state(self)


_orig_handle_udp = FrankaRobotServer._handle_udp_command


def _handle_udp_command(self, command_data):
    INJECTOR.ticks_since_cmd = 0
    _orig_handle_udp(self, command_data)


FrankaRobotServer._pre_process_commands = _pre_process_commands
FrankaRobotServer._handle_udp_command = _handle_udp_command
FrankaRobotServer.robot_state = property(_robot_state)
fs.FrankaServer.send_state = _send_state

# Env FRANKY_FRICTION_SCALE=x (default 1): the arm joints' dry friction (MuJoCo
# `frictionloss`, fr3.xml: 1.137 N m on joints 1-4, 0.763, 0.44, 0.248 on 5-7) times x, once
# the scene is built; 0 switches it off. For measuring what the friction does to a goal's
# final error (plant/franka/FRANKA.md, "Accuracy at rest"); the tests run with the default.
FRICTION_SCALE = float(os.environ.get("FRANKY_FRICTION_SCALE", "1"))
_orig_mj_start = fs_mujoco.MujocoSimulator._start


def _mj_start(self):
    _orig_mj_start(self)
    if FRICTION_SCALE != 1.0:
        for robot in self._robots:
            for a in robot._dof_addrs:
                self._mj_model.dof_frictionloss[a] *= FRICTION_SCALE
        print(f"[launcher] arm joint friction scaled by {FRICTION_SCALE}", flush=True)


fs_mujoco.MujocoSimulator._start = _mj_start

# Real robot: Move is rejected while in reflex / user stop.
_orig_move_handle = frp.MoveCommand.handle


def _move_handle(self, server):
    if INJECTOR.mute_move:
        print("[launcher] Move muted: no reply", flush=True)
        return
    if INJECTOR.in_reflex:
        self.reply(frp.MoveStatus.kCommandNotPossibleRejected)
        return
    INJECTOR.ticks_since_cmd = 0  # the watchdog counts from the motion's start
    _orig_move_handle(self, server)


frp.MoveCommand.handle = _move_handle

# AutomaticErrorRecovery clears the injected error state.
_orig_aer_handle = frp.AutomaticErrorRecoveryCommand.handle


def _aer_handle(self, server):
    INJECTOR.overrides = {}
    _orig_aer_handle(self, server)


frp.AutomaticErrorRecoveryCommand.handle = _aer_handle

# A background job of a non-interactive shell starts with SIGINT ignored; restore Python's
# KeyboardInterrupt so `kill -INT` gives franky-sim's clean "Shutting down server..." path.
signal.signal(signal.SIGINT, signal.default_int_handler)
signal.signal(signal.SIGUSR1, lambda *_: INJECTOR.pending.append({"cmd": "reflex"}))
signal.signal(signal.SIGUSR2, lambda *_: INJECTOR.pending.append({"cmd": "clear"}))

if __name__ == "__main__":
    print(f"[launcher] franky-sim patched (3-byte Connect reply); control port "
          f"udp://{CTRL_HOST}:{CTRL_PORT}", flush=True)
    sys.argv[0] = "franky-sim"
    franky_sim.run_server_main()
