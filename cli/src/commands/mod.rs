//! The subcommands and the outcome types they share.

pub mod convert;
pub mod export;
pub mod filter;
pub mod fit;
pub mod gait;
pub mod inspect;
pub mod process;
pub mod run;
pub mod sample_data;
pub mod scenario;
pub mod simulate;

use std::fmt;

/// How a command that ran to the end went.
pub enum Outcome {
    AllOk,
    /// A batch finished but some of its sessions failed (exit code 2).
    SomeFailed,
}

/// Why a command could not do its job.
pub enum Failure {
    /// Bad arguments or unusable input (exit code 1).
    Input(String),
}

impl Failure {
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Input(_) => 1,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Input(m) => f.write_str(m),
        }
    }
}
