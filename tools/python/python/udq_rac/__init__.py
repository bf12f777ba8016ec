"""udq_rac: dual-quaternion resolved-acceleration control (Chandra, Corrales-Ramon,
Mezouar, IFAC 2020) from Python, on the Rust implementation of udq-rac.

Frames and units: every pose, twist and Jacobian is in the chain's base frame B (the
tip frame E's pose in B); SI units (m, rad, s, kg, N·m); 6-vectors are [angular; linear]
unless a docstring says otherwise (pinocchio's LOCAL_WORLD_ALIGNED layout is [linear;
angular]). Every model call takes one state, shape (n,), or a batch, shape (N, n), and
loops over the batch natively.

    import udq_rac
    arm = udq_rac.Chain.from_urdf("configs/robots/baxter/baxter.urdf", "base", "right_hand")
    H = arm.mass_matrix(q_batch)            # (N, 7, 7)
    run = udq_rac.simulate("configs/scenarios/paper.toml")   # rac sim's run, as arrays

- model: `Chain` (fk, fk_udq, jacobian, jdot_qdot, mass_matrix, coriolis, gravity, rnea,
  aba), `UDQ` (product, conjugate, log, exp, sclerp);
- control: `Controller` (the pure control step), `simulate` (what `rac sim` runs);
- `sweep` (what `rac sweep` runs, locally or as shards on Ray: `udq_rac.sweep` the module);
- the running system: `Monitor` (what `rac monitor` reads), `GoalClient` (what `rac goto`,
  `rac waypoints`, `rac stop`, `rac hold` send, and their goals' statuses);
- recordings read back: `read_recording`.

Errors are exceptions below `UdqRacError`, carrying the message `rac` prints:
`ConfigError` (a file, key or argument: rac's exit status 2), `RunError` (1),
`FaultError` (a control fault, 5), `MonitorError` (no controller, 4); a goal's end below
`GoalError`: `SupersededError` (7), `RejectedError` (8), `AbortedError` (9), with the
reason code and message; `PeerLostError` (no controller takes goals, 4).
"""

from ._native import (
    UDQ,
    AbortedError,
    Chain,
    ConfigError,
    Controller,
    FaultError,
    GoalClient,
    GoalError,
    Monitor,
    MonitorError,
    PeerLostError,
    RejectedError,
    RunError,
    SupersededError,
    UdqRacError,
    read_recording,
    simulate,
)
from ._sweep import sweep

__all__ = [
    "UDQ",
    "AbortedError",
    "Chain",
    "ConfigError",
    "Controller",
    "FaultError",
    "GoalClient",
    "GoalError",
    "Monitor",
    "MonitorError",
    "PeerLostError",
    "RejectedError",
    "RunError",
    "SupersededError",
    "UdqRacError",
    "read_recording",
    "simulate",
    "sweep",
]
