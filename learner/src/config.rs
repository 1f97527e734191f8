//! What a learner is built from: signal ranges ([`Range`]), hyper-parameters
//! ([`HyperParameters`]) and their domains, and why a configuration is refused
//! ([`ConfigError`]).
//!
//! # Guarantees
//! [`HyperParameters::default`] gives the paper's values (section 5.4) where it states them.
//! A [`Config`] that [`crate::ActorCritic::new`] accepts has finite ranges with `min < max`
//! and every hyper-parameter inside the domain its field states; per-action settings are
//! arrays of the learner's action count, so a setting for an action that does not exist does
//! not compile. Nothing here allocates or panics.

use crate::actor::ActorUpdate;
use crate::critic::Traces;
use core::fmt;

/// A signal's range in its own unit (`min < max`, both finite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower end.
    pub min: f32,
    /// Upper end.
    pub max: f32,
}

impl Range {
    /// `Range { min, max }`.
    pub const fn new(min: f32, max: f32) -> Self {
        Self { min, max }
    }

    /// `1 / (max − min)` if the range is finite with `min < max` and that is finite.
    pub(crate) fn inv_span(&self) -> Option<f32> {
        let span = self.max - self.min;
        let inv = 1.0 / span;
        (self.min.is_finite()
            && self.max.is_finite()
            && span > 0.0
            && span.is_finite()
            && inv.is_finite())
        .then_some(inv)
    }
}

/// Which advantage estimate `Â(s,a)` drives the actor (eq. 12–13).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Advantage {
    /// The TD error of the state value derived from the critic, `r + γV(s') − V(s)`; its
    /// expectation given `(s, a)` is `Q(s,a) − V(s)` (eq. 13). Unbiased w.r.t. critic errors
    /// in `Q(s,a)`; the default.
    TdError,
    /// `Q(s,a) − V(s)` straight from the critic (eq. 13, 15): lower variance, relies on the
    /// critic being accurate.
    QMinusV,
}

/// How the actor credits one continuous action ([`HyperParameters::credit`]).
///
/// The setting is an array of the learner's continuous-action count:
/// ```
/// use learner::{ActorCritic, Config, Credit, HyperParameters, Range};
/// type OneAction = ActorCritic<0, 0, 1, 0, 3, 1, 3>;
/// let cfg = Config {
///     state_ranges: [],
///     action_ranges: [Range::new(0.0, 15.0)],
///     hyper: HyperParameters { credit: [Credit::Cycle; 1], ..HyperParameters::default() },
/// };
/// assert!(OneAction::new(&cfg, 0).is_ok());
/// ```
/// so naming an action that does not exist does not compile:
/// ```compile_fail
/// use learner::{ActorCritic, Config, Credit, HyperParameters, Range};
/// type OneAction = ActorCritic<0, 0, 1, 0, 3, 1, 3>;
/// let cfg = Config {
///     state_ranges: [],
///     action_ranges: [Range::new(0.0, 15.0)],
///     // two settings for one action
///     hyper: HyperParameters { credit: [Credit::Cycle; 2], ..HyperParameters::default() },
/// };
/// let _ = OneAction::new(&cfg, 0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Credit {
    /// The per-decision actor step of eq. 12–16 or 22 ([`crate::actor`]); the paper's.
    #[default]
    PerDecision,
    /// Cycle-level credit for an action that a caller latches at an event and that acts for
    /// a whole cycle ([`crate::cycle`]): no per-decision actor step along it, its mean held
    /// inside its range, and [`crate::ActorCritic::cycle_outcome`] reports each cycle.
    Cycle,
}

/// Learning hyper-parameters of a learner with `AC` continuous actions. [`Default`] gives the
/// paper's values (section 5.4) where it states them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HyperParameters<const AC: usize> {
    /// Discount factor γ ∈ [0, 1] (paper: 0.9).
    pub gamma: f32,
    /// Trace decay λ ∈ [0, 1], with γλ < 1 (paper: 0.9).
    pub lambda: f32,
    /// Initial critic learning rate α (paper: 0.1).
    pub critic_alpha: f32,
    /// Initial actor learning rate (paper: the same α, 0.1).
    pub actor_alpha: f32,
    /// Initial learning rate of the compatible-feature fit (natural actor-critic only).
    pub compatible_alpha: f32,
    /// τ of the schedule `α_e = α₀ τ / (τ + e)` over episodes `e`; `f32::INFINITY` keeps α
    /// constant. Default 100 (α halves by episode 100; the paper's runs settle by ~250).
    pub alpha_decay_episodes: f32,
    /// Eligibility trace kind.
    pub traces: Traces,
    /// Actor update rule.
    pub actor_update: ActorUpdate,
    /// Advantage estimate used by the actor.
    pub advantage: Advantage,
    /// Initial exploration σ of the continuous actions, as a fraction of their range,
    /// in `[MIN_SIGMA, 1]`.
    pub sigma: f32,
    /// Per-episode factor κ of σ (1 = no decay).
    pub sigma_decay: f32,
    /// Floor of σ, fraction of range (`MIN_SIGMA ≤ σ_min ≤ σ`).
    pub sigma_min: f32,
    /// RBF σ of continuous dimensions as a fraction of the center spacing, in `WIDTHS`
    /// (default 1).
    pub continuous_width: f32,
    /// RBF σ of binary dimensions as a fraction of the center spacing 1, in `WIDTHS`
    /// (default ½).
    pub binary_width: f32,
    /// Hold every Gaussian mean inside its action range: `μ = clamp(θᵀφ_s, 0, 1)` and a
    /// policy-gradient step that would push `θᵀφ_s` further out is dropped (see
    /// [`crate::actor`]). Default false, the paper's unbounded mean ([`Credit::Cycle`]
    /// actions are held in range either way).
    pub mean_in_range: bool,
    /// How each continuous action is credited. Default [`Credit::PerDecision`] for all.
    pub credit: [Credit; AC],
    /// Step of a cycle-level update, as a fraction of the action's range per unit of
    /// normalized advantage × standard score (constant; default 0.02).
    pub cycle_alpha: f32,
    /// NLMS rate of the cycle reward's baseline (default 0.2).
    pub cycle_baseline_alpha: f32,
    /// Antithetic sampling of cycle-credited actions: every second latched sample mirrors
    /// the one before it about the mean (`μ − σz` after `μ + σz`).
    pub cycle_mirrored: bool,
    /// Score a cycle-level step with the latched sample's standard score as it was drawn,
    /// instead of the value the cycle ran at (`applied` of
    /// [`crate::ActorCritic::cycle_outcome`]): the score-function gradient of the sample
    /// the learner drew, so a caller's rounding of the value (a timer counting whole scans)
    /// adds neither noise nor bias to the score (default false).
    pub cycle_score_sampled: bool,
    /// Share `ρ ∈ [0, 1]` of a cycle-level step that moves the action's mean at every state
    /// alike; the rest moves it at the latched state, as by normalized LMS (default 0). With
    /// `ρ = 1` a latched choice whose best value hardly depends on the state learns from
    /// every cycle, instead of each state's mean from its own few.
    pub cycle_step_spread: f32,
}

impl<const AC: usize> Default for HyperParameters<AC> {
    fn default() -> Self {
        Self {
            gamma: 0.9,
            lambda: 0.9,
            critic_alpha: 0.1,
            actor_alpha: 0.1,
            compatible_alpha: 0.1,
            alpha_decay_episodes: 100.0,
            traces: Traces::Accumulating,
            actor_update: ActorUpdate::PolicyGradient,
            advantage: Advantage::TdError,
            sigma: 0.2,
            sigma_decay: 1.0,
            sigma_min: 0.02,
            continuous_width: 1.0,
            binary_width: 0.5,
            mean_in_range: false,
            credit: [Credit::PerDecision; AC],
            cycle_alpha: 0.02,
            cycle_baseline_alpha: 0.2,
            cycle_mirrored: false,
            cycle_score_sampled: false,
            cycle_step_spread: 0.0,
        }
    }
}

impl<const AC: usize> HyperParameters<AC> {
    /// Per continuous action: is its Gaussian mean held inside the range ([`Self::mean_in_range`]
    /// for all, and always for [`Credit::Cycle`] actions)?
    pub(crate) fn mean_held(&self) -> [bool; AC] {
        self.credit
            .map(|c| self.mean_in_range || c == Credit::Cycle)
    }

    /// Every field inside the domain its documentation states.
    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        let bad = |name| Err(ConfigError::HyperParameter { name });
        let unit = |x: f32| (0.0..=1.0).contains(&x);
        let rate = |x: f32| x.is_finite() && x >= 0.0;
        let pos = |x: f32| x.is_finite() && x > 0.0;
        if !unit(self.gamma) {
            return bad("gamma");
        }
        if !unit(self.lambda) || self.gamma * self.lambda >= 1.0 {
            return bad("lambda");
        }
        if !rate(self.critic_alpha) {
            return bad("critic_alpha");
        }
        if !rate(self.actor_alpha) {
            return bad("actor_alpha");
        }
        if !rate(self.cycle_alpha) {
            return bad("cycle_alpha");
        }
        if !rate(self.cycle_baseline_alpha) || self.cycle_baseline_alpha > 1.0 {
            return bad("cycle_baseline_alpha");
        }
        if !unit(self.cycle_step_spread) {
            return bad("cycle_step_spread");
        }
        if !rate(self.compatible_alpha) {
            return bad("compatible_alpha");
        }
        if self.alpha_decay_episodes.is_nan() || self.alpha_decay_episodes <= 0.0 {
            return bad("alpha_decay_episodes");
        }
        if !((MIN_SIGMA..=1.0).contains(&self.sigma)) {
            return bad("sigma");
        }
        if !(pos(self.sigma_decay) && self.sigma_decay <= 1.0) {
            return bad("sigma_decay");
        }
        if !((MIN_SIGMA..=self.sigma).contains(&self.sigma_min)) {
            return bad("sigma_min");
        }
        if !(WIDTHS.contains(&self.continuous_width)) {
            return bad("continuous_width");
        }
        if !(WIDTHS.contains(&self.binary_width)) {
            return bad("binary_width");
        }
        Ok(())
    }
}

/// Everything needed to build a learner besides the seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config<const SC: usize, const AC: usize> {
    /// Ranges of the continuous state signals (binary ones are 0/1 by nature).
    pub state_ranges: [Range; SC],
    /// Ranges of the continuous actions; sampled actions are clamped to them.
    pub action_ranges: [Range; AC],
    /// Hyper-parameters.
    pub hyper: HyperParameters<AC>,
}

/// Why a [`Config`] was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigError {
    /// Continuous state range `index` is not finite with `min < max`.
    StateRange {
        /// Index into `state_ranges`.
        index: usize,
    },
    /// Continuous action range `index` is not finite with `min < max`.
    ActionRange {
        /// Index into `action_ranges`.
        index: usize,
    },
    /// A hyper-parameter is outside its domain; the field name is given.
    HyperParameter {
        /// Field of [`HyperParameters`].
        name: &'static str,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::StateRange { index } => {
                write!(f, "state_ranges[{index}] must be finite with min < max")
            }
            Self::ActionRange { index } => {
                write!(f, "action_ranges[{index}] must be finite with min < max")
            }
            Self::HyperParameter { name } => write!(f, "hyper-parameter `{name}` out of range"),
        }
    }
}

impl core::error::Error for ConfigError {}

/// Smallest exploration σ (fraction of range): keeps the Gaussian score `(a − μ)/σ²` ≤ 10⁶.
pub const MIN_SIGMA: f32 = 1e-3;
/// Allowed RBF widths (fraction of the center spacing): keeps every `β` finite and positive.
pub const WIDTHS: core::ops::RangeInclusive<f32> = 0.1..=10.0;
