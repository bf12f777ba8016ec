//! Tools around the controller: robot inspection (`model`), the in-process closed loop
//! and the paper's Table 1 (`report`), and the pieces the commands share.
#![warn(missing_docs)]

pub mod bench;
pub mod cli;
pub mod closed_loop;
pub mod demo;
pub mod inspect;
pub mod metrics;
pub mod monitor;
pub mod plots;
pub mod report;
