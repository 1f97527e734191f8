//! `ecoscan train`: co-simulated on-line learning and its evaluation (paper 5.3–5.4).
//!
//! The same control program, interlocks and decoding as the scan loop run against the
//! simulator's register bank in memory ([`crate::cosim::InProcess`]) on the runtime's virtual
//! clock, as fast as the CPU goes. For each seed the `learner` controller learns from scratch;
//! `paper-baseline` and `rule` run on the same scenario and seeds. Seeds run in parallel on
//! std threads (one job per controller and seed, as many threads as cores).
//!
//! - [`config`]: the train config file, the scenario, the run's options.
//! - [`sim`]: one co-simulated run, with the plant's stock sampled at episode ends.
//! - [`jobs`]: every (controller, seed) job in parallel, their episode lines, `episodes.csv`.
//! - [`summary`]: `summary.json`'s figures.
//! - [`family`]: random plant scenarios from a seed, and the family's table.
//! - [`plot`]: paper fig. 4–6.
//!
//! # What is measured, and how (the numbers README reports)
//! - Energy: the device's total counted energy — every actuator including the rotary feeder,
//!   electrical plus instrument air as the scenario counts it (eq. 31–34) — because the energy
//!   limit ([`plant_sim::plant::energy_limit_for`]) is defined over the same stages. The supply
//!   stations' energy (what the controllers decide) is reported beside it.
//! - Inventory: every energy per litre here is inventory-corrected ([`crate::eval`]): each
//!   episode's energy plus the stock drawn down over it, the stock being the simulator's
//!   ground truth valued at the stages' best J/L of the plant in force, the vacuum pumps'
//!   cycles in progress at cost ([`crate::eval::Stock::embodied_kj`], [`crate::eval::Ledger`];
//!   material left in the plant is credited the same way).
//! - Limit: each controller's ratio is its corrected energy over the limit of the litres it
//!   delivered, each at the plant and demand in force when delivered; the scenario's
//!   `energy_limit_j_per_l` is the window's demand-weighted, time-integrated limit.
//! - Windows: a controller's figures are over the last [`WINDOW`] episodes (learned: after
//!   learning; the baselines are periodic from the first minutes on). Spill and shortfall are
//!   totals over the whole run.
//! - Settled: the first episode from which the 25-episode rolling mean of the learned
//!   controller's energy per litre (mean over seeds) stays within 2 % of its final value
//!   (the mean of the last [`WINDOW`] episodes).

pub mod config;
pub mod family;
pub mod jobs;
pub mod plot;
pub mod sim;
pub mod summary;

use std::path::{Path, PathBuf};

use anyhow::bail;
use plant_sim::plant::PumpModel;
use runtime::control::ControlConfig;
use runtime::control::learned::Learned;
use runtime::io_map::{IoMap, PumpKind};
use runtime::process::required_signals;
use runtime::scan::{Clock, ScanConfig};

pub use config::{TrainConfig, TrainOptions, TrainPriming, TrainScan, TrainScenario};
pub use jobs::{EpisodeLine, JobResult, per_episode, run_jobs, write_csv};
pub use summary::{ControllerSummary, ENERGY_BASIS, ScenarioSummary, Summary, summarize};

/// Episodes at the end of a run over which a controller is evaluated.
pub const WINDOW: usize = 50;
/// Rolling window of the settling criterion (episodes).
pub const SETTLE_WINDOW: usize = 25;
/// Band of the settling criterion (fraction of the final value).
pub const SETTLE_BAND: f64 = 0.02;

/// Load the repository's io_map with the lockstep signals.
///
/// # Errors
/// The map's own errors.
pub fn load_map(path: &Path) -> anyhow::Result<IoMap> {
    IoMap::load(path, required_signals(true)).map_err(|errors| anyhow::anyhow!("{errors}"))
}

/// The scan configuration of a train config.
pub fn scan_config(c: &TrainConfig, map: &IoMap) -> ScanConfig {
    ScanConfig {
        plant_cycle_s: c.scan.cycle_s,
        device_step_s: c.scan.device_step_s,
        clock: Clock::Virtual,
        episode_s: c.scan.episode_s,
        control: ControlConfig {
            decision_period_s: c.scan.decision_period_s,
            plant: c.plant(map.plant()),
            ..ControlConfig::default()
        },
        ..ScanConfig::default()
    }
}

/// The retain file of a learner seed.
pub fn retain_path(dir: &Path, seed: u32) -> PathBuf {
    dir.join(format!("learner-seed-{seed}.retain"))
}

/// The retain kind tag of a learner configuration ([`Learned::retain_kind`]).
pub fn retain_kind(l: &Learned) -> u32 {
    l.retain_kind()
}

/// Run one scenario end to end: jobs, CSV, pictures; returns its summary.
///
/// # Errors
/// Any job's, the CSV's or a picture's error.
pub fn train_scenario(
    map: &IoMap,
    o: &TrainOptions,
    out: &Path,
    prefix: &str,
    plots: bool,
) -> anyhow::Result<ScenarioSummary> {
    if o.episodes == 0 || o.seeds == 0 {
        bail!("--episodes and --seeds must be at least 1");
    }
    // The pump kind is a data-sheet fact the plant's engineer writes into its plant file
    // (`[plant.vacuum_pump_N] kind`): training on a simulated plant of either kind, the plant
    // file says the kind it has. The learner is never told it (nor anything of the plant).
    let mut o = o.clone();
    o.config.pump_kind = Some(match o.scenario.scenario.pump_model {
        PumpModel::Container => PumpKind::Container,
        PumpModel::Direct => PumpKind::Direct,
    });
    let o = &o;
    let results = run_jobs(map, o)?;
    write_csv(&out.join(format!("{prefix}episodes.csv")), &results)?;
    let summary = summarize(&results, o, o.seeds, map.plant());
    if plots {
        plot::figures(out, prefix, &results, &summary)?;
    }
    Ok(summary)
}
