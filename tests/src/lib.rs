//! Shared helpers of the end-to-end tests in `tests/tests/`: find the `gaitlab` binary and the
//! repository's bundled sessions.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the repo root")
        .to_path_buf()
}

/// The bundled sample sessions folder.
pub fn sample_data() -> PathBuf {
    repo_root().join("sample_data")
}

/// The `gaitlab` binary of the build profile these tests were built with. `cargo test
/// --workspace` builds it (the cli package has integration tests, so cargo builds its binary).
pub fn gaitlab_bin() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test-exe> → target/<profile>/gaitlab
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps");
    let bin = profile_dir.join(format!("gaitlab{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.is_file(),
        "{} not found: run the end-to-end tests with `cargo test --workspace`, which builds the binary",
        bin.display()
    );
    bin
}

/// Runs `gaitlab ARGS…` and returns its output.
pub fn gaitlab(args: &[&str]) -> Output {
    Command::new(gaitlab_bin())
        .args(args)
        .output()
        .expect("gaitlab runs")
}
