//! `ecoscan`: the one command-line front door.
//!
//! Arguments are parsed raw by clap, then validated once into the library types
//! (`plant_sim::server::SimConfig`, `runtime::io_map::IoMap`, ...); everything after that
//! works on validated values. Errors are `anyhow` from here up to [`main`], which prints the
//! chain and exits non-zero.
//!
//! One module per command, each a leaf (no command module imports another):
//! `cmd_sim` (the simulator as a Modbus TCP device), `cmd_run` (the scan loop against a
//! device), `cmd_train` (co-simulated learning, [`ecoscan::train`]), `cmd_map` (check or
//! print an io_map), `demo` (the main job), `cmd_probe` (read every signal once),
//! `cmd_jitter` (wake-up lateness). What several of them share (shutdown signals, the
//! machine description, JSON reports) is in `cli_support`; `run_events` is `run`'s event
//! log and status line (a thread outside the scan); `opcua` is `run --opcua`'s OPC UA server
//! (cargo feature `opcua`, on by default); evaluation and pictures are in
//! the library ([`ecoscan::eval`], [`ecoscan::plot`]).

mod cli_support;
mod cmd_jitter;
mod cmd_map;
mod cmd_probe;
mod cmd_run;
mod cmd_sim;
mod cmd_train;
mod demo;
mod opcua;
mod run_events;

use clap::{Parser, Subcommand};

/// A soft-PLC that learns energy-optimal control of a hybrid bulk-good plant on-line.
#[derive(Debug, Parser)]
#[command(name = "ecoscan", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Serve the bulk-good plant simulator as a Modbus TCP device.
    Sim(cmd_sim::SimArgs),
    /// Run the scan loop against the Modbus TCP device of an io_map.toml.
    Run(cmd_run::RunArgs),
    /// Learn on the co-simulated plant (in process, virtual clock) and compare with the
    /// baselines: episodes.csv, summary.json, paper fig. 4-6.
    Train(cmd_train::TrainArgs),
    /// Validate an io_map.toml, print its register table, or list the control program's signals.
    #[command(subcommand)]
    Map(cmd_map::MapCommand),
    /// The main job (also what `ecoscan` alone runs): simulator process, scan loop over
    /// Modbus TCP, baselines and learner, a realtime phase, the comparison table.
    Demo(demo::DemoArgs),
    /// Read every signal of an io_map.toml once from a live device (outputs too; never
    /// writes) and show raw, engineering value and quality.
    Probe(cmd_probe::ProbeArgs),
    /// Measure the wake-up lateness of the scan's timing strategy on this machine.
    Jitter(cmd_jitter::JitterArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Sim(args)) => cmd_sim::run(args),
        Some(Command::Run(args)) => cmd_run::run(args),
        Some(Command::Map(cmd)) => cmd_map::run(cmd),
        Some(Command::Train(args)) => cmd_train::run(args),
        Some(Command::Demo(args)) => demo::run(args),
        Some(Command::Probe(args)) => cmd_probe::run(args),
        Some(Command::Jitter(args)) => cmd_jitter::run(args),
        None => demo::run(demo::DemoArgs::defaults()),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("ecoscan: error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
