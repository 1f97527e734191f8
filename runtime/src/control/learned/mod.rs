//! `learner`: the paper's RBF actor-critic as a controller of the scan (paper sections 4–5.4).
//!
//! # The MDP (paper Table 1, eq. 35)
//! - **State** ([`StateChoice::Paper`], the default): buffer 2 and dosing buffer 3 full
//!   switches (binary, two RBFs each; see the deviations) and the mini hopper 1 and 2 levels
//!   (continuous, three RBFs each) — Table 1's four sensors. [`StateChoice::PaperWithDosing`]
//!   adds the dosing buffer 3 level (from its weight) as a third continuous input.
//! - **Actions**: vacuum pump 1 and 2 priming times and the belt conveyor speed (continuous,
//!   Gaussian policy, eq. 24) and the vibration conveyor on/off (Gibbs, eq. 23). The learner
//!   works on each continuous action as a fraction of its setpoint range (priming time
//!   `0..=max_on_s`, a timer range by pump kind, 15 s container and 120 s direct, not the
//!   pumps' full times; belt `0..=max_rpm`): the ranges are the only thing it is told about
//!   the plant ([`SignalRanges`]).
//!   The priming times are learned by cycle-level credit (below); the belt and the vibration
//!   conveyor by the paper's per-decision actor.
//! - **Reward** per decision period (eq. 35, `r = w_m·m − w_e·Σe − w_p·p`), with `Σe` the
//!   supply stations' energy (kJ: belt, vibration conveyor, vacuum pumps; electrical and
//!   instrument air as the device counts it, eq. 31–34, from its energy meters) and `p` the
//!   spilled litres as the control program estimates them from its sensors
//!   ([`crate::control::volumes`], like every volume term here). Three readings of the
//!   mass-flow term `m`:
//!   - [`RewardChoice::DemandRelative`] (default): `m = D − demand = −shortfall`, the litres
//!     delivered measured against the litres demanded in the period (the unmet demand
//!     estimated from the dosing buffer running empty while there is demand). It differs from the delivered volume `D` by the demanded volume, a
//!     constant of the plant, so the optimal policy is the same; but an actor-critic whose
//!     critic starts at zero sees TD errors biased upwards (by up to `w_m·D/(1−γ)`) while it
//!     learns, and
//!     because the interlocks often apply *less* than was decided (a refused pump start is
//!     applied as 0 s, a stopped belt as 0 rpm), a positively biased advantage times the
//!     score `(a_applied − μ)` drags every mean down. The README's results compare the
//!     three readings.
//!   - [`RewardChoice::Delivered`]: `m = D`, the runtime's reading
//!     ([`crate::episode::RewardWeights`]).
//!   - [`RewardChoice::ModuleFlow`]: eq. 35 per transport stage and summed, from the level
//!     signals, `m = 5·D + ΔV_mh1 + 2·ΔV_b2 + 3·ΔV_mh2 + 4·ΔV_b3` (a potential-based shaping
//!     of `m = D`, Ng et al. 1999). It reads buffer 2's continuous level, an optional signal:
//!     a map without it is refused for this reading ([`Controller::needs`]).
//!
//! - **Cycle reward** of the priming times ([`LearnedHyper::priming_cycle_credit`], default
//!   on): a priming time is latched when a pump cycle starts and decides that whole cycle,
//!   seconds later, which the per-decision actor cannot credit (the Table 1 state does not
//!   show the pump's phase, and a litre moved early earns nothing within γ = 0.9's horizon;
//!   README, "How the priming times are learned"). So each latched priming time gets its
//!   own cycle's reward, minus the cycle's energy per litre (kJ/L) as the control program
//!   measured it ([`crate::control::PumpCycle`]), through
//!   [`learner::ActorCritic::cycle_outcome`] ([`learner::cycle`]). A cycle that moved
//!   nothing counts as if it had moved 50 mL.
//!
//! # What the learner is told, and when it learns
//! At each decision boundary the control program hands over the [`PeriodOutcome`] of the
//! period that just ended: the action *applied* after the interlocks (that is what the
//! critic and the actor are updated with, never the intended one) and whether every input
//! of every scan was good. A period that was not good is never learned from: the pending
//! transition is dropped ([`learner::ActorCritic::skip`]) and the traces are cleared; while
//! inputs are not good the controller commands everything off (the interlocks agree).
//! Episodes (15 s in the paper) end the learner's traces and advance its α/σ schedules.
//!
//! # Deviations from the paper, each measured in the README's results
//! - Actions as fractions of their setpoint range (priming `0..=max_on_s`, belt
//!   `0..=max_rpm`, below the minimum running speed is off), states as litres scaled by the
//!   level signals' full scale; the paper's centres "rely on measurements", ours on the
//!   signal ranges only.
//! - Binary state: the full switches of buffer 2 and dosing buffer 3, the two buffer
//!   stations the learner's pumps fill (Table 1's "buffer station 1, 2"); the container
//!   (buffer 1) is refilled from upstream and its switch carries no information here.
//! - Reward: `m` measured against the demand (above); `w_m` = 10 per litre, `w_e` = 1 per kJ,
//!   `w_p` = 100 per litre spilled; [`LearnedConfig::reward_scale`] (default 1) multiplies
//!   the reward before the learner sees it.
//! - Learning rates and exploration: critic and actor α₀ = 0.1 (paper), decaying as
//!   `α₀ τ/(τ+e)` with τ = 100 episodes ("vanishing for a high number of episodes", 5.4);
//!   σ = 0.2 of the range, ×0.99 per episode, floor 0.005 (the paper gives no σ). The cycle
//!   credit's step `α_cycle` = 0.005 of the range does not decay, so the priming times keep
//!   following a drifting plant; its baseline's NLMS rate is 0.8; the priming times are
//!   sampled in mirrored pairs, each step is scored with the priming time as drawn (the
//!   on-time the cycle ran counts whole scans) and moves the mean at every state alike
//!   ([`learner::cycle`]; other settings are compared in the README's variants).
//! - Decision period: the control program's (train default 0.5 s), a configuration value;
//!   γ = 0.9 and λ = 0.9 per decision as in the paper.
//!
//! # Guarantees
//! [`Controller::decide`] does not allocate (the learner lives in one `Box` made at
//! construction), does not read a clock and does not panic: a non-finite input is refused by
//! the learner (`Rejected`) and answered with [`Action::OFF`]; every action is clamped to its
//! range before it leaves.

use serde::Serialize;

use learner::{Observation, Outcome, Range};

use super::{Action, Controller, ControllerKind, PeriodOutcome, ProcessInputs};
use crate::episode::{EpisodeRecord, MeterCounters, VolumeEstimates, eq35};

mod config;
pub use config::{
    LearnedConfig, LearnedError, LearnedHyper, LearnedReward, RETAIN_IDENTITY_VERSION,
    RewardChoice, SignalRanges, StateChoice,
};

/// The paper's learner: 2 binary + 2 continuous state inputs, 3 continuous + 1 binary action.
pub type PaperNet = learner::PaperLearner;
/// The paper's learner with the dosing buffer level as a third continuous state input.
pub type DosingNet = learner::ActorCritic<2, 3, 3, 1, 3, 108, 54>;

/// The learner network of either state choice.
#[derive(Debug, Clone)]
enum Net {
    Paper(Box<PaperNet>),
    Dosing(Box<DosingNet>),
}

/// What the reward needs from the last decision boundary.
#[derive(Debug, Clone, Copy, Default)]
struct Mark {
    meters: Option<MeterCounters>,
    /// Litres in mini hopper 1, buffer 2, mini hopper 2, dosing buffer 3.
    stock_l: [f64; 4],
}

/// Learning statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct LearnedCounters {
    /// Decisions taken by the learner.
    pub decisions: u64,
    /// Transitions learned from.
    pub updates: u64,
    /// Periods not learned from because their inputs were not good.
    pub skipped_not_good: u64,
    /// Observations the learner refused (non-finite).
    pub rejected: u64,
    /// Periods whose applied action differed from the decided one (an interlock acted).
    pub overridden: u64,
    /// Pump cycles the learner was credited with (cycle credit).
    pub cycle_updates: u64,
    /// Pump cycles an interlock cut short, not learned from.
    pub cycles_cut: u64,
}

/// Mean of the decided actions over an interval ([`Learned::take_mean_action`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct MeanAction {
    /// Vacuum pump 1 priming time (s).
    pub vacuum_pump_1_priming_s: f64,
    /// Vacuum pump 2 priming time (s).
    pub vacuum_pump_2_priming_s: f64,
    /// Belt conveyor speed (rpm).
    pub belt_conveyor_rpm: f64,
    /// Fraction of decisions with the vibration conveyor on.
    pub vibration_conveyor_on_fraction: f64,
}

/// The `learner` controller.
#[derive(Debug, Clone)]
pub struct Learned {
    config: LearnedConfig,
    net: Net,
    mark: Mark,
    counters: LearnedCounters,
    /// Sums of the decided actions since [`Learned::take_mean_action`] (pump 1, pump 2,
    /// belt, vibration on) and their count.
    action_sums: [f64; 4],
    action_count: u64,
}

/// `Range::new(min, max)` from configuration values.
fn range(min: f64, max: f64) -> Range {
    Range::new(min as f32, max as f32)
}

impl Learned {
    /// A learner from scratch (zero weights, mid-range means) with its RNG seeded by `seed`.
    ///
    /// # Errors
    /// [`LearnedError`] names the range or hyper-parameter that is out of its domain.
    pub fn new(config: LearnedConfig, seed: u64) -> Result<Self, LearnedError> {
        let r = &config.reward;
        if ![
            r.per_litre_moved,
            r.per_kj,
            r.per_litre_spilled,
            config.reward_scale,
        ]
        .iter()
        .all(|x| x.is_finite())
        {
            return Err(LearnedError::Reward);
        }
        let g = &config.ranges;
        let actions = [
            range(0.0, g.vacuum_pump_1_priming_max_s),
            range(0.0, g.vacuum_pump_2_priming_max_s),
            range(0.0, g.belt_conveyor_max_rpm),
        ];
        let hopper = range(0.0, g.mini_hopper_full_scale_l);
        let hyper = config.hyper.to_learner();
        let net = match config.state {
            StateChoice::Paper => Net::Paper(Box::new(
                PaperNet::new(
                    &learner::Config {
                        state_ranges: [hopper, hopper],
                        action_ranges: actions,
                        hyper,
                    },
                    seed,
                )
                .map_err(LearnedError::Config)?,
            )),
            StateChoice::PaperWithDosing => Net::Dosing(Box::new(
                DosingNet::new(
                    &learner::Config {
                        state_ranges: [hopper, hopper, range(0.0, g.buffer_full_scale_l)],
                        action_ranges: actions,
                        hyper,
                    },
                    seed,
                )
                .map_err(LearnedError::Config)?,
            )),
        };
        Ok(Learned {
            config,
            net,
            mark: Mark::default(),
            counters: LearnedCounters::default(),
            action_sums: [0.0; 4],
            action_count: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &LearnedConfig {
        &self.config
    }

    /// Learning statistics.
    pub fn counters(&self) -> LearnedCounters {
        self.counters
    }

    /// The mean of the actions decided since the last call (vibration conveyor: the
    /// fraction of decisions with it on, as 0 or 1 when all agree), None if none was.
    pub fn take_mean_action(&mut self) -> Option<MeanAction> {
        let n = self.action_count as f64;
        let s = self.action_sums;
        self.action_sums = [0.0; 4];
        self.action_count = 0;
        (n > 0.0).then(|| MeanAction {
            vacuum_pump_1_priming_s: s[0] / n,
            vacuum_pump_2_priming_s: s[1] / n,
            belt_conveyor_rpm: s[2] / n,
            vibration_conveyor_on_fraction: s[3] / n,
        })
    }

    /// Current exploration σ (fraction of range).
    pub fn sigma(&self) -> f32 {
        match &self.net {
            Net::Paper(n) => n.sigma(),
            Net::Dosing(n) => n.sigma(),
        }
    }

    /// Length of [`Learned::export`]'s output for this configuration (bytes).
    pub fn snapshot_len(&self) -> usize {
        match &self.net {
            Net::Paper(_) => PaperNet::SNAPSHOT_LEN,
            Net::Dosing(_) => DosingNet::SNAPSHOT_LEN,
        }
    }

    /// The learner's complete state (weights, traces, RNG, schedules, pending decision) in
    /// the learner's versioned, checksummed snapshot format.
    pub fn export(&self) -> Vec<u8> {
        let mut buf = vec![0u8; self.snapshot_len()];
        // The buffer has exactly SNAPSHOT_LEN bytes, so export cannot fail.
        let written = self.export_into(&mut buf);
        debug_assert!(written);
        buf
    }

    /// [`Learned::export`] into a caller's buffer of at least [`Learned::snapshot_len`]
    /// bytes, without allocating (for use inside the scan). Returns false, writing nothing,
    /// if the buffer is too short.
    pub fn export_into(&self, buf: &mut [u8]) -> bool {
        match &self.net {
            Net::Paper(n) => n.export(buf).is_ok(),
            Net::Dosing(n) => n.export(buf).is_ok(),
        }
    }

    /// The kind tag of this learner's retain files: CRC-32 of [`Learned::retain_identity`],
    /// so a file of a learner with another shape is refused before its payload is looked at.
    pub fn retain_kind(&self) -> u32 {
        crate::retain::crc32(&self.retain_identity())
    }

    /// What a retain file's payload must fit, written out byte by byte so that it changes
    /// only when the payload's meaning does (never with a renamed type or variant):
    ///
    /// | bytes | value |
    /// |---|---|
    /// | 0..2 | `"LR"` |
    /// | 2 | [`RETAIN_IDENTITY_VERSION`] |
    /// | 3 | state choice ([`StateChoice::code`]) |
    /// | 4..6 | learner snapshot format version ([`learner::snapshot::VERSION`], LE) |
    /// | 6..10 | snapshot length in bytes ([`Learned::snapshot_len`], u32 LE) |
    pub fn retain_identity(&self) -> [u8; 10] {
        let mut id = [0u8; 10];
        id[..2].copy_from_slice(b"LR");
        id[2] = RETAIN_IDENTITY_VERSION;
        id[3] = self.config.state.code();
        id[4..6].copy_from_slice(&learner::snapshot::VERSION.to_le_bytes());
        // A snapshot is a few tens of kB: far below u32::MAX.
        id[6..].copy_from_slice(&(self.snapshot_len() as u32).to_le_bytes());
        id
    }

    /// Restore a snapshot written by [`Learned::export`] of a learner with the same state
    /// choice and ranges. Everything is validated first; on error nothing changes.
    ///
    /// # Errors
    /// [`LearnedError::SnapshotLength`] or [`LearnedError::Snapshot`] says which check
    /// failed.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), LearnedError> {
        let expected = self.snapshot_len();
        if bytes.len() != expected {
            return Err(LearnedError::SnapshotLength {
                got: bytes.len(),
                expected,
            });
        }
        match &mut self.net {
            Net::Paper(n) => n.restore(bytes),
            Net::Dosing(n) => n.restore(bytes),
        }
        .map_err(LearnedError::Snapshot)?;
        // The pending decision's reward mark is not in the snapshot: learn nothing across
        // the restart (the next decision starts a new chain).
        self.mark = Mark::default();
        Ok(())
    }

    /// Litres per stock element from the level signals (None if any that is used is not
    /// good). Buffer 2's continuous level is read only by the [`RewardChoice::ModuleFlow`]
    /// reward (which [`Controller::needs`] declares, so a map without it is refused before
    /// the first scan); for the other readings buffer 2's entry is 0 and never read.
    fn stock(&self, inputs: &ProcessInputs) -> Option<[f64; 4]> {
        let g = &self.config.ranges;
        let hopper = g.mini_hopper_full_scale_l / 100.0;
        let buffer = g.buffer_full_scale_l / 100.0;
        let buffer_2 = if self.config.reward.kind == RewardChoice::ModuleFlow {
            inputs.buffer_2_level_pct.get()?? * buffer
        } else {
            0.0
        };
        Some([
            inputs.mini_hopper_1_level_pct.get()? * hopper,
            buffer_2,
            inputs.mini_hopper_2_level_pct.get()? * hopper,
            inputs.buffer_3_weight_kg.get()? / g.weight_kg_per_l,
        ])
    }

    /// The reward of the period from the last mark to `inputs` (None if it cannot be
    /// measured): energy from the meters, volumes as the control program estimated them over
    /// the period (`volumes`).
    fn reward(
        &self,
        inputs: &ProcessInputs,
        volumes: &VolumeEstimates,
        stock: &[f64; 4],
    ) -> Option<f64> {
        let start = self.mark.meters?;
        let e = inputs.meters.get()?.since(&start);
        // Metered per module, a period whose pump shares could not be estimated has no
        // known `Σ e`: not learned from.
        if e.split_blind {
            return None;
        }
        let w = &self.config.reward;
        let moved = match w.kind {
            RewardChoice::DemandRelative => -volumes.shortfall_l,
            RewardChoice::Delivered => volumes.delivered_l,
            RewardChoice::ModuleFlow => {
                let d = |k: usize| stock[k] - self.mark.stock_l[k];
                5.0 * volumes.delivered_l + d(0) + 2.0 * d(1) + 3.0 * d(2) + 4.0 * d(3)
            }
        };
        let r = eq35(
            w.weights(),
            moved,
            e.energy_kj.supply_kj(),
            volumes.spilled_l,
        );
        Some(r * self.config.reward_scale)
    }

    /// Hand each pump cycle that completed in the period to the learner (cycle credit):
    /// reward = minus its energy per litre (kJ/L), a cycle that moved nothing counted as if it
    /// had moved 50 mL. A cycle whose readings were not good, or that completed in a period
    /// whose inputs were not all good, drops its latch, so the next cycle's outcome can never
    /// be credited to it.
    fn cycle_outcomes(&mut self, p: &PeriodOutcome) {
        if !self.config.hyper.priming_cycle_credit {
            return;
        }
        for (k, c) in p.pump_cycles.iter().enumerate() {
            let Some(c) = c else { continue };
            if !p.inputs_good {
                match &mut self.net {
                    Net::Paper(n) => n.discard_latch(k),
                    Net::Dosing(n) => n.discard_latch(k),
                };
                continue;
            }
            if c.cut_short && !self.config.hyper.cycle_learn_from_cut {
                match &mut self.net {
                    Net::Paper(n) => n.discard_latch(k),
                    Net::Dosing(n) => n.discard_latch(k),
                };
                self.counters.cycles_cut += 1;
                continue;
            }
            let reward = if c.good {
                -(c.energy_kj / c.volume_l.max(0.05)) as f32
            } else {
                f32::NAN
            };
            let outcome = match &mut self.net {
                Net::Paper(n) => n.cycle_outcome(k, reward, c.on_s as f32),
                Net::Dosing(n) => n.cycle_outcome(k, reward, c.on_s as f32),
            };
            if matches!(outcome, learner::CycleOutcome::Learned { .. }) {
                self.counters.cycle_updates += 1;
            }
        }
    }

    fn to_learner_action(&self, a: &Action) -> learner::Action<3, 1> {
        let g = &self.config.ranges;
        learner::Action {
            continuous: [
                a.vacuum_pump_1_priming_s as f32,
                a.vacuum_pump_2_priming_s as f32,
                a.belt_conveyor_rpm.clamp(0.0, g.belt_conveyor_max_rpm) as f32,
            ],
            binary: [a.vibration_conveyor_on],
        }
    }

    fn from_learner_action(a: &learner::Action<3, 1>) -> Action {
        Action {
            vacuum_pump_1_priming_s: f64::from(a.continuous[0]),
            vacuum_pump_2_priming_s: f64::from(a.continuous[1]),
            belt_conveyor_rpm: f64::from(a.continuous[2]),
            vibration_conveyor_on: a.binary[0],
        }
    }

    fn skip(&mut self) {
        match &mut self.net {
            Net::Paper(n) => n.skip(),
            Net::Dosing(n) => n.skip(),
        }
    }
}

impl Controller for Learned {
    fn name(&self) -> &'static str {
        ControllerKind::Learner.name()
    }

    fn needs(&self) -> &'static [&'static str] {
        match self.config.reward.kind {
            RewardChoice::ModuleFlow => &["buffer_2_level"],
            RewardChoice::DemandRelative | RewardChoice::Delivered => &[],
        }
    }

    fn decide(
        &mut self,
        inputs: &ProcessInputs,
        _now_s: f64,
        previous: Option<&PeriodOutcome>,
    ) -> Action {
        // First the pump cycles that completed: each settles (or drops) the latched priming
        // time it belongs to, whatever happens to this decision.
        if let Some(p) = previous {
            self.cycle_outcomes(p);
        }
        let stock = match self.stock(inputs) {
            Some(s) if inputs.all_good() => s,
            _ => {
                // Nothing is learned across a period that ends (or began) on bad inputs.
                self.counters.skipped_not_good += 1;
                self.skip();
                self.mark = Mark::default();
                return Action::OFF;
            }
        };
        let reward = previous.and_then(|p| self.reward(inputs, &p.volumes, &stock));
        let latched =
            self.config.priming_credit_when_latched || self.config.hyper.priming_cycle_credit;
        let took_effect = match previous {
            Some(p) if latched => [
                p.applied.priming_took_effect[0],
                p.applied.priming_took_effect[1],
                true,
            ],
            _ => [true; 3],
        };
        let (reward, applied) = match (previous, reward) {
            (Some(p), Some(_))
                if p.applied.overridden.any() && !self.config.learn_when_overridden =>
            {
                self.counters.overridden += 1;
                self.skip();
                (0.0, self.to_learner_action(&Action::OFF))
            }
            (Some(p), Some(r)) if p.inputs_good => {
                self.counters.overridden += u64::from(p.applied.overridden.any());
                (r as f32, self.to_learner_action(&p.applied.action))
            }
            (Some(_), _) => {
                self.counters.skipped_not_good += 1;
                self.skip();
                (0.0, self.to_learner_action(&Action::OFF))
            }
            (None, _) => (0.0, self.to_learner_action(&Action::OFF)),
        };
        self.mark = Mark {
            meters: inputs.meters.get(),
            stock_l: stock,
        };
        let bin = [inputs.buffer_2_full.value, inputs.buffer_3_full.value];
        let decision = match &mut self.net {
            Net::Paper(n) => n.step_with_effect(
                &Observation {
                    binary: bin,
                    continuous: [stock[0] as f32, stock[2] as f32],
                },
                reward,
                &applied,
                &took_effect,
            ),
            Net::Dosing(n) => n.step_with_effect(
                &Observation {
                    binary: bin,
                    continuous: [stock[0] as f32, stock[2] as f32, stock[3] as f32],
                },
                reward,
                &applied,
                &took_effect,
            ),
        };
        match decision {
            Ok(d) => {
                self.counters.decisions += 1;
                if matches!(d.outcome, Outcome::Learned { .. }) {
                    self.counters.updates += 1;
                }
                let a = Self::from_learner_action(&d.action);
                self.action_sums[0] += a.vacuum_pump_1_priming_s;
                self.action_sums[1] += a.vacuum_pump_2_priming_s;
                self.action_sums[2] += a.belt_conveyor_rpm;
                self.action_sums[3] += f64::from(u8::from(a.vibration_conveyor_on));
                self.action_count += 1;
                a
            }
            Err(_) => {
                self.counters.rejected += 1;
                self.mark = Mark::default();
                Action::OFF
            }
        }
    }

    fn episode_end(&mut self, _episode: &EpisodeRecord) {
        match &mut self.net {
            Net::Paper(n) => n.end_episode(),
            Net::Dosing(n) => n.end_episode(),
        }
    }

    /// [`Learned::sigma`]: the Gaussian policy's σ, a fraction of each continuous action's
    /// range.
    fn exploration_sigma(&self) -> Option<f64> {
        Some(f64::from(self.sigma()))
    }
}
