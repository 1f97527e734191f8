//! `ecoscan train`: co-simulated on-line learning and its evaluation (issue 5, paper 5.3–5.4).
//!
//! The same control program, interlocks and decoding as the scan loop run against the
//! simulator's register bank in memory ([`crate::cosim::InProcess`]) on the runtime's virtual
//! clock, as fast as the CPU goes. For each seed the `learner` controller learns from scratch;
//! `paper-baseline` and `rule` run on the same scenario and seeds. Seeds run in parallel on
//! std threads (one job per controller and seed, as many threads as cores).
//!
//! # What is measured, and how (the numbers README reports)
//! - Energy: the device's total counted energy — every actuator including the rotary feeder,
//!   electrical plus instrument air as the scenario counts it (eq. 31–34) — because the energy
//!   limit ([`plant_sim::plant::energy_limit`]) is defined over the same stages. The supply
//!   stations' energy (what the controllers decide) is reported beside it.
//! - Inventory: a controller that ends a window with less material in the plant than it
//!   started with has delivered some litres without paying for moving them. Every energy per
//!   litre here is *inventory-corrected*: the window's energy plus the stock drawn down, each
//!   storage's litres valued at the best specific energy of the stages that moved them there
//!   ([`sim::Stock::embodied_kj`]; material left in the plant is credited the same way).
//! - Windows: a controller's figures are over the last [`WINDOW`] episodes (learned: after
//!   learning; the baselines are periodic from the first minutes on). Spill and shortfall are
//!   totals over the whole run.
//! - Settled: the first episode from which the 25-episode rolling mean of the learned
//!   controller's energy per litre (mean over seeds) stays within 2 % of its final value
//!   (the mean of the last [`WINDOW`] episodes).

pub mod plot;
pub mod sim;

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context as _, bail};
use plant_sim::params::Params;
use plant_sim::plant::EnergyLimit;
use plant_sim::scenario::Scenario;
use runtime::control::learned::{Learned, LearnedConfig, SignalRanges};
use runtime::control::{ControlConfig, ControllerKind, PlantConstants};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::retain::{self, Retained};
use runtime::scan::{Clock, ScanConfig};
use serde::{Deserialize, Serialize};

use sim::{RunRows, Stock};

/// Episodes at the end of a run over which a controller is evaluated.
pub const WINDOW: usize = 50;
/// Rolling window of the settling criterion (episodes).
pub const SETTLE_WINDOW: usize = 25;
/// Band of the settling criterion (fraction of the final value).
pub const SETTLE_BAND: f64 = 0.02;

/// Timing of the co-simulation (`[scan]` of a train config file).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainScan {
    /// Scan cycle in plant time (s).
    pub cycle_s: f64,
    /// The simulator's integration step (s); the cycle must be a whole number of steps.
    pub device_step_s: f64,
    /// Decision period (s).
    pub decision_period_s: f64,
    /// Episode length (s), 15 in the paper.
    pub episode_s: f64,
}

impl Default for TrainScan {
    /// 100 ms scans with 100 ms device steps: the simulator integrates exactly with steps up
    /// to 0.5 s when on-times are whole steps; 100 ms makes every priming time a whole number
    /// of 0.1 s (pump 1's full 4.575 s becomes 4.6 s), and 450 episodes × 10 seeds × 3
    /// controllers take a few seconds on two cores.
    fn default() -> Self {
        TrainScan {
            cycle_s: 0.1,
            device_step_s: 0.1,
            decision_period_s: 0.5,
            episode_s: 15.0,
        }
    }
}

/// A train configuration file: `[scan]`, `[priming]` and `[learner]` (all optional).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Co-simulation timing.
    pub scan: TrainScan,
    /// The priming-time setpoint ranges of the control program (and so of the learner).
    pub priming: TrainPriming,
    /// The learner.
    pub learner: LearnedConfig,
}

/// The longest priming time the control program accepts per pump (`[priming]`): the
/// setpoint ranges `0..=max` the learner is told about.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainPriming {
    /// Vacuum pump 1 (s).
    pub vacuum_pump_1_max_s: f64,
    /// Vacuum pump 2 (s).
    pub vacuum_pump_2_max_s: f64,
}

impl Default for TrainPriming {
    fn default() -> Self {
        let p = PlantConstants::default();
        TrainPriming {
            vacuum_pump_1_max_s: p.vacuum_pump_1.max_on_s,
            vacuum_pump_2_max_s: p.vacuum_pump_2.max_on_s,
        }
    }
}

impl TrainConfig {
    /// The plant as the control program knows it, with this config's priming ranges.
    pub fn plant(&self) -> PlantConstants {
        let mut p = PlantConstants::default();
        p.vacuum_pump_1.max_on_s = self.priming.vacuum_pump_1_max_s;
        p.vacuum_pump_2.max_on_s = self.priming.vacuum_pump_2_max_s;
        p
    }

    /// Read a TOML train config.
    ///
    /// # Errors
    /// The file and the key that is wrong.
    pub fn load(path: &Path) -> anyhow::Result<TrainConfig> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read train config", path.display()))?;
        let c: TrainConfig =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        for (key, v) in [
            ("priming.vacuum_pump_1_max_s", c.priming.vacuum_pump_1_max_s),
            ("priming.vacuum_pump_2_max_s", c.priming.vacuum_pump_2_max_s),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
                anyhow::bail!("{}: {key} = {v}: must be in (0, 3600] s", path.display());
            }
        }
        Ok(c)
    }
}

/// Which plant a run trains on.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainScenario {
    /// Name in reports (`nominal`, `drift` or the file).
    pub name: String,
    /// The scenario (its step is replaced by the config's device step).
    pub scenario: Scenario,
    /// Plant time of a parameter change (drift), if any.
    pub change_at_s: Option<f64>,
}

impl TrainScenario {
    /// The nominal plant.
    pub fn nominal() -> Self {
        TrainScenario {
            name: "nominal".into(),
            scenario: Scenario::nominal(),
            change_at_s: None,
        }
    }

    /// The drift scenario with its change after `episodes` episodes of `episode_s`.
    pub fn drift(episodes: u32, episode_s: f64) -> Self {
        let at = f64::from(episodes) * episode_s;
        TrainScenario {
            name: "drift".into(),
            scenario: Scenario::drift_at(at),
            change_at_s: Some(at),
        }
    }

    /// A scenario file.
    ///
    /// # Errors
    /// The scenario's own error (file, line, key).
    pub fn file(path: &Path) -> anyhow::Result<Self> {
        let scenario = Scenario::load(path)?;
        let change_at_s = scenario.changes.first().map(|c| c.at_s);
        Ok(TrainScenario {
            name: path.display().to_string(),
            scenario,
            change_at_s,
        })
    }
}

/// Everything a training run needs.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// Episodes per run.
    pub episodes: u32,
    /// Seeds 0..seeds.
    pub seeds: u32,
    /// Configuration.
    pub config: TrainConfig,
    /// Plant.
    pub scenario: TrainScenario,
    /// Worker threads (0 = one per core).
    pub threads: usize,
    /// Retain directory for the learners' weights (None = no persistence).
    pub retain_dir: Option<PathBuf>,
    /// Save the weights every this many episodes (and at the end).
    pub retain_every: u32,
    /// Resume each seed's learner from its retain file when present.
    pub resume: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// Stop each learner after this many episodes without the final save (tests: a kill).
    pub kill_after: Option<u32>,
}

/// One episode of one controller and seed, as written to `episodes.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpisodeLine {
    /// Controller name.
    pub controller: &'static str,
    /// Seed.
    pub seed: u32,
    /// Episode, from 1.
    pub episode: u32,
    /// Total counted energy, all actuators (kJ).
    pub energy_kj: f64,
    /// Supply stations' energy (kJ).
    pub supply_energy_kj: f64,
    /// Energy corrected for the change of stock (kJ).
    pub energy_corrected_kj: f64,
    /// Volume delivered (L).
    pub volume_l: f64,
    /// Reward of eq. 35 (runtime's weights) over the episode.
    pub reward: f64,
    /// Spilled (L).
    pub spill_l: f64,
    /// Demand shortfall (L).
    pub shortfall_l: f64,
    /// Per vacuum pump: cycles that ended in the episode.
    pub pump_cycles: [u64; 2],
    /// Per vacuum pump: summed on-time of those cycles (s).
    pub pump_on_s: [f64; 2],
    /// Metered energy per actuator (kJ).
    pub energy_by_actuator_kj: runtime::episode::ActuatorEnergy,
}

/// The result of one job.
#[derive(Debug, Clone)]
pub struct JobResult {
    /// Controller.
    pub controller: &'static str,
    /// Seed.
    pub seed: u32,
    /// Episodes (numbered from the first episode of this run).
    pub lines: Vec<EpisodeLine>,
    /// Episode number of the first line minus one (resumed learners start later).
    pub first_episode: u32,
}

/// Mean and standard deviation over seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one seed).
    pub sd: f64,
}

impl Stat {
    fn of(xs: &[f64]) -> Stat {
        let n = xs.len().max(1) as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = if xs.len() > 1 {
            xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
        } else {
            0.0
        };
        Stat {
            mean,
            sd: var.sqrt(),
        }
    }
}

/// One controller's figures in `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ControllerSummary {
    /// Metered energy per episode over the window, all actuators (kJ).
    pub energy_kj_per_episode: Stat,
    /// Inventory-corrected energy per episode over the window (kJ).
    pub energy_corrected_kj_per_episode: Stat,
    /// Supply stations' energy per episode over the window (kJ).
    pub supply_energy_kj_per_episode: Stat,
    /// Volume delivered per episode over the window (L).
    pub volume_l_per_episode: Stat,
    /// Inventory-corrected energy per litre over the window (J/L).
    pub energy_j_per_l: Stat,
    /// `energy_j_per_l` over the limit.
    pub energy_vs_limit: Stat,
    /// Spilled over the whole run (L).
    pub spill_l: Stat,
    /// Demand shortfall over the whole run (L).
    pub shortfall_l: Stat,
    /// Reward (eq. 35, runtime weights) per episode over the window.
    pub reward_per_episode: Stat,
    /// Mean on-time of vacuum pump 1's cycles over the window (s): what the controller
    /// actually primes it for (4.6 s is a full cycle on the nominal plant at 100 ms scans).
    pub vacuum_pump_1_mean_on_s: Stat,
    /// The same for vacuum pump 2 (9.5 s full on the nominal plant).
    pub vacuum_pump_2_mean_on_s: Stat,
    /// Metered energy per episode over the window, by actuator (kJ; belt conveyor, vibration
    /// conveyor, vacuum pump 1, vacuum pump 2, rotary feeder; air included when counted).
    pub energy_by_actuator_kj_per_episode: [Stat; 5],
}

/// The figures of one scenario (the top level of `summary.json`, and its `drift` part).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioSummary {
    /// Scenario name.
    pub scenario: String,
    /// Episodes per run.
    pub episodes: u32,
    /// Seeds.
    pub seeds: u32,
    /// Episodes of the evaluation window (after the change, for drift).
    pub window_episodes: usize,
    /// First episode of the window (1-based).
    pub window_first_episode: u32,
    /// The conventional program.
    pub paper_baseline: ControllerSummary,
    /// The engineer's rule.
    pub rule: ControllerSummary,
    /// The learned controller.
    pub learned: ControllerSummary,
    /// The energy limit at the window's plant and demand (J/L).
    pub energy_limit_j_per_l: f64,
    /// The energy limit per episode at the demand (kJ).
    pub energy_limit_kj_per_episode: f64,
    /// The energy limit per episode at plant time 0 (kJ); differs from
    /// `energy_limit_kj_per_episode` when the scenario changes the plant.
    pub initial_energy_limit_kj_per_episode: f64,
    /// The attainable limit per episode after the change (kJ).
    pub attainable_limit_kj_per_episode: f64,
    /// The limit with pump on-times confined to the priming setpoint ranges (J/L); equal to
    /// `energy_limit_j_per_l` when every full cycle fits in its range.
    pub attainable_limit_j_per_l: f64,
    /// Learned energy per litre over the attainable limit.
    pub energy_vs_attainable_limit: f64,
    /// As `resettled_episodes_after_change`, against 1.05 × the attainable limit.
    pub resettled_to_attainable_episodes_after_change: Option<u32>,
    /// Learned energy per litre over the limit (mean over seeds).
    pub energy_vs_limit: f64,
    /// `1 − learned / paper_baseline` energy per litre (%).
    pub energy_reduction_vs_paper_baseline_pct: f64,
    /// `1 − limit / paper_baseline` (%): the largest saving any controller could show.
    pub possible_reduction_vs_paper_baseline_pct: f64,
    /// `1 − learned / rule` energy per litre (%).
    pub energy_reduction_vs_rule_pct: f64,
    /// Learned volume delivered per episode over paper_baseline's.
    pub volume_ratio_vs_paper_baseline: f64,
    /// Settled episode (see the module header); None if it never settles.
    pub settled_episode: Option<u32>,
    /// For a scenario with a change: episodes after the change until the learned
    /// controller's 25-episode rolling energy per litre is ≤ 1.05 × the changed plant's limit
    /// and stays there; None if it never is.
    pub resettled_episodes_after_change: Option<u32>,
    /// Episode of the change, if any.
    pub change_episode: Option<u32>,
    /// `rule` energy per litre over the limit (mean).
    pub rule_vs_limit: f64,
    /// `paper-baseline` energy per litre over the limit (mean).
    pub paper_baseline_vs_limit: f64,
}

/// What the command writes as `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Episodes per run.
    pub episodes: u32,
    /// Seeds.
    pub seeds: u32,
    /// Scan cycle (s).
    pub cycle_s: f64,
    /// Device step (s).
    pub device_step_s: f64,
    /// Decision period (s).
    pub decision_period_s: f64,
    /// Episode length (s).
    pub episode_s: f64,
    /// What the energy figures count.
    pub energy_basis: &'static str,
    /// The main scenario's figures (flattened to the top level).
    #[serde(flatten)]
    pub main: ScenarioSummary,
    /// The drift scenario's figures, when run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift: Option<ScenarioSummary>,
}

/// Energy basis text in the summary.
pub const ENERGY_BASIS: &str = "device total: all actuators incl. rotary feeder, electrical + instrument air as the scenario counts it; energy per litre inventory-corrected (stock valued at the stages' best J/L)";

/// Load the repository's io_map with the lockstep signals.
///
/// # Errors
/// The map's own errors.
pub fn load_map(path: &Path) -> anyhow::Result<IoMap> {
    IoMap::load(path, required_signals(true)).map_err(|errors| anyhow::anyhow!("{errors}"))
}

/// The scan configuration of a train config.
pub fn scan_config(c: &TrainConfig) -> ScanConfig {
    ScanConfig {
        plant_cycle_s: c.scan.cycle_s,
        device_step_s: c.scan.device_step_s,
        clock: Clock::Virtual,
        episode_s: c.scan.episode_s,
        control: ControlConfig {
            decision_period_s: c.scan.decision_period_s,
            plant: c.plant(),
            ..ControlConfig::default()
        },
        ..ScanConfig::default()
    }
}

/// The retain file of a learner seed.
pub fn retain_path(dir: &Path, seed: u32) -> PathBuf {
    dir.join(format!("learner-seed-{seed}.retain"))
}

/// The retain kind tag of a learner configuration: CRC-32 of its state choice and snapshot
/// length.
pub fn retain_kind(l: &Learned) -> u32 {
    l.retain_kind()
}

/// Valuation of stock (J/L per stage: belt, pump 1, vibration conveyor, pump 2).
fn stage_values(limit: &EnergyLimit) -> [f64; 4] {
    let a = limit.count_air;
    [
        limit.belt_conveyor.total_j_per_l(a),
        limit.vacuum_pump_1.total_j_per_l(a),
        limit.vibration_conveyor.total_j_per_l(a),
        limit.vacuum_pump_2.total_j_per_l(a),
    ]
}

/// The energy limit when each vacuum pump's on-time is confined to its priming setpoint's
/// range (`max_on_s`): when a pump conveys slower than nominal its container is full only
/// after the longest priming time a controller may set, and the plant's limit
/// ([`plant_sim::plant::energy_limit`], full cycles) cannot be reached by any controller.
pub fn attainable_limit_j_per_l(
    p: &Params,
    demand_l_per_s: f64,
    count_air: bool,
    max_on_s: [f64; 2],
) -> f64 {
    let limit = plant_sim::plant::energy_limit(p, demand_l_per_s, count_air);
    let curves = [
        plant_sim::plant::PumpCurve::vacuum_pump_1(p),
        plant_sim::plant::PumpCurve::vacuum_pump_2(p),
    ];
    let stages = [limit.vacuum_pump_1, limit.vacuum_pump_2];
    let mut total = limit.total_j_per_l();
    for ((curve, stage), max_on) in curves.iter().zip(stages).zip(max_on_s) {
        let full = curve.full_after_s();
        if !(full.is_finite() && full > max_on) {
            continue;
        }
        // Power (W) from the full-cycle figure, then the best cycle within the range.
        let per_s = stage.total_j_per_l(count_air) * curve.capacity_l / full;
        let moved = curve.conveyed_l(max_on).min(curve.capacity_l);
        let capped = if moved > 0.0 {
            per_s * max_on / moved
        } else {
            f64::INFINITY
        };
        total += capped - stage.total_j_per_l(count_air);
    }
    total
}

/// The plant's parameters in force after all changes, and the demand then (L/s).
fn final_plant(s: &Scenario) -> (Params, f64) {
    let mut p = s.params;
    for c in &s.changes {
        c.params.apply(&mut p);
    }
    let t = s.changes.last().map_or(0.0, |c| c.at_s + 1.0);
    (p, s.demand.at(t) * p.demand_factor)
}

fn lines_of(
    controller: &'static str,
    seed: u32,
    first: u32,
    rows: &RunRows,
    values: [f64; 4],
) -> Vec<EpisodeLine> {
    let mut before: Stock = rows.stock_start;
    let mut cycles_before = [(0u64, 0.0f64); 2];
    rows.episodes
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let r = &row.record;
            let corrected =
                r.energy_total_kj + before.embodied_kj(values) - row.stock_end.embodied_kj(values);
            before = row.stock_end;
            let mut pump_cycles = [0u64; 2];
            let mut pump_on_s = [0.0f64; 2];
            for (k, (&(n, t), &(n0, t0))) in
                row.pump_cycles_end.iter().zip(&cycles_before).enumerate()
            {
                pump_cycles[k] = n.saturating_sub(n0);
                pump_on_s[k] = (t - t0).max(0.0);
            }
            cycles_before = row.pump_cycles_end;
            EpisodeLine {
                controller,
                seed,
                episode: first + i as u32 + 1,
                energy_kj: r.energy_total_kj,
                supply_energy_kj: r.energy_kj,
                energy_corrected_kj: corrected,
                volume_l: r.volume_l,
                reward: r.reward,
                spill_l: r.spill_l,
                shortfall_l: r.shortfall_l,
                pump_cycles,
                pump_on_s,
                energy_by_actuator_kj: r.energy_by_actuator_kj,
            }
        })
        .collect()
}

/// Run every job (3 controllers × seeds) and return the results in (controller, seed) order.
///
/// # Errors
/// A scanner, learner or retain error of any job.
pub fn run_jobs(map: &IoMap, o: &TrainOptions) -> anyhow::Result<Vec<JobResult>> {
    let mut scenario = o.scenario.scenario.clone();
    scenario.params.step_s = o.config.scan.device_step_s;
    let cfg = scan_config(&o.config);
    let limit0 = plant_sim::plant::energy_limit(
        &scenario.params,
        scenario.demand.at(0.0) * scenario.params.demand_factor,
        scenario.count_air,
    );
    let values = stage_values(&limit0);
    let jobs: Vec<(ControllerKind, u32)> = ControllerKind::ALL
        .into_iter()
        .flat_map(|c| (0..o.seeds).map(move |s| (c, s)))
        .collect();
    let threads = if o.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        o.threads
    }
    .min(jobs.len().max(1));
    let bar = if o.progress {
        let b = indicatif::ProgressBar::new(jobs.len() as u64 * u64::from(o.episodes));
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} episodes ({per_sec}) {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_message(o.scenario.name.clone());
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<anyhow::Result<JobResult>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(controller, seed)) = jobs.get(i) else {
                        break;
                    };
                    let r = run_job(map, o, &scenario, &cfg, controller, seed, values, &bar);
                    if let Ok(mut all) = results.lock() {
                        all[i] = Some(r);
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    let all = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a training thread panicked"))?;
    all.into_iter()
        .map(|r| r.unwrap_or_else(|| Err(anyhow::anyhow!("a training job did not finish"))))
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn run_job(
    map: &IoMap,
    o: &TrainOptions,
    scenario: &Scenario,
    cfg: &ScanConfig,
    kind: ControllerKind,
    seed: u32,
    values: [f64; 4],
    bar: &indicatif::ProgressBar,
) -> anyhow::Result<JobResult> {
    let mut sc = scenario.clone();
    sc.seed = u64::from(seed);
    let plant = o.config.plant();
    let controller = kind.name();
    if kind != ControllerKind::Learner {
        let c = kind.build(&plant, u64::from(seed))?;
        let rows = sim::run_episodes(map, &sc, c, cfg, o.episodes, |_, _| {
            bar.inc(1);
            true
        })?;
        return Ok(JobResult {
            controller,
            seed,
            lines: lines_of(controller, seed, 0, &rows, values),
            first_episode: 0,
        });
    }
    let lc = LearnedConfig {
        ranges: SignalRanges::of(&plant),
        ..o.config.learner
    };
    let mut learned = Learned::new(lc, u64::from(seed))?;
    let kind = retain_kind(&learned);
    let file = o.retain_dir.as_ref().map(|d| retain_path(d, seed));
    let mut first = 0u32;
    if let (Some(file), true) = (&file, o.resume)
        && let Some(r) = retain::load_expecting(file, kind, learned.snapshot_len())?
    {
        learned
            .restore(&r.payload)
            .with_context(|| format!("{}: refusing the retained learner", file.display()))?;
        first = u32::try_from(r.episodes)
            .unwrap_or(u32::MAX)
            .min(o.episodes);
        bar.inc(u64::from(first));
    }
    let remaining = o.episodes - first;
    let mut error: Option<anyhow::Error> = None;
    let save = |l: &Learned, episodes: u32| -> anyhow::Result<()> {
        if let Some(file) = &file {
            retain::save(
                file,
                &Retained {
                    kind,
                    episodes: u64::from(episodes),
                    payload: l.export(),
                },
            )?;
        }
        Ok(())
    };
    let rows = sim::run_episodes(map, &sc, learned, cfg, remaining, |e, l| {
        bar.inc(1);
        let done = first + e;
        if o.kill_after == Some(done) {
            return false;
        }
        let every = o.retain_every.max(1);
        if (done.is_multiple_of(every) || e == remaining)
            && let Err(err) = save(l, done)
        {
            error = Some(err);
            return false;
        }
        true
    })?;
    if let Some(e) = error {
        return Err(e);
    }
    Ok(JobResult {
        controller,
        seed,
        lines: lines_of(controller, seed, first, &rows, values),
        first_episode: first,
    })
}

/// Per-controller, per-episode mean over seeds of a field.
pub fn mean_curve(
    results: &[JobResult],
    controller: &str,
    f: impl Fn(&EpisodeLine) -> f64,
) -> Vec<(u32, Vec<f64>)> {
    let mut by_ep: std::collections::BTreeMap<u32, Vec<f64>> = Default::default();
    for j in results.iter().filter(|j| j.controller == controller) {
        for l in &j.lines {
            by_ep.entry(l.episode).or_default().push(f(l));
        }
    }
    by_ep.into_iter().collect()
}

fn summarize_controller(
    results: &[JobResult],
    controller: &str,
    window: std::ops::RangeInclusive<u32>,
    limit_j_per_l: f64,
) -> ControllerSummary {
    let mut e = Vec::new();
    let mut ec = Vec::new();
    let mut es = Vec::new();
    let mut v = Vec::new();
    let mut jl = Vec::new();
    let mut sp = Vec::new();
    let mut sh = Vec::new();
    let mut rw = Vec::new();
    let mut on = [Vec::new(), Vec::new()];
    let mut by: [Vec<f64>; 5] = Default::default();
    for j in results.iter().filter(|j| j.controller == controller) {
        let w: Vec<&EpisodeLine> = j
            .lines
            .iter()
            .filter(|l| window.contains(&l.episode))
            .collect();
        let n = w.len().max(1) as f64;
        let sum = |f: &dyn Fn(&EpisodeLine) -> f64| w.iter().map(|l| f(l)).sum::<f64>();
        e.push(sum(&|l| l.energy_kj) / n);
        ec.push(sum(&|l| l.energy_corrected_kj) / n);
        es.push(sum(&|l| l.supply_energy_kj) / n);
        v.push(sum(&|l| l.volume_l) / n);
        rw.push(sum(&|l| l.reward) / n);
        let vol = sum(&|l| l.volume_l);
        jl.push(if vol > 0.0 {
            1000.0 * sum(&|l| l.energy_corrected_kj) / vol
        } else {
            f64::INFINITY
        });
        for (k, on_k) in on.iter_mut().enumerate() {
            let cycles: u64 = w.iter().map(|l| l.pump_cycles[k]).sum();
            let total: f64 = w.iter().map(|l| l.pump_on_s[k]).sum();
            if cycles > 0 {
                on_k.push(total / cycles as f64);
            }
        }
        for (i, v) in by.iter_mut().enumerate() {
            v.push(sum(&|l| actuator(&l.energy_by_actuator_kj, i)) / n);
        }
        sp.push(j.lines.iter().map(|l| l.spill_l).sum());
        sh.push(j.lines.iter().map(|l| l.shortfall_l).sum());
    }
    let ratio: Vec<f64> = jl.iter().map(|x| x / limit_j_per_l).collect();
    ControllerSummary {
        energy_kj_per_episode: Stat::of(&e),
        energy_corrected_kj_per_episode: Stat::of(&ec),
        supply_energy_kj_per_episode: Stat::of(&es),
        volume_l_per_episode: Stat::of(&v),
        energy_j_per_l: Stat::of(&jl),
        energy_vs_limit: Stat::of(&ratio),
        spill_l: Stat::of(&sp),
        shortfall_l: Stat::of(&sh),
        reward_per_episode: Stat::of(&rw),
        vacuum_pump_1_mean_on_s: Stat::of(&on[0]),
        vacuum_pump_2_mean_on_s: Stat::of(&on[1]),
        energy_by_actuator_kj_per_episode: [
            Stat::of(&by[0]),
            Stat::of(&by[1]),
            Stat::of(&by[2]),
            Stat::of(&by[3]),
            Stat::of(&by[4]),
        ],
    }
}

/// Actuator `i` of [`ControllerSummary::energy_by_actuator_kj_per_episode`]'s order.
fn actuator(e: &runtime::episode::ActuatorEnergy, i: usize) -> f64 {
    match i {
        0 => e.belt_conveyor,
        1 => e.vibration_conveyor,
        2 => e.vacuum_pump_1,
        3 => e.vacuum_pump_2,
        _ => e.rotary_feeder,
    }
}

/// Rolling energy per litre (inventory-corrected) of the seed-mean learned curve.
fn rolling_j_per_l(results: &[JobResult], from: u32) -> Vec<(u32, f64)> {
    let e = mean_curve(results, "learner", |l| l.energy_corrected_kj);
    let v = mean_curve(results, "learner", |l| l.volume_l);
    let pts: Vec<(u32, f64, f64)> = e
        .iter()
        .zip(&v)
        .filter(|((ep, _), _)| *ep >= from)
        .map(|((ep, es), (_, vs))| (*ep, es.iter().sum::<f64>(), vs.iter().sum::<f64>()))
        .collect();
    pts.windows(SETTLE_WINDOW)
        .map(|w| {
            let es: f64 = w.iter().map(|p| p.1).sum();
            let vs: f64 = w.iter().map(|p| p.2).sum();
            (
                w[0].0,
                if vs > 0.0 {
                    1000.0 * es / vs
                } else {
                    f64::INFINITY
                },
            )
        })
        .collect()
}

/// First start of a rolling window from which every later window satisfies `ok`.
fn first_from_which(rolling: &[(u32, f64)], ok: impl Fn(f64) -> bool) -> Option<u32> {
    let mut first = None;
    for &(ep, x) in rolling.iter().rev() {
        if ok(x) {
            first = Some(ep);
        } else {
            break;
        }
    }
    first
}

/// The summary of one scenario's results.
pub fn summarize(results: &[JobResult], o: &TrainOptions, seeds: u32) -> ScenarioSummary {
    let episodes = o.episodes;
    let first_window = episodes.saturating_sub(WINDOW as u32) + 1;
    let window = first_window..=episodes;
    let mut sc = o.scenario.scenario.clone();
    sc.params.step_s = o.config.scan.device_step_s;
    let (p_end, demand_end) = final_plant(&sc);
    let limit = plant_sim::plant::energy_limit(&p_end, demand_end, sc.count_air);
    let limit_j_per_l = limit.total_j_per_l();
    let demand_0 = sc.demand.at(0.0) * sc.params.demand_factor;
    let initial_limit_kj = plant_sim::plant::energy_limit(&sc.params, demand_0, sc.count_air)
        .total_j_per_l()
        * demand_0
        * o.config.scan.episode_s
        / 1000.0;
    let plant = o.config.plant();
    let attainable = attainable_limit_j_per_l(
        &p_end,
        demand_end,
        sc.count_air,
        [plant.vacuum_pump_1.max_on_s, plant.vacuum_pump_2.max_on_s],
    );
    let base = summarize_controller(results, "paper-baseline", window.clone(), limit_j_per_l);
    let rule = summarize_controller(results, "rule", window.clone(), limit_j_per_l);
    let learned = summarize_controller(results, "learner", window.clone(), limit_j_per_l);
    let pct = |a: f64, b: f64| 100.0 * (1.0 - a / b);
    let change_episode = o
        .scenario
        .change_at_s
        .map(|t| (t / o.config.scan.episode_s).round() as u32);
    let rolling = rolling_j_per_l(results, 1);
    let final_j = learned.energy_j_per_l.mean;
    let settled_episode = first_from_which(&rolling, |x| {
        x.is_finite() && final_j.is_finite() && (x - final_j).abs() <= SETTLE_BAND * final_j
    });
    let resettle = |bound: f64| {
        change_episode.and_then(|c| {
            let after = rolling_j_per_l(results, c + 1);
            first_from_which(&after, |x| x <= 1.05 * bound).map(|ep| ep - c - 1)
        })
    };
    let resettled_episodes_after_change = resettle(limit_j_per_l);
    let resettled_to_attainable_episodes_after_change = resettle(attainable);
    ScenarioSummary {
        scenario: o.scenario.name.clone(),
        episodes,
        seeds,
        window_episodes: WINDOW.min(episodes as usize),
        window_first_episode: first_window,
        energy_limit_j_per_l: limit_j_per_l,
        energy_limit_kj_per_episode: limit_j_per_l * demand_end * o.config.scan.episode_s / 1000.0,
        energy_vs_limit: final_j / limit_j_per_l,
        attainable_limit_j_per_l: attainable,
        initial_energy_limit_kj_per_episode: initial_limit_kj,
        attainable_limit_kj_per_episode: attainable * demand_end * o.config.scan.episode_s / 1000.0,
        energy_vs_attainable_limit: final_j / attainable,
        resettled_to_attainable_episodes_after_change,
        energy_reduction_vs_paper_baseline_pct: pct(final_j, base.energy_j_per_l.mean),
        possible_reduction_vs_paper_baseline_pct: pct(limit_j_per_l, base.energy_j_per_l.mean),
        energy_reduction_vs_rule_pct: pct(final_j, rule.energy_j_per_l.mean),
        volume_ratio_vs_paper_baseline: learned.volume_l_per_episode.mean
            / base.volume_l_per_episode.mean,
        settled_episode,
        resettled_episodes_after_change,
        change_episode,
        rule_vs_limit: rule.energy_j_per_l.mean / limit_j_per_l,
        paper_baseline_vs_limit: base.energy_j_per_l.mean / limit_j_per_l,
        paper_baseline: base,
        rule,
        learned,
    }
}

/// Mean on-time of a pump's cycles in an episode (s, 3 decimals); empty when none ended.
fn mean_on(l: &EpisodeLine, pump: usize) -> String {
    match l.pump_cycles[pump] {
        0 => String::new(),
        n => format!("{:.3}", l.pump_on_s[pump] / n as f64),
    }
}

/// Write `episodes.csv` (one line per controller, seed and episode).
///
/// # Errors
/// The file that could not be written.
pub fn write_csv(path: &Path, results: &[JobResult]) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let mut s = String::from(
        "controller,seed,episode,energy_kj,supply_energy_kj,energy_corrected_kj,volume_l,reward,spill_l,shortfall_l,vacuum_pump_1_cycles,vacuum_pump_1_mean_on_s,vacuum_pump_2_cycles,vacuum_pump_2_mean_on_s,energy_belt_conveyor_kj,energy_vibration_conveyor_kj,energy_vacuum_pump_1_kj,energy_vacuum_pump_2_kj,energy_rotary_feeder_kj\n",
    );
    for j in results {
        for l in &j.lines {
            let _ = writeln!(
                s,
                "{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6}",
                l.controller,
                l.seed,
                l.episode,
                l.energy_kj,
                l.supply_energy_kj,
                l.energy_corrected_kj,
                l.volume_l,
                l.reward,
                l.spill_l,
                l.shortfall_l,
                l.pump_cycles[0],
                mean_on(l, 0),
                l.pump_cycles[1],
                mean_on(l, 1),
                l.energy_by_actuator_kj.belt_conveyor,
                l.energy_by_actuator_kj.vibration_conveyor,
                l.energy_by_actuator_kj.vacuum_pump_1,
                l.energy_by_actuator_kj.vacuum_pump_2,
                l.energy_by_actuator_kj.rotary_feeder
            );
        }
    }
    write_atomically(path, s.as_bytes())
}

/// Write a file atomically (temp beside it, fsync, rename).
///
/// # Errors
/// The file that could not be written.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    let tmp = path.with_file_name(name);
    let mut f =
        std::fs::File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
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
    let results = run_jobs(map, o)?;
    write_csv(&out.join(format!("{prefix}episodes.csv")), &results)?;
    let summary = summarize(&results, o, o.seeds);
    if plots {
        plot::figures(out, prefix, &results, &summary, o.config.scan.episode_s)?;
    }
    Ok(summary)
}
