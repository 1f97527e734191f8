//! The figures of `summary.json`: each controller over the evaluation window (mean and
//! sample deviation over seeds), the energy limits, the reductions and the settling
//! episodes (see the module header of [`super`] for what each measures).

use std::ops::RangeInclusive;

use runtime::control::PlantConstants;
use serde::Serialize;

use super::jobs::{EpisodeLine, JobResult, per_episode};
use super::{SETTLE_BAND, SETTLE_WINDOW, TrainOptions, WINDOW};
use crate::eval::{
    OperatingPoint, Segment, Stat, demanded_l, holds_from, j_per_l, mean, rolling_j_per_l,
    window_limit_j_per_l,
};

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
    /// Corrected energy over the limit of the litres delivered, per seed
    /// ([`crate::eval::Ledger`]: the limit of each litre at the plant and demand in force as
    /// it was delivered; no controller can be below 1).
    pub energy_vs_limit: Stat,
    /// Spilled over the whole run (L), as the device reported it (the simulator's truth).
    pub spill_l: Stat,
    /// Demand shortfall over the whole run (L), as the device reported it.
    pub shortfall_l: Stat,
    /// Spilled over the whole run (L), as the runtime estimated it (what its reward used).
    pub measured_spill_l: Stat,
    /// Demand shortfall over the whole run (L), as the runtime estimated it.
    pub measured_shortfall_l: Stat,
    /// Overflow events over the whole run, as the runtime's sensors saw them.
    pub overflow_events: Stat,
    /// Largest relative error of an episode's measured delivered litres against the
    /// device's, over the whole run (episodes that delivered at least 0.1 L).
    pub measured_volume_max_rel_error: Stat,
    /// Reward (eq. 35, runtime weights) per episode over the window.
    pub reward_per_episode: Stat,
    /// Mean on-time of vacuum pump 1's cycles over the window (s): what the controller
    /// actually primes it for (4.6 s is a full cycle on the nominal plant at 100 ms scans).
    pub vacuum_pump_1_mean_on_s: Stat,
    /// The same for vacuum pump 2 (9.5 s full on the nominal plant).
    pub vacuum_pump_2_mean_on_s: Stat,
    /// Of vacuum pump 1's cycles measured over the window, the share an interlock cut short
    /// (%).
    pub vacuum_pump_1_cut_short_pct: Stat,
    /// The same for vacuum pump 2.
    pub vacuum_pump_2_cut_short_pct: Stat,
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
    /// The energy limit over the window (J/L): demand-weighted and time-integrated over the
    /// plant and demand in force in it ([`crate::eval::window_limit_j_per_l`]).
    pub energy_limit_j_per_l: f64,
    /// The energy limit per episode over the window, at its demand (kJ).
    pub energy_limit_kj_per_episode: f64,
    /// The energy limit of the first episode (kJ); differs from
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

/// One controller's figures over `window` (episode numbers), one value per seed.
fn summarize_controller(
    results: &[JobResult],
    controller: &str,
    window: RangeInclusive<u32>,
) -> ControllerSummary {
    let mut e = Vec::new();
    let mut ec = Vec::new();
    let mut es = Vec::new();
    let mut v = Vec::new();
    let mut jl = Vec::new();
    let mut ratio = Vec::new();
    let mut sp = Vec::new();
    let mut sh = Vec::new();
    let (mut msp, mut msh, mut ev, mut vr) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut rw = Vec::new();
    let mut on = [Vec::new(), Vec::new()];
    let mut cut = [Vec::new(), Vec::new()];
    let mut by: [Vec<f64>; 5] = Default::default();
    for j in results.iter().filter(|j| j.controller == controller) {
        let w: Vec<&EpisodeLine> = j
            .lines
            .iter()
            .filter(|l| window.contains(&l.episode))
            .collect();
        e.push(mean(&w, |l| l.energy_kj));
        ec.push(mean(&w, |l| l.energy_corrected_kj));
        es.push(mean(&w, |l| l.supply_energy_kj));
        v.push(mean(&w, |l| l.volume_l));
        rw.push(mean(&w, |l| l.reward));
        let corrected: f64 = w.iter().map(|l| l.energy_corrected_kj).sum();
        jl.push(j_per_l(corrected, w.iter().map(|l| l.volume_l).sum()));
        let limit: f64 = w.iter().map(|l| l.limit_kj).sum();
        ratio.push(if limit > 0.0 {
            corrected / limit
        } else {
            f64::NAN
        });
        for (k, cut_k) in cut.iter_mut().enumerate() {
            let (n, c) = w.iter().fold((0u64, 0u64), |(n, c), l| {
                (n + l.pump_measured[k].0, c + l.pump_measured[k].1)
            });
            if n > 0 {
                cut_k.push(100.0 * c as f64 / n as f64);
            }
        }
        for (k, on_k) in on.iter_mut().enumerate() {
            let cycles: u64 = w.iter().map(|l| l.pump_cycles[k]).sum();
            let total: f64 = w.iter().map(|l| l.pump_on_s[k]).sum();
            if cycles > 0 {
                on_k.push(total / cycles as f64);
            }
        }
        for (i, v) in by.iter_mut().enumerate() {
            v.push(mean(&w, |l| actuator(&l.energy_by_actuator_kj, i)));
        }
        sp.push(j.lines.iter().map(|l| l.spill_l).sum());
        sh.push(j.lines.iter().map(|l| l.shortfall_l).sum());
        msp.push(j.lines.iter().map(|l| l.measured_spill_l).sum());
        msh.push(j.lines.iter().map(|l| l.measured_shortfall_l).sum());
        ev.push(j.lines.iter().map(|l| l.overflow_events as f64).sum());
        vr.push(
            j.lines
                .iter()
                .filter(|l| l.volume_l >= 0.1)
                .map(|l| ((l.measured_volume_l - l.volume_l) / l.volume_l).abs())
                .fold(0.0, f64::max),
        );
    }
    ControllerSummary {
        energy_kj_per_episode: Stat::of(&e),
        energy_corrected_kj_per_episode: Stat::of(&ec),
        supply_energy_kj_per_episode: Stat::of(&es),
        volume_l_per_episode: Stat::of(&v),
        energy_j_per_l: Stat::of(&jl),
        energy_vs_limit: Stat::of(&ratio),
        spill_l: Stat::of(&sp),
        shortfall_l: Stat::of(&sh),
        measured_spill_l: Stat::of(&msp),
        measured_shortfall_l: Stat::of(&msh),
        overflow_events: Stat::of(&ev),
        measured_volume_max_rel_error: Stat::of(&vr),
        reward_per_episode: Stat::of(&rw),
        vacuum_pump_1_mean_on_s: Stat::of(&on[0]),
        vacuum_pump_2_mean_on_s: Stat::of(&on[1]),
        vacuum_pump_1_cut_short_pct: Stat::of(&cut[0]),
        vacuum_pump_2_cut_short_pct: Stat::of(&cut[1]),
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

/// Rolling energy per litre (inventory-corrected) of the learned controller's seed-summed
/// curve from episode `from` on, over [`SETTLE_WINDOW`] episodes.
fn learned_rolling_j_per_l(results: &[JobResult], from: u32) -> Vec<(u32, f64)> {
    let e = per_episode(results, "learner", |l| l.energy_corrected_kj);
    let v = per_episode(results, "learner", |l| l.volume_l);
    let pts: Vec<(u32, f64, f64)> = e
        .iter()
        .zip(&v)
        .filter(|((ep, _), _)| *ep >= from)
        .map(|((ep, es), (_, vs))| (*ep, es.iter().sum::<f64>(), vs.iter().sum::<f64>()))
        .collect();
    rolling_j_per_l(&pts, SETTLE_WINDOW)
}

/// The summary of one scenario's results.
pub fn summarize(
    results: &[JobResult],
    o: &TrainOptions,
    seeds: u32,
    map_plant: &PlantConstants,
) -> ScenarioSummary {
    let episodes = o.episodes;
    let first_window = episodes.saturating_sub(WINDOW as u32) + 1;
    let window = first_window..=episodes;
    let mut sc = o.scenario.scenario.clone();
    sc.params.step_s = o.config.scan.device_step_s;
    let episode_s = o.config.scan.episode_s;
    let end = OperatingPoint::after_changes(&sc);
    let segments = Segment::of(&sc);
    // The window's limit: demand-weighted and time-integrated over its plant time.
    let t = |episode: u32| f64::from(episode) * episode_s;
    let limit_over = |from: u32, to: u32| {
        let j_per_l = window_limit_j_per_l(&segments, t(from), t(to), sc.count_air);
        let litres = demanded_l(&segments, t(from), t(to));
        (
            j_per_l,
            j_per_l * litres / 1000.0 / f64::from((to - from).max(1)),
        )
    };
    let (limit_j_per_l, limit_kj) = limit_over(first_window - 1, episodes);
    let (_, initial_limit_kj) = limit_over(0, 1);
    let plant = o.config.plant(map_plant);
    // The priming ranges' penalty of the final plant (zero when its full cycles fit).
    let attainable = limit_j_per_l
        + end.attainable_j_per_l(
            sc.count_air,
            [plant.vacuum_pump_1.max_on_s, plant.vacuum_pump_2.max_on_s],
        )
        - end.limit(sc.count_air).total_j_per_l();
    let base = summarize_controller(results, "paper-baseline", window.clone());
    let rule = summarize_controller(results, "rule", window.clone());
    let learned = summarize_controller(results, "learner", window.clone());
    let pct = |a: f64, b: f64| 100.0 * (1.0 - a / b);
    let change_episode = o
        .scenario
        .change_at_s
        .map(|t| (t / episode_s).round() as u32);
    let rolling = learned_rolling_j_per_l(results, 1);
    let final_j = learned.energy_j_per_l.mean;
    let settled_episode = holds_from(&rolling, |x| {
        x.is_finite() && final_j.is_finite() && (x - final_j).abs() <= SETTLE_BAND * final_j
    });
    let resettle = |bound: f64| {
        change_episode.and_then(|c| {
            let after = learned_rolling_j_per_l(results, c + 1);
            holds_from(&after, |x| x <= 1.05 * bound).map(|ep| ep - c - 1)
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
        energy_limit_kj_per_episode: limit_kj,
        energy_vs_limit: final_j / limit_j_per_l,
        attainable_limit_j_per_l: attainable,
        initial_energy_limit_kj_per_episode: initial_limit_kj,
        attainable_limit_kj_per_episode: limit_kj * attainable / limit_j_per_l,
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
