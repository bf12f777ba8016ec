//! The tools around the system: the `rac` command (`cmd`, one module per verb: `model`,
//! `sim`, `accuracy`, `report`, `replay`, `sweep`, `monitor`, `demo`, and the goal commands
//! `goto`, `stop`/`hold`, `goal-status`), `rac-bench`
//! (`bench`), and what they share: the in-process closed loop (`closed_loop`), the
//! simulator's step against its reference (`accuracy`), Table 1 (`table1`), the replay
//! of a recording (`replay`), the gain sweep (`sweep`), the
//! figures (`plots`), the joints that left their limits (`excursion`), argument parsers
//! (`cli`), the goal client (`goal_client`).
#![warn(missing_docs)]

pub mod accuracy;
pub mod bench;
pub mod cli;
pub mod closed_loop;
pub mod cmd;
pub mod excursion;
pub mod goal_client;
pub mod plots;
pub mod replay;
pub mod sweep;
pub mod table1;
