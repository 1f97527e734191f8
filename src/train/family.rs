//! A family of plants: random plant scenarios from a seed, for measuring a controller on
//! plants it was not tuned for (`ecoscan train --family N`).
//!
//! Plant `id` of the family is drawn by xoshiro256++ seeded with `id`, so a plant is the same
//! on every machine and run; [`Scenario::to_toml`] prints it as a scenario file that
//! `ecoscan train --scenario FILE` (or `ecoscan sim --scenario FILE`) runs alone. What a plant
//! varies, around the lab plant's figures ([`plant_sim::params`]):
//!
//! | what | drawn |
//! |---|---|
//! | vacuum pump flow factors and powers | each × U(0.7, 1.3) |
//! | vacuum pump evacuation times | each × U(0.5, 1.5) |
//! | pump curve shape (flow at the start of conveying / average) | U(0, 1) |
//! | belt conveyor power at min and max speed, vibration conveyor power | each × U(0.7, 1.3) |
//! | demand | U(0.05, 0.15) L/s; half the plants a schedule of three such demands, changing at whole episodes about a third and two thirds into the run |
//! | start levels | buffers 2 and 3 U(20, 80) %, mini hoppers U(10, 90) % |
//! | sensor noise | level readings sd U(0, 1) %, the scale's the same fraction of its full weight |
//! | instrument air | counted on 3 plants in 4 |
//! | pump model | `direct` on 3 plants in 10, `container` otherwise |
//!
//! Every plant is a valid scenario ([`Scenario::validate`]; the ranges keep every
//! evacuation time below its full time). The controllers are not told: `rule` and
//! `paper-baseline` keep their tuning for the nominal plant (the map's `[plant]`), the
//! learner starts from scratch with the nominal signal ranges.

use std::path::Path;

use anyhow::Context as _;
use plant_sim::params::Params;
use plant_sim::plant::PumpModel;
use plant_sim::scenario::{Demand, DemandPoint, Scenario};
use rand::RngExt as _;
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::SeedableRng;
use runtime::io_map::{IoMap, PumpKind};

use super::{
    ControllerSummary, ENERGY_BASIS, ScenarioSummary, TrainOptions, TrainScenario, WINDOW,
    train_scenario,
};
use crate::eval::{Stat, mean};

/// The parameters of a family plant that its table row shows.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlantKeys {
    /// `container` or `direct`.
    pub pump_model: &'static str,
    /// Whether instrument air is counted.
    pub count_air: bool,
    /// Vacuum pump 1 and 2 flow factors.
    pub flow_factor: [f64; 2],
    /// Vacuum pump 1 and 2 powers (W).
    pub pump_power_w: [f64; 2],
    /// Vacuum pump 1 and 2 evacuation times (s).
    pub evacuation_s: [f64; 2],
    /// The pump curve's start ratio.
    pub flow_start_ratio: f64,
    /// Belt conveyor power at its maximum speed (W).
    pub belt_max_power_w: f64,
    /// Vibration conveyor power (W).
    pub vibration_power_w: f64,
    /// The demands in order (L/s; one for a constant demand).
    pub demand_l_per_s: Vec<f64>,
    /// Level noise (sd, % points).
    pub level_noise_pct: f64,
}

impl PlantKeys {
    /// The keys of `s`.
    pub fn of(s: &Scenario) -> PlantKeys {
        let p = &s.params;
        PlantKeys {
            pump_model: match s.pump_model {
                PumpModel::Container => "container",
                PumpModel::Direct => "direct",
            },
            count_air: s.count_air,
            flow_factor: [p.vacuum_pump_1_flow_factor, p.vacuum_pump_2_flow_factor],
            pump_power_w: [p.vacuum_pump_1_power_w, p.vacuum_pump_2_power_w],
            evacuation_s: [p.vacuum_pump_1_evacuation_s, p.vacuum_pump_2_evacuation_s],
            flow_start_ratio: p.vacuum_pump_flow_start_ratio,
            belt_max_power_w: p.belt_conveyor_max_power_w,
            vibration_power_w: p.vibration_conveyor_power_w,
            demand_l_per_s: match &s.demand {
                Demand::Constant(q) => vec![*q],
                Demand::Schedule(points) => points.iter().map(|p| p.l_per_s).collect(),
            },
            level_noise_pct: s.noise.level_pct_sd,
        }
    }
}

/// Round to 4 significant decimals of the unit (a scenario file people read).
fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// Plant `id` of the family, for runs of `episodes` episodes of `episode_s` (the schedule's
/// changes fall at whole episodes within the run).
pub fn plant(id: u32, episodes: u32, episode_s: f64) -> Scenario {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(u64::from(id));
    let mut u = |lo: f64, hi: f64| round4(rng.random_range(lo..hi));
    let n = Params::default();
    let mut s = Scenario::nominal();
    let p = &mut s.params;
    p.vacuum_pump_1_flow_factor = u(0.7, 1.3);
    p.vacuum_pump_2_flow_factor = u(0.7, 1.3);
    p.vacuum_pump_1_power_w = round4(n.vacuum_pump_1_power_w * u(0.7, 1.3));
    p.vacuum_pump_2_power_w = round4(n.vacuum_pump_2_power_w * u(0.7, 1.3));
    p.vacuum_pump_1_evacuation_s = round4(n.vacuum_pump_1_evacuation_s * u(0.5, 1.5));
    p.vacuum_pump_2_evacuation_s = round4(n.vacuum_pump_2_evacuation_s * u(0.5, 1.5));
    p.vacuum_pump_flow_start_ratio = u(0.0, 1.0);
    p.belt_conveyor_min_power_w = round4(n.belt_conveyor_min_power_w * u(0.7, 1.3));
    p.belt_conveyor_max_power_w = round4(n.belt_conveyor_max_power_w * u(0.7, 1.3));
    p.vibration_conveyor_power_w = round4(n.vibration_conveyor_power_w * u(0.7, 1.3));
    let demands = [u(0.05, 0.15), u(0.05, 0.15), u(0.05, 0.15)];
    let schedule = u(0.0, 1.0) < 0.5;
    let at = |fraction: f64| (f64::from(episodes) * fraction).round() * episode_s;
    let (first, second) = (at(u(0.2, 0.4)), at(u(0.55, 0.75)));
    s.demand = if schedule {
        Demand::Schedule(vec![
            DemandPoint {
                from_s: 0.0,
                l_per_s: demands[0],
            },
            DemandPoint {
                from_s: first,
                l_per_s: demands[1],
            },
            DemandPoint {
                from_s: second,
                l_per_s: demands[2],
            },
        ])
    } else {
        Demand::Constant(demands[0])
    };
    s.initial.buffer_2_pct = u(20.0, 80.0);
    s.initial.buffer_3_pct = u(20.0, 80.0);
    s.initial.mini_hopper_1_pct = u(10.0, 90.0);
    s.initial.mini_hopper_2_pct = u(10.0, 90.0);
    let noise = u(0.0, 1.0);
    s.noise.level_pct_sd = noise;
    let full_kg = n.buffer_3_capacity_l * n.bulk_density_kg_per_l;
    s.noise.weight_kg_sd = round4(noise / 100.0 * full_kg);
    s.count_air = u(0.0, 1.0) < 0.75;
    s.pump_model = if u(0.0, 1.0) < 0.3 {
        PumpModel::Direct
    } else {
        PumpModel::Container
    };
    s
}

/// One controller on one family plant over the last episodes (mean and sd over seeds).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FamilyCell {
    /// Corrected energy over the limit of the litres delivered.
    pub vs_limit: Stat,
    /// Spilled over the whole run, mean per seed (L; the simulator's truth).
    pub spill_l: f64,
    /// Demand shortfall over the whole run, mean per seed (L; the simulator's truth).
    pub shortfall_l: f64,
}

impl FamilyCell {
    fn of(c: &ControllerSummary) -> FamilyCell {
        FamilyCell {
            vs_limit: c.energy_vs_limit,
            spill_l: c.spill_l.mean,
            shortfall_l: c.shortfall_l.mean,
        }
    }
}

/// One plant's row of the family table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FamilyRow {
    /// Plant id (its generator seed).
    pub plant: u32,
    /// Its scenario file, relative to the output directory.
    pub scenario_file: String,
    /// Its key parameters.
    pub keys: PlantKeys,
    /// Its energy limit over the window (J/L).
    pub energy_limit_j_per_l: f64,
    /// The learner.
    pub learner: FamilyCell,
    /// `rule`, nominal tuning.
    pub rule: FamilyCell,
    /// `paper-baseline`, nominal tuning.
    pub paper_baseline: FamilyCell,
    /// The learner's × limit over the better fixed program's.
    pub learner_vs_better_fixed: f64,
}

/// Means over the family and its worst plant.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FamilyMean {
    /// Plants.
    pub plants: usize,
    /// Mean of the learner's × limit.
    pub learner_vs_limit: f64,
    /// Mean of `rule`'s × limit.
    pub rule_vs_limit: f64,
    /// Mean of `paper-baseline`'s × limit.
    pub paper_baseline_vs_limit: f64,
    /// Mean of the learner's × limit over the better fixed program's.
    pub learner_vs_better_fixed: f64,
    /// The plant where the learner is furthest above its limit.
    pub worst_plant_vs_limit: u32,
    /// The plant where the learner is furthest above the better fixed program.
    pub worst_plant_vs_better_fixed: u32,
    /// Plants where the learner is ≤ 1.03 × the limit and ≤ 1.01 × the better fixed program,
    /// with no spill and no shortfall.
    pub plants_meeting_targets: usize,
}

/// `summary.json` of `ecoscan train --family N`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FamilySummary {
    /// Episodes per run.
    pub episodes: u32,
    /// Seeds per plant and controller.
    pub seeds: u32,
    /// Episodes of the evaluation window (the last ones).
    pub window_episodes: usize,
    /// What the energy figures count.
    pub energy_basis: &'static str,
    /// One row per plant.
    pub plants: Vec<FamilyRow>,
    /// Over the family.
    pub mean: FamilyMean,
}

/// The row of plant `id` from its scenario summary.
pub fn row(id: u32, scenario: &Scenario, file: String, s: &ScenarioSummary) -> FamilyRow {
    let better = s
        .rule
        .energy_vs_limit
        .mean
        .min(s.paper_baseline.energy_vs_limit.mean);
    FamilyRow {
        plant: id,
        scenario_file: file,
        keys: PlantKeys::of(scenario),
        energy_limit_j_per_l: s.energy_limit_j_per_l,
        learner: FamilyCell::of(&s.learned),
        rule: FamilyCell::of(&s.rule),
        paper_baseline: FamilyCell::of(&s.paper_baseline),
        learner_vs_better_fixed: s.learned.energy_vs_limit.mean / better,
    }
}

/// The means of `rows` (non-empty).
pub fn mean_of(rows: &[FamilyRow]) -> FamilyMean {
    let m = |f: &dyn Fn(&FamilyRow) -> f64| mean(rows, f);
    let worst = |f: &dyn Fn(&FamilyRow) -> f64| {
        rows.iter()
            .max_by(|a, b| f(a).total_cmp(&f(b)))
            .map_or(0, |r| r.plant)
    };
    FamilyMean {
        plants: rows.len(),
        learner_vs_limit: m(&|r| r.learner.vs_limit.mean),
        rule_vs_limit: m(&|r| r.rule.vs_limit.mean),
        paper_baseline_vs_limit: m(&|r| r.paper_baseline.vs_limit.mean),
        learner_vs_better_fixed: m(&|r| r.learner_vs_better_fixed),
        worst_plant_vs_limit: worst(&|r| r.learner.vs_limit.mean),
        worst_plant_vs_better_fixed: worst(&|r| r.learner_vs_better_fixed),
        plants_meeting_targets: rows
            .iter()
            .filter(|r| {
                r.learner.vs_limit.mean <= 1.03
                    && r.learner_vs_better_fixed <= 1.01
                    && r.learner.spill_l == 0.0
                    && r.learner.shortfall_l == 0.0
            })
            .count(),
    }
}

/// Run plants `0..plants` of the family with `base`'s episodes, seeds and config: each
/// plant's scenario file, episodes CSV and summary go to `out/family/`.
///
/// # Errors
/// A job's, a file's or the CSV's error.
pub fn run_family(
    map: &IoMap,
    base: &TrainOptions,
    plants: u32,
    out: &Path,
) -> anyhow::Result<FamilySummary> {
    if plants == 0 {
        anyhow::bail!("--family must be at least 1");
    }
    let dir = out.join("family");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut rows = Vec::with_capacity(plants as usize);
    for id in 0..plants {
        let scenario = plant(id, base.episodes, base.config.scan.episode_s);
        let name = format!("plant-{id:02}");
        let file = format!("family/{name}.toml");
        runtime::fsio::write_atomic(&out.join(&file), scenario.to_toml().as_bytes())?;
        // The pump kind is a data-sheet fact the plant's engineer writes into its plant file;
        // the learner is never told it (nor anything else of the plant).
        let mut config = base.config;
        config.pump_kind = Some(match scenario.pump_model {
            PumpModel::Container => PumpKind::Container,
            PumpModel::Direct => PumpKind::Direct,
        });
        let opts = TrainOptions {
            config,
            scenario: TrainScenario {
                name: file.clone(),
                scenario: scenario.clone(),
                change_at_s: None,
            },
            retain_dir: None,
            resume: false,
            ..base.clone()
        };
        let summary = train_scenario(map, &opts, &dir, &format!("{name}_"), false)?;
        rows.push(row(id, &scenario, file, &summary));
    }
    Ok(FamilySummary {
        episodes: base.episodes,
        seeds: base.seeds,
        window_episodes: WINDOW.min(base.episodes as usize),
        energy_basis: ENERGY_BASIS,
        mean: mean_of(&rows),
        plants: rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plants_are_valid_reproducible_and_print_as_their_own_scenario_file() {
        let mut direct = 0;
        let mut schedules = 0;
        for id in 0..200 {
            let s = plant(id, 450, 15.0);
            assert_eq!(s.validate(), Ok(()), "plant {id}");
            assert_eq!(s, plant(id, 450, 15.0), "plant {id} is reproducible");
            let back = Scenario::from_toml_str(&s.to_toml(), "family").expect("reads back");
            assert_eq!(back, s, "plant {id}");
            let p = &s.params;
            let n = Params::default();
            // The spans of the module header.
            for (v, nominal, lo, hi) in [
                (p.vacuum_pump_1_flow_factor, 1.0, 0.7, 1.3),
                (p.vacuum_pump_2_power_w, n.vacuum_pump_2_power_w, 0.7, 1.3),
                (
                    p.vacuum_pump_2_evacuation_s,
                    n.vacuum_pump_2_evacuation_s,
                    0.5,
                    1.5,
                ),
                (
                    p.vibration_conveyor_power_w,
                    n.vibration_conveyor_power_w,
                    0.7,
                    1.3,
                ),
            ] {
                assert!(
                    v >= nominal * lo - 1e-3 && v <= nominal * hi + 1e-3,
                    "plant {id}: {v}"
                );
            }
            for q in PlantKeys::of(&s).demand_l_per_s {
                assert!((0.05..=0.15).contains(&q), "plant {id}: demand {q}");
            }
            assert!((0.0..=1.0).contains(&s.noise.level_pct_sd));
            direct += usize::from(s.pump_model == PumpModel::Direct);
            schedules += usize::from(matches!(s.demand, Demand::Schedule(_)));
        }
        // Both pump models and both kinds of demand occur (3 in 10 and 1 in 2 of 200).
        assert!((40..=80).contains(&direct), "{direct} direct plants of 200");
        assert!(
            (75..=125).contains(&schedules),
            "{schedules} schedules of 200"
        );
        assert_ne!(plant(0, 450, 15.0), plant(1, 450, 15.0));
    }
}
