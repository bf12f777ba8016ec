"""Type stubs of udq_rac's extension module (tools/python/src). Frames: the chain's base
frame B; SI units; 6-vectors [angular; linear] unless stated ("local_world_aligned":
pinocchio's [linear; angular])."""

import os
import pathlib
from typing import Any, Dict, List, Literal, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
Array = npt.NDArray[np.float64]
PathLike = Union[str, os.PathLike[str]]
Frame = Literal["screw", "local_world_aligned"]
Metric = Literal["wake_lateness", "compute_time", "state_age", "state_to_torque"]

class UdqRacError(Exception): ...
class ConfigError(UdqRacError): ...
class RunError(UdqRacError): ...
class FaultError(UdqRacError): ...
class MonitorError(UdqRacError): ...
class PeerLostError(UdqRacError): ...

class GoalError(UdqRacError):
    """A goal's final status that is not `reached`: its attributes."""

    goal_id: int
    state: str
    code: int  # the reason code (RUNTIME.md §11's table); 0 = none
    reason: Optional[str]  # its name, e.g. "OutsideWorkspace"
    value: float
    lower: float
    upper: float
    index: int
    reason_message: str  # the controller's words
    status: GoalStatus

class RejectedError(GoalError): ...  # rac's exit status 8
class SupersededError(GoalError): ...  # 7: preempted or canceled
class AbortedError(GoalError): ...  # 9

class Limits(TypedDict):
    lower: Array
    upper: Array
    velocity: Array
    effort: Array

class Chain:
    """A serial chain of n joints; every method takes q of shape (n,) or (N, n)."""

    @staticmethod
    def from_urdf(urdf: PathLike, base: str, tip: str, gravity: Tuple[float, float, float] = ...) -> Chain: ...
    @staticmethod
    def from_scenario(scenario: PathLike) -> Chain: ...
    @property
    def dof(self) -> int: ...
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def gravity_vector(self) -> List[float]: ...
    @property
    def urdf(self) -> pathlib.Path: ...
    @property
    def limits(self) -> Limits: ...
    def fk(self, q: ArrayLike) -> Array:
        """Pose of the tip frame E in B: (4, 4) or (N, 4, 4) [m]."""
    def fk_udq(self, q: ArrayLike) -> UDQ:
        """Pose of E in B as a unit dual quaternion (eq 18), one or a batch."""
    def jacobian(self, q: ArrayLike, frame: Frame = "screw") -> Array:
        """(6, n) or (N, 6, n): screw [ω; v₀] (eq 19-20), or pinocchio's
        LOCAL_WORLD_ALIGNED [ṗ; ω] of E's origin with B's axes."""
    def fk_jacobian(self, q: ArrayLike, frame: Frame = "screw") -> Tuple[Array, Array]:
        """fk(q) and jacobian(q, frame) from one evaluation of the kinematics."""
    def jdot_qdot(self, q: ArrayLike, qd: ArrayLike, frame: Frame = "screw") -> Array:
        """J̇·q̇ at q̈ = 0: (6,) or (N, 6), laid out as `frame`."""
    def mass_matrix(self, q: ArrayLike) -> Array:
        """H(q): (n, n) or (N, n, n)."""
    def coriolis(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """C(q, q̇)·q̇ [N·m or N]."""
    def gravity(self, q: ArrayLike) -> Array:
        """G(q) [N·m or N]."""
    def rnea(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> Array:
        """τ = H·q̈ + C·q̇ + G [N·m or N]."""
    def aba(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> Array:
        """q̈ under τ by the articulated-body algorithm [rad/s² or m/s²]."""

class UDQ:
    """Unit dual quaternion(s) x = r + ε·½·t·r; components (r_w, r_x, r_y, r_z, d_w, d_x, d_y, d_z)."""

    def __init__(self, components: ArrayLike) -> None: ...
    @staticmethod
    def identity() -> UDQ: ...
    @staticmethod
    def from_position_rotation(p: ArrayLike, rotation: ArrayLike) -> UDQ: ...
    @staticmethod
    def from_matrix(matrix: ArrayLike) -> UDQ: ...
    @staticmethod
    def exp(xi: ArrayLike) -> UDQ:
        """exp(ξ/2) of ξ = [θ·l; θ·m + d·l] (eq 13-15): pinocchio's exp6."""
    def log(self) -> Array:
        """2·ln x = [θ·l; θ·m + d·l] (eq 37), θ ∈ [0, π]: (6,) or (N, 6)."""
    def conjugate(self) -> UDQ: ...
    def __mul__(self, other: UDQ) -> UDQ: ...
    def sclerp(self, other: UDQ, t: ArrayLike) -> UDQ:
        """self·exp(t·log(self*·other)): pinocchio's SE3.Interpolate."""
    @property
    def position(self) -> Array: ...
    @property
    def rotation(self) -> Array: ...
    def matrix(self) -> Array: ...
    def to_array(self) -> Array: ...
    def __array__(self, dtype: Any = None, copy: Optional[bool] = None) -> Array: ...
    @property
    def is_batch(self) -> bool: ...
    def __len__(self) -> int: ...
    def __getitem__(self, index: int) -> UDQ: ...

class Command(TypedDict):
    tau: Array
    saturated: int
    desired: Array
    actual: Array
    pose_error: Array
    velocity_error: Array
    desired_twist: Array
    actual_twist: Array

class Controller:
    @staticmethod
    def from_scenario(scenario: PathLike, *, law: str = ..., kp: float = ..., kv: float = ...) -> Controller: ...
    @property
    def dof(self) -> int: ...
    def step(self, q: ArrayLike, qd: ArrayLike, t: float) -> Command: ...
    @property
    def fault(self) -> Optional[str]: ...
    def clear_fault(self) -> None: ...

class Run(TypedDict, total=False):
    joints: List[str]
    period: float
    t: Array
    state_sequence: npt.NDArray[np.uint64]
    desired: Array
    actual: Array
    pose_error: Array
    velocity_error: Array
    desired_twist: Array
    actual_twist: Array
    q: Array
    qd: Array
    tau: Array
    saturated: npt.NDArray[np.uint32]
    summary: Dict[str, Any]
    fault: Optional[str]
    beyond_limits: List[Dict[str, Any]]
    json: str

def simulate(
    scenario: PathLike,
    window_from: float = 2.0,
    *,
    physics_rate_hz: float = ...,
    integrator: str = ...,
    law: str = ...,
    kp: float = ...,
    kv: float = ...,
    duration: float = ...,
) -> Run: ...

class Recording(Run, total=False):
    columns: Literal["tracking", "joints"]
    metadata: Dict[str, str]
    times_ns: npt.NDArray[np.uint64]
    events: List[Tuple[float, str, str]]
    telemetry: int
    truncated: Optional[str]

def read_recording(path: PathLike) -> Recording: ...

class LatencyStats(TypedDict):
    count: int
    p50_ns: int
    p99_ns: int
    p999_ns: int
    max_ns: int

class Telemetry(TypedDict):
    """`Monitor.telemetry`: the controller's newest sample (protocol/RUNTIME.md, `Telemetry`).
    Poses in the chain's base frame; quaternions (w, x, y, z), all 0 before the first tick."""
    sequence: int
    timestamp_ns: int
    controller_instance: int
    controller_start_ns: int
    plant_instance: int
    ticks: int
    overruns: int
    late_states: int
    reused_states: int
    skipped_states: int
    fault_count: int
    last_state_sequence: int
    last_command_sequence: int
    control_rate_hz: float
    position_error_m: float
    orientation_error_rad: float
    tip_position_desired_m: npt.NDArray[np.float64]  # (3,) m
    tip_position_actual_m: npt.NDArray[np.float64]  # (3,) m
    tip_orientation_desired: npt.NDArray[np.float64]  # (4,) unit quaternion w, x, y, z
    tip_orientation_actual: npt.NDArray[np.float64]  # (4,) unit quaternion w, x, y, z
    contact_ticks: int  # ticks that stepped on a state in contact since start
    contact_force_n: float  # the newest state's contact force, N (0 without contact)
    max_contact_force_n: float  # the largest since start, N
    wake_lateness: LatencyStats
    compute_time: LatencyStats
    state_age: LatencyStats
    state_to_torque: LatencyStats
    fault_code: int
    faulted: bool
    timing_mode: Optional[Literal["controllerclocked", "plantclocked", "lockstep"]]
    law: Optional[Literal["coupled", "decoupled"]]

class Monitor:
    def __init__(self, prefix: str = "rac", ipc_root: Optional[PathLike] = None, states: bool = False) -> None: ...
    def poll(self) -> int: ...
    def wait(self, timeout: float = 3.0) -> None: ...
    @property
    def telemetry(self) -> Optional[Telemetry]: ...
    @property
    def telemetry_received(self) -> int: ...
    def summary(self) -> Optional[Dict[str, Any]]: ...
    def histogram(self, metric: Metric) -> Optional[Tuple[npt.NDArray[np.uint64], npt.NDArray[np.uint64]]]: ...
    @property
    def state(self) -> Optional[Dict[str, Any]]: ...
    @property
    def states_received(self) -> int: ...

GoalFrame = Literal["base", "relative", "tip"]
GoalState = Literal["accepted", "active", "reached", "rejected", "preempted", "canceled", "aborted", "setpoint_refused", "unknown"]

class GoalLimits(TypedDict, total=False):
    """Each a number (translation: m/s, m/s², m/s³) or [translation, rotation (rad/s, rad/s², rad/s³)]; 0 = the scenario's default."""

    velocity: Union[float, Sequence[float]]
    acceleration: Union[float, Sequence[float]]
    jerk: Union[float, Sequence[float]]

class GoalStatus(TypedDict):
    goal_id: int
    state: GoalState
    reason_code: int
    reason: Optional[str]
    value: float
    lower: float
    upper: float
    index: int
    message: str
    time_s: float  # the controller's run clock [s]
    progress: float  # 0..1
    remaining_s: float
    duration_s: float
    waypoint: int  # 1-based, waypoints goals while active
    sequence: int
    request_sequence: int
    controller_instance: int
    client_instance: int

class GoalClient:
    """Goals to the running controller, as `rac goto`/`waypoints`/`stop`/`hold` send them.
    Poses: (7,) [x, y, z, qw, qx, qy, qz] [m] or a (4, 4) homogeneous transform, of the tip in
    the base frame B ("base"), as an offset from the current reference in B's axes
    ("relative") or in the reference tip's frame ("tip")."""

    def __init__(
        self,
        prefix: str = "rac",
        ipc_root: Optional[PathLike] = None,
        connect: float = 2.0,
        controller: int = 0,
        keep_finished: int = 4096,
    ) -> None: ...
    @property
    def instance(self) -> int: ...
    def goto(
        self,
        pose: Optional[ArrayLike] = None,
        *,
        position: Optional[ArrayLike] = None,
        quaternion: Optional[ArrayLike] = None,
        frame: GoalFrame = "base",
        duration: Optional[float] = None,
        limits: Optional[GoalLimits] = None,
    ) -> int: ...
    def waypoints(
        self,
        poses: ArrayLike,
        *,
        frame: GoalFrame = "base",
        durations: Optional[ArrayLike] = None,
        limits: Optional[GoalLimits] = None,
        blend: bool = False,
        append: bool = False,
    ) -> int: ...
    def stream(
        self,
        pose: ArrayLike,
        twist: Optional[ArrayLike] = None,
        accel: Optional[ArrayLike] = None,
        *,
        frame: GoalFrame = "base",
        limits: Optional[GoalLimits] = None,
    ) -> int: ...
    def stop(self) -> int: ...
    def hold(self) -> int: ...
    def cancel(self, goal: int) -> int: ...
    def status(self, goal: int) -> Optional[GoalStatus]: ...
    def wait(self, goal: int, timeout: float = 60.0) -> GoalStatus: ...

def sweep_runs(config: PathLike, **overrides: Any) -> int: ...
def sweep_local(config: PathLike, out: PathLike, threads: Optional[int] = None, **overrides: Any) -> str: ...
def sweep_shard(config: PathLike, index: int, count: int, threads: int = 1, **overrides: Any) -> bytes: ...
def sweep_merge(config: PathLike, shards: Sequence[Tuple[str, bytes]], out: PathLike, **overrides: Any) -> str: ...
