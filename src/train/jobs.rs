//! The training jobs: one controller on one seed, run on the co-simulated plant
//! ([`super::sim`]), as many in parallel as there are worker threads; their episodes as
//! [`EpisodeLine`]s, each with its inventory-corrected energy, and `episodes.csv`.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context as _;
use plant_sim::scenario::Scenario;
use runtime::control::ControllerKind;
use runtime::control::learned::{Learned, LearnedConfig, SignalRanges};
use runtime::io_map::IoMap;
use runtime::retain::{self, Retained};
use runtime::scan::ScanConfig;
use serde::Serialize;

use super::sim::{self, RunRows};
use super::{TrainOptions, retain_kind, retain_path, scan_config};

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
    /// The energy limit of the litres delivered in the episode, at the plant and demand in
    /// force as they were delivered (kJ; the simulator's truth).
    pub limit_kj: f64,
    /// Volume delivered (L), as the device reported it (the simulator's truth, evaluation
    /// only); the runtime's measurement when the device's counters are not mapped
    /// (`volumes_from`).
    pub volume_l: f64,
    /// Reward of eq. 35 (runtime's weights) over the episode, from the runtime's measurements.
    pub reward: f64,
    /// Spilled (L), as the device reported it (as `volume_l`).
    pub spill_l: f64,
    /// Demand shortfall (L), as the device reported it (as `volume_l`).
    pub shortfall_l: f64,
    /// Where `volume_l`, `spill_l` and `shortfall_l` come from: `device` or `measured`.
    pub volumes_from: &'static str,
    /// Volume delivered as the runtime measured it (L; what its reward used).
    pub measured_volume_l: f64,
    /// Spilled as the runtime estimated it (L).
    pub measured_spill_l: f64,
    /// Demand shortfall as the runtime estimated it (L).
    pub measured_shortfall_l: f64,
    /// Overflow events the runtime's sensors saw.
    pub overflow_events: u64,
    /// Per vacuum pump: cycles that ended in the episode.
    pub pump_cycles: [u64; 2],
    /// Per vacuum pump: summed on-time of those cycles (s).
    pub pump_on_s: [f64; 2],
    /// Per vacuum pump: cycles measured in the episode, and of them cut short by an
    /// interlock.
    pub pump_measured: [(u64, u64); 2],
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

/// The lines of one job's rows, episodes numbered from `first + 1`.
fn lines_of(controller: &'static str, seed: u32, first: u32, rows: &RunRows) -> Vec<EpisodeLine> {
    let mut cycles_before = [(0u64, 0.0f64); 2];
    let mut measured_before = [(0u64, 0u64); 2];
    rows.episodes
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let r = &row.record;
            let corrected = r.energy_total_kj + row.account.correction_kj;
            let mut pump_cycles = [0u64; 2];
            let mut pump_on_s = [0.0f64; 2];
            for (k, (&(n, t), &(n0, t0))) in
                row.pump_cycles_end.iter().zip(&cycles_before).enumerate()
            {
                pump_cycles[k] = n.saturating_sub(n0);
                pump_on_s[k] = (t - t0).max(0.0);
            }
            cycles_before = row.pump_cycles_end;
            let mut pump_measured = [(0u64, 0u64); 2];
            for ((m, &(n, c)), &(n0, c0)) in pump_measured
                .iter_mut()
                .zip(&row.pump_measured_end)
                .zip(&measured_before)
            {
                *m = (n.saturating_sub(n0), c.saturating_sub(c0));
            }
            measured_before = row.pump_measured_end;
            EpisodeLine {
                controller,
                seed,
                episode: first + i as u32 + 1,
                energy_kj: r.energy_total_kj,
                supply_energy_kj: r.energy_kj,
                energy_corrected_kj: corrected,
                limit_kj: row.account.limit_kj,
                volume_l: r.device.map_or(r.volume_l, |d| d.volume_l),
                reward: r.reward,
                spill_l: r.device.map_or(r.spill_l, |d| d.spill_l),
                shortfall_l: r.device.map_or(r.shortfall_l, |d| d.shortfall_l),
                volumes_from: if r.device.is_some() {
                    "device"
                } else {
                    "measured"
                },
                measured_volume_l: r.volume_l,
                measured_spill_l: r.spill_l,
                measured_shortfall_l: r.shortfall_l,
                overflow_events: r.overflow_events,
                pump_cycles,
                pump_on_s,
                pump_measured,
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
    let cfg = scan_config(&o.config, map);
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
                    let r = run_job(map, o, &scenario, &cfg, controller, seed, &bar);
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

fn run_job(
    map: &IoMap,
    o: &TrainOptions,
    scenario: &Scenario,
    cfg: &ScanConfig,
    kind: ControllerKind,
    seed: u32,
    bar: &indicatif::ProgressBar,
) -> anyhow::Result<JobResult> {
    let mut sc = scenario.clone();
    sc.seed = u64::from(seed);
    let plant = o.config.plant(map.plant());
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
            lines: lines_of(controller, seed, 0, &rows),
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
        lines: lines_of(controller, seed, first, &rows),
        first_episode: first,
    })
}

/// One controller's values of a field per episode, one per seed, in episode order.
pub fn per_episode(
    results: &[JobResult],
    controller: &str,
    f: impl Fn(&EpisodeLine) -> f64,
) -> Vec<(u32, Vec<f64>)> {
    by_episode(
        results
            .iter()
            .filter(|j| j.controller == controller)
            .flat_map(|j| j.lines.iter().map(|l| (l.episode, f(l)))),
    )
}

/// `(episode, value)` points grouped by episode, in episode order (values in the order
/// given).
pub fn by_episode(points: impl IntoIterator<Item = (u32, f64)>) -> Vec<(u32, Vec<f64>)> {
    let mut by_ep: std::collections::BTreeMap<u32, Vec<f64>> = Default::default();
    for (e, x) in points {
        by_ep.entry(e).or_default().push(x);
    }
    by_ep.into_iter().collect()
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
        "controller,seed,episode,energy_kj,supply_energy_kj,energy_corrected_kj,limit_kj,volume_l,reward,spill_l,shortfall_l,vacuum_pump_1_cycles,vacuum_pump_1_mean_on_s,vacuum_pump_2_cycles,vacuum_pump_2_mean_on_s,energy_belt_conveyor_kj,energy_vibration_conveyor_kj,energy_vacuum_pump_1_kj,energy_vacuum_pump_2_kj,energy_rotary_feeder_kj,volumes_from,measured_volume_l,measured_spill_l,measured_shortfall_l,overflow_events\n",
    );
    for j in results {
        for l in &j.lines {
            let _ = writeln!(
                s,
                "{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{},{:.6},{:.6},{:.6},{}",
                l.controller,
                l.seed,
                l.episode,
                l.energy_kj,
                l.supply_energy_kj,
                l.energy_corrected_kj,
                l.limit_kj,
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
                l.energy_by_actuator_kj.rotary_feeder,
                l.volumes_from,
                l.measured_volume_l,
                l.measured_spill_l,
                l.measured_shortfall_l,
                l.overflow_events
            );
        }
    }
    runtime::fsio::write_atomic(path, s.as_bytes())?;
    Ok(())
}
