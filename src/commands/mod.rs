//! The `kiste` subcommands.

pub mod cell;
pub mod chaos;
pub mod deploy;
pub mod echo;
pub mod inspect;
pub mod progress;
pub mod vision;
