//! What a training run is told: the train config file (`[scan]`, `[priming]`, `[learner]`),
//! the scenario it trains on, and the run's options.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use plant_sim::scenario::Scenario;
use runtime::control::learned::LearnedConfig;
use runtime::control::{PlantConstants, PumpKind};
use serde::{Deserialize, Serialize};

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
    /// The vacuum pumps' kind as the plant's data sheet states it, over the map's
    /// `[plant.vacuum_pump_N] kind` (not a file key: training sets it to the simulated
    /// plant's kind, as its engineer would write it into the plant file).
    #[serde(skip)]
    pub pump_kind: Option<PumpKind>,
}

/// The longest priming time the control program accepts per pump (`[priming]`): the
/// setpoint ranges `0..=max` the learner is told about. An absent key keeps the map's
/// `[plant.vacuum_pump_N] max_on_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct TrainPriming {
    /// Vacuum pump 1 (s).
    pub vacuum_pump_1_max_s: Option<f64>,
    /// Vacuum pump 2 (s).
    pub vacuum_pump_2_max_s: Option<f64>,
}

impl TrainConfig {
    /// The plant as the control program knows it: the map's, with the pump kind where this
    /// config sets it (a pump whose kind that changes gets the kind's priming range,
    /// [`PumpKind::default_max_on_s`], as the map's range was written for the other kind),
    /// then this config's priming ranges where it sets them.
    pub fn plant(&self, map: &PlantConstants) -> PlantConstants {
        let mut p = *map;
        if let Some(kind) = self.pump_kind {
            for pump in [&mut p.vacuum_pump_1, &mut p.vacuum_pump_2] {
                if pump.kind != kind {
                    pump.kind = kind;
                    pump.max_on_s = kind.default_max_on_s();
                }
            }
        }
        if let Some(max) = self.priming.vacuum_pump_1_max_s {
            p.vacuum_pump_1.max_on_s = max;
        }
        if let Some(max) = self.priming.vacuum_pump_2_max_s {
            p.vacuum_pump_2.max_on_s = max;
        }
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
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0 && v <= 3600.0)
            {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// What `plant` makes of a map's pump (kind, range) under a train kind and a `[priming]`
    /// range: a kind that changes brings its range, a map range for the same kind stays, and
    /// `[priming]` wins over both.
    #[test]
    fn the_train_kind_brings_its_range_and_priming_wins() {
        let (c, d) = (PumpKind::Container, PumpKind::Direct);
        type Pump = (PumpKind, f64);
        let cases: &[(Pump, Option<PumpKind>, Option<f64>, Pump)] = &[
            ((c, 15.0), None, None, (c, 15.0)),
            ((c, 15.0), Some(d), None, (d, 120.0)),
            ((c, 20.0), Some(c), None, (c, 20.0)),
            ((d, 40.0), Some(d), None, (d, 40.0)),
            ((d, 40.0), Some(c), None, (c, 15.0)),
            ((c, 15.0), Some(d), Some(60.0), (d, 60.0)),
            ((c, 15.0), None, Some(30.0), (c, 30.0)),
        ];
        for &((kind, max), train_kind, priming, want) in cases {
            let mut map = PlantConstants::default();
            map.vacuum_pump_1.kind = kind;
            map.vacuum_pump_1.max_on_s = max;
            map.vacuum_pump_2.kind = kind;
            map.vacuum_pump_2.max_on_s = max;
            let config = TrainConfig {
                pump_kind: train_kind,
                priming: TrainPriming {
                    vacuum_pump_1_max_s: priming,
                    vacuum_pump_2_max_s: None,
                },
                ..TrainConfig::default()
            };
            let p = config.plant(&map);
            let case = format!("{kind:?} {max} s, train {train_kind:?}, priming {priming:?}");
            assert_eq!(
                (p.vacuum_pump_1.kind, p.vacuum_pump_1.max_on_s),
                want,
                "{case}"
            );
            let pump_2 = (
                want.0,
                if kind == want.0 {
                    max
                } else {
                    want.0.default_max_on_s()
                },
            );
            assert_eq!(
                (p.vacuum_pump_2.kind, p.vacuum_pump_2.max_on_s),
                pump_2,
                "{case}"
            );
        }
    }
}
