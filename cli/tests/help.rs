//! Every subcommand answers `--help`; an unknown one is a usage error.
//! (Having an integration test here also makes `cargo test --workspace` build the real
//! `gaitlab` binary, which the end-to-end tests in `tests/` run.)

use std::process::Command;

const COMMANDS: [&str; 11] = [
    "run",
    "process",
    "inspect",
    "convert",
    "filter",
    "simulate",
    "gait",
    "scenario",
    "fit",
    "export",
    "sample-data",
];

#[test]
fn every_subcommand_has_help() {
    for c in COMMANDS {
        let out = Command::new(env!("CARGO_BIN_EXE_gaitlab"))
            .args([c, "--help"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{c} --help failed");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("Usage: gaitlab"), "{c} --help: {text}");
    }
}

#[test]
fn usage_errors_exit_nonzero() {
    let out = Command::new(env!("CARGO_BIN_EXE_gaitlab"))
        .arg("frobnicate")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "a usage error");
    let out = Command::new(env!("CARGO_BIN_EXE_gaitlab"))
        .args(["run"])
        .output()
        .unwrap();
    assert!(!out.status.success());
}
