//! `rac sweep`: both laws over a grid of gains, each gain point under the same seeded
//! mismatch draws, in parallel over the in-process loop; each law's best gains under a
//! stated criterion, Table 1 there with its spread over the draws, a Pareto figure and a
//! map of the gains, a CSV of every run and a JSON for scripts. The settings: [`config`];
//! the draws: [`draws`]; the runs: [`runner`]; the results: [`report`] and its figures
//! [`pareto`], [`gains`]; a sweep split into shards run elsewhere and merged back: [`shard`].

pub mod config;
pub mod draws;
pub mod gains;
pub mod pareto;
pub mod report;
pub mod runner;
pub mod shard;
