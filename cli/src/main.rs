//! `gaitlab`: the command-line front of the workspace.
//!
//! Each subcommand lives in `commands/`; this file only parses arguments and maps outcomes to
//! exit codes (docs/outputs.md): 0 success, 1 usage or input error, 2 some sessions failed in a
//! batch (or a design or fit found no feasible gait).
//!
//! The CLI holds no science: it calls the library crates and writes what they return.

mod atomic;
mod batch;
mod commands;
mod controller_export;
mod figures;
mod report;
mod subject_fit;
mod tables;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "gaitlab",
    version,
    about = "Treadmill gait sessions to trusted metrics, a fitted walking model, reports and controller parameters",
    long_about = "gaitlab takes a rehabilitation lab's treadmill sessions (force plates + motion capture: \
C3D, force-plate CSV, OpenSim TRC/MOT, MCAP) to gait metrics, the thesis's gait-progression angle and \
push-off impulse, a subject-specific walking model, reports, and the parameters an exoskeleton controller loads.\n\n\
Conventions (lab frame, filters, thresholds, units) are in docs/ and repeated in every output."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Discover session folders, validate them and run the pipeline over each.
    Run(commands::run::RunArgs),
    /// Ingest + analysis of sessions: tables and summary.json per session.
    Process(commands::process::ProcessArgs),
    /// Describe a lab file: format, rates, channels, markers, plates, events.
    Inspect(commands::inspect::InspectArgs),
    /// Convert a trial file to OpenSim's TRC (markers) and MOT (ground reactions).
    Convert(commands::convert::ConvertArgs),
    /// Zero-lag Butterworth filtering of CSV columns.
    Filter(commands::filter::FilterArgs),
    /// Simulate the asymmetric biped walking model.
    Simulate(commands::simulate::SimulateArgs),
    /// Design a stable periodic gait of the model (`gait design`) or draw one (`gait show`).
    Gait(commands::gait::GaitArgs),
    /// Run the thesis's gait-stabilisation and speed-modulation scenarios.
    Scenario(commands::scenario::ScenarioArgs),
    /// Fit the walking model to a subject's session.
    Fit(commands::fit::FitArgs),
    /// Export fitted controller parameters for a gait-training robot.
    Export(commands::export::ExportArgs),
    /// Regenerate the bundled synthetic sample sessions (byte-identical to the committed ones),
    /// or synthesise a session from the walking model (`--from-gait`).
    SampleData(commands::sample_data::SampleDataArgs),
}

fn main() -> ExitCode {
    // clap's own exit code for a usage error is 2, which here means "some sessions failed"
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 1 } else { 0 });
        }
    };
    let name = |c: &Command| match c {
        Command::Process(_) => "process",
        Command::Inspect(_) => "inspect",
        Command::Convert(_) => "convert",
        Command::Filter(_) => "filter",
        Command::Simulate(_) => "simulate",
        Command::Gait(_) => "gait",
        Command::Scenario(_) => "scenario",
        Command::Fit(_) => "fit",
        Command::Export(_) => "export",
        Command::Run(_) => "run",
        Command::SampleData(_) => "sample-data",
    };
    let command_name = name(&cli.command);
    let outcome = match cli.command {
        Command::Run(args) => commands::run::run(&args),
        Command::Process(args) => commands::process::run(&args),
        Command::Filter(args) => commands::filter::run(&args),
        Command::Inspect(args) => commands::inspect::run(&args),
        Command::Convert(args) => commands::convert::run(&args),
        Command::Simulate(args) => commands::simulate::run(&args),
        Command::Gait(args) => commands::gait::run(&args),
        Command::Scenario(args) => commands::scenario::run(&args),
        Command::Fit(args) => commands::fit::run(&args),
        Command::Export(args) => commands::export::run(&args),
        Command::SampleData(args) => commands::sample_data::run(&args),
    };
    match outcome {
        Ok(commands::Outcome::AllOk) => ExitCode::SUCCESS,
        Ok(commands::Outcome::SomeFailed) => ExitCode::from(2),
        Err(failure) => {
            eprintln!("gaitlab {command_name}: {failure}");
            ExitCode::from(failure.exit_code())
        }
    }
}
