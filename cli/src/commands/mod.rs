//! The subcommands and the outcome types they share.

pub mod convert;
pub mod export;
pub mod filter;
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
    /// The command exists in the interface but is not built yet (exit code 3).
    NotBuilt(&'static str),
}

impl Failure {
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Input(_) => 1,
            Failure::NotBuilt(_) => 3,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Input(m) => f.write_str(m),
            Failure::NotBuilt(c) => write!(
                f,
                "`{c}` is not available in this build of gaitlab yet; nothing was done. \
                 See the project's open issues for its status."
            ),
        }
    }
}

/// Arguments of a command that is not built yet: accepted (so `--help` works) and ignored.
#[derive(clap::Args)]
pub struct NotBuiltArgs {
    /// The command's arguments (not interpreted yet).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    pub rest: Vec<String>,
}
