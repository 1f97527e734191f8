//! The learned controller's configuration: which state and reward reading, the signal
//! ranges it is told, the hyper-parameters in configuration form, and its errors. Plain data
//! (serde for the train config's `[learner]` table); validated when a [`super::Learned`] is
//! built.

use serde::{Deserialize, Serialize};

use learner::{ActorUpdate, Advantage, Credit, HyperParameters, Traces};

use crate::control::PlantConstants;
use crate::episode::Eq35Weights;

/// Which state the learner sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StateChoice {
    /// Table 1: the full switches of buffer 2 and dosing buffer 3, mini hopper 1 and 2
    /// levels.
    #[default]
    Paper,
    /// Table 1 plus the dosing buffer 3 level.
    PaperWithDosing,
}

impl StateChoice {
    /// The choice's code in a retain file's identity ([`Learned::retain_identity`](super::Learned::retain_identity)); fixed
    /// per choice, whatever the variant is called.
    pub const fn code(self) -> u8 {
        match self {
            StateChoice::Paper => 1,
            StateChoice::PaperWithDosing => 2,
        }
    }
}

/// Version of the byte layout of [`Learned::retain_identity`](super::Learned::retain_identity); a new layout gets a new
/// number, so no retain file is read under another layout's meaning.
pub const RETAIN_IDENTITY_VERSION: u8 = 1;

/// Which reward the learner maximises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RewardChoice {
    /// Eq. 35 with `m` the delivered volume measured against the demand, `m = D − demand =
    /// −shortfall` (see the module header).
    #[default]
    DemandRelative,
    /// Eq. 35 with `m` the volume delivered by the rotary feeder (the runtime's reading).
    Delivered,
    /// Eq. 35 per transport stage, summed (see the module header).
    ModuleFlow,
}

/// What the learner knows of the plant: the ranges of its signals, nothing else.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SignalRanges {
    /// Full scale of the mini hopper level signals (L at 100 %).
    pub mini_hopper_full_scale_l: f64,
    /// Full scale of the buffer level signals (L at 100 %).
    pub buffer_full_scale_l: f64,
    /// Scaling of the dosing buffer's weighing signal to volume (kg/L).
    pub weight_kg_per_l: f64,
    /// Vacuum pump 1 priming time setpoint range upper end (s); lower end 0.
    pub vacuum_pump_1_priming_max_s: f64,
    /// Vacuum pump 2 priming time setpoint range upper end (s); lower end 0.
    pub vacuum_pump_2_priming_max_s: f64,
    /// Belt conveyor speed setpoint range (rpm).
    pub belt_conveyor_min_rpm: f64,
    /// Belt conveyor speed setpoint range upper end (rpm).
    pub belt_conveyor_max_rpm: f64,
}

impl SignalRanges {
    /// The signal ranges of a plant's instrumentation (its sensors' full scales and its
    /// setpoints' ranges; no flows, powers, curves or times).
    pub fn of(plant: &PlantConstants) -> Self {
        SignalRanges {
            mini_hopper_full_scale_l: plant.mini_hopper_volume_l,
            buffer_full_scale_l: plant.buffer_volume_l,
            weight_kg_per_l: plant.bulk_density_kg_per_l,
            vacuum_pump_1_priming_max_s: plant.vacuum_pump_1.max_on_s,
            vacuum_pump_2_priming_max_s: plant.vacuum_pump_2.max_on_s,
            belt_conveyor_min_rpm: plant.belt_conveyor.min_rpm,
            belt_conveyor_max_rpm: plant.belt_conveyor.max_rpm,
        }
    }
}

impl Default for SignalRanges {
    fn default() -> Self {
        SignalRanges::of(&PlantConstants::default())
    }
}

/// Weights of the learner's reward (eq. 35).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnedReward {
    /// Which reading of `m`.
    pub kind: RewardChoice,
    /// `w_m`: per litre moved (per stage-litre for [`RewardChoice::ModuleFlow`]).
    pub per_litre_moved: f64,
    /// `w_e`: per kJ of supply-station energy.
    pub per_kj: f64,
    /// `w_p`: per litre spilled.
    pub per_litre_spilled: f64,
}

impl LearnedReward {
    /// The weights as eq. 35 takes them (`m` is the reading [`LearnedReward::kind`] chooses).
    pub fn weights(&self) -> Eq35Weights {
        Eq35Weights {
            w_m: self.per_litre_moved,
            w_e: self.per_kj,
            w_p: self.per_litre_spilled,
        }
    }
}

impl Default for LearnedReward {
    fn default() -> Self {
        LearnedReward {
            kind: RewardChoice::DemandRelative,
            per_litre_moved: 10.0,
            per_kj: 1.0,
            per_litre_spilled: 100.0,
        }
    }
}

/// Hyper-parameters in configuration form (see [`learner::HyperParameters`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnedHyper {
    /// γ (paper 0.9).
    pub gamma: f32,
    /// λ (paper 0.9).
    pub lambda: f32,
    /// Critic α₀ (paper 0.1).
    pub critic_alpha: f32,
    /// Actor α₀ (paper 0.1; 0.2 is compared in the README's variants).
    pub actor_alpha: f32,
    /// τ of `α = α₀ τ/(τ+e)` over episodes.
    pub alpha_decay_episodes: f32,
    /// Initial σ of the continuous actions (fraction of range).
    pub sigma: f32,
    /// Per-episode σ factor.
    pub sigma_decay: f32,
    /// σ floor (fraction of range).
    pub sigma_min: f32,
    /// Natural actor-critic update θ ← θ + αω (eq. 22) instead of the policy gradient.
    pub natural: bool,
    /// Replacing instead of accumulating traces.
    pub replacing_traces: bool,
    /// Hold each Gaussian mean inside its action range ([`learner::HyperParameters`]).
    pub mean_in_range: bool,
    /// Learn both priming times by cycle-level credit ([`learner::cycle`]): each latched
    /// priming time is judged by its own cycle's energy per litre, measured by the control
    /// program ([`crate::control::PumpCycle`]).
    pub priming_cycle_credit: bool,
    /// Step of a cycle-level update (fraction of the range; [`learner::HyperParameters`]).
    pub cycle_alpha: f32,
    /// NLMS rate of the cycle reward's baseline.
    pub cycle_baseline_alpha: f32,
    /// Antithetic sampling of the priming times ([`learner::HyperParameters`]).
    pub cycle_mirrored: bool,
    /// Score each priming time's cycle-level step with its sample as drawn, not with the
    /// on-time the cycle ran (whole scans) ([`learner::HyperParameters`]).
    pub cycle_score_sampled: bool,
    /// Share of each priming time's cycle-level step that moves its mean at every state
    /// alike ([`learner::HyperParameters`]).
    pub cycle_step_spread: f32,
    /// Also learn from pump cycles an interlock cut short (their on-time is the
    /// interlock's, not the decision's; default false).
    pub cycle_learn_from_cut: bool,
    /// Actor advantage `Q(s,a) − V(s)` from the critic instead of the TD error (eq. 13).
    pub q_minus_v: bool,
}

impl Default for LearnedHyper {
    fn default() -> Self {
        LearnedHyper {
            gamma: 0.9,
            lambda: 0.9,
            critic_alpha: 0.1,
            actor_alpha: 0.1,
            alpha_decay_episodes: 100.0,
            sigma: 0.2,
            sigma_decay: 0.99,
            sigma_min: 0.005,
            natural: false,
            replacing_traces: false,
            mean_in_range: false,
            priming_cycle_credit: true,
            cycle_alpha: 0.005,
            cycle_baseline_alpha: 0.8,
            cycle_mirrored: true,
            cycle_score_sampled: true,
            cycle_step_spread: 1.0,
            cycle_learn_from_cut: false,
            q_minus_v: false,
        }
    }
}

impl LearnedHyper {
    pub(super) fn to_learner(self) -> HyperParameters<3> {
        HyperParameters {
            gamma: self.gamma,
            lambda: self.lambda,
            critic_alpha: self.critic_alpha,
            actor_alpha: self.actor_alpha,
            compatible_alpha: self.critic_alpha,
            alpha_decay_episodes: self.alpha_decay_episodes,
            traces: if self.replacing_traces {
                Traces::Replacing
            } else {
                Traces::Accumulating
            },
            actor_update: if self.natural {
                ActorUpdate::NaturalCompatible
            } else {
                ActorUpdate::PolicyGradient
            },
            advantage: if self.q_minus_v {
                Advantage::QMinusV
            } else {
                Advantage::TdError
            },
            sigma: self.sigma,
            sigma_decay: self.sigma_decay,
            sigma_min: self.sigma_min,
            mean_in_range: self.mean_in_range,
            // The two priming times; the belt speed acts every scan.
            credit: if self.priming_cycle_credit {
                [Credit::Cycle, Credit::Cycle, Credit::PerDecision]
            } else {
                [Credit::PerDecision; 3]
            },
            cycle_alpha: self.cycle_alpha,
            cycle_baseline_alpha: self.cycle_baseline_alpha,
            cycle_mirrored: self.cycle_mirrored,
            cycle_score_sampled: self.cycle_score_sampled,
            cycle_step_spread: self.cycle_step_spread,
            ..HyperParameters::default()
        }
    }
}

/// Configuration of the `learner` controller (the `[learner]` table of a train config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnedConfig {
    /// State inputs.
    pub state: StateChoice,
    /// Reward.
    pub reward: LearnedReward,
    /// Factor applied to the reward before the learner sees it.
    pub reward_scale: f64,
    /// Hyper-parameters.
    pub hyper: LearnedHyper,
    /// The signal ranges.
    pub ranges: SignalRanges,
    /// Learn from periods in which an interlock overrode the decision (with the applied
    /// action); `false` drops those transitions like periods with bad inputs.
    pub learn_when_overridden: bool,
    /// Without cycle credit only: update the per-decision actor along a pump's priming time
    /// only in periods where it took effect
    /// ([`crate::control::AppliedAction::priming_took_effect`]); `false` updates it every
    /// period with the applied value (0 s for a refused start). Measured in the README.
    pub priming_credit_when_latched: bool,
}

impl Default for LearnedConfig {
    fn default() -> Self {
        LearnedConfig {
            state: StateChoice::Paper,
            reward: LearnedReward::default(),
            reward_scale: 1.0,
            hyper: LearnedHyper::default(),
            ranges: SignalRanges::default(),
            learn_when_overridden: true,
            priming_credit_when_latched: false,
        }
    }
}

/// Why a learned controller could not be built or restored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearnedError {
    /// The learner refused the configuration.
    #[error("learner configuration: {0}")]
    Config(learner::ConfigError),
    /// The reward weights or scale are not finite.
    #[error("learner configuration: reward weights and reward_scale must be finite")]
    Reward,
    /// A snapshot has another length than this learner's.
    #[error("learner snapshot: {got} bytes, this learner's snapshot has {expected}")]
    SnapshotLength {
        /// Bytes given.
        got: usize,
        /// Bytes of this learner's snapshot ([`Learned::snapshot_len`](super::Learned::snapshot_len)).
        expected: usize,
    },
    /// The learner refused the snapshot.
    #[error("learner snapshot: {0}")]
    Snapshot(learner::RestoreError),
}
