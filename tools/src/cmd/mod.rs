//! The verbs of `rac`, one module each: its options, and the function that runs it to a
//! typed outcome (the project's exit-status table, `rt::exit`).

pub mod accuracy;
pub mod demo;
pub mod goal_status;
pub mod goto;
pub mod model;
pub mod monitor;
pub mod replay;
pub mod report;
pub mod sim;
pub mod stop;
pub mod sweep;
pub mod teleop;
pub mod waypoints;
