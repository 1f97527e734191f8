//! `ecoscan map check|table FILE`: validate an io_map.toml, or print the register table an
//! engineer hands to a PLC programmer (text, or CSV for PLC tooling).

use std::path::PathBuf;

use anyhow::anyhow;
use clap::Subcommand;
use runtime::io_map::{IoMap, plant_listing, register_table, register_table_csv};

/// Subcommands of `ecoscan map`.
#[derive(Debug, Subcommand)]
pub enum MapCommand {
    /// Validate FILE against the schema and the control program's needs; exit non-zero
    /// with every error (file, line, key) when it is not valid, else print the plant the
    /// control program will know (`[plant]`, defaults filled in, with units).
    Check {
        /// The io_map.toml to check.
        file: PathBuf,
    },
    /// Print the register table of FILE (0-based protocol address and 1-based notation).
    Table {
        /// The io_map.toml to print.
        file: PathBuf,
        /// Print CSV instead of an aligned text table.
        #[arg(long)]
        csv: bool,
    },
}

/// Run `ecoscan map ...`.
pub fn run(cmd: MapCommand) -> anyhow::Result<()> {
    match cmd {
        MapCommand::Check { file } => {
            let map = load(&file)?;
            println!(
                "{}: ok, {} signals, device {}",
                map.file(),
                map.len(),
                map.device().socket_addr()
            );
            print!("{}", plant_listing(map.plant()));
        }
        MapCommand::Table { file, csv } => {
            let map = load(&file)?;
            if csv {
                print!("{}", register_table_csv(&map));
            } else {
                print!("{}", register_table(&map));
            }
        }
    }
    Ok(())
}

/// Load and validate a map with every signal the control program needs.
pub fn load(file: &PathBuf) -> anyhow::Result<IoMap> {
    IoMap::load(file, runtime::process::required_signals(false))
        .map_err(|errors| anyhow!("{errors}"))
}
