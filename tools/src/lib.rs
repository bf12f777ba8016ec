//! Tools around the controller: robot inspection (`model`), and the pieces the other
//! commands share.
#![warn(missing_docs)]

pub mod cli;
pub mod inspect;
