//! What crosses the learner's API at each decision: the [`Observation`] in, the
//! [`Decision`] out (an [`Action`] and the [`Outcome`] of learning from the previous one),
//! why a call was refused ([`Rejected`]) or an update skipped ([`SkipReason`]), and the
//! [`Counters`] of those events.
//!
//! # Guarantees
//! Plain data: nothing here allocates or panics.

use core::fmt;

/// One observation of the state: binary signals, then continuous ones, in the signals' units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation<const SB: usize, const SC: usize> {
    /// Binary state signals (e.g. buffer full/empty switches).
    pub binary: [bool; SB],
    /// Continuous state signals (e.g. mini hopper levels).
    pub continuous: [f32; SC],
}

/// A hybrid action: continuous set-points (in their units) and binary commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Action<const AC: usize, const AD: usize> {
    /// Continuous actions (e.g. priming times, belt speed), within their ranges.
    pub continuous: [f32; AC],
    /// Binary actions (e.g. vibration conveyor on/off).
    pub binary: [bool; AD],
}

/// Why a transition was not learned from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkipReason {
    /// The reward was NaN or infinite.
    NonFiniteReward,
    /// A continuous applied action was NaN or infinite.
    NonFiniteAppliedAction,
    /// The TD error, the advantage or the step `αδ` was not finite.
    NonFiniteTdError,
}

/// What happened to the previous transition during a call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// There was no pending pair (first decision, or after a skip/terminal/rejection).
    Started,
    /// The critic and the actor were updated.
    Learned {
        /// SARSA TD error δ.
        td_error: f32,
        /// Advantage estimate used by the actor.
        advantage: f32,
    },
    /// The update was skipped; weights unchanged, traces cleared.
    Skipped(SkipReason),
}

/// A decision: the next action and what was learned from the previous one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision<const AC: usize, const AD: usize> {
    /// The action to apply now.
    pub action: Action<AC, AD>,
    /// What happened to the previous transition.
    pub outcome: Outcome,
}

/// Why no decision could be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejected {
    /// A continuous observation was NaN or infinite.
    NonFiniteObservation,
    /// The policy produced a non-finite action (a guard; not reachable with finite weights).
    NonFiniteAction,
}

impl fmt::Display for Rejected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFiniteObservation => write!(f, "observation holds a non-finite value"),
            Self::NonFiniteAction => write!(f, "policy produced a non-finite action"),
        }
    }
}

impl core::error::Error for Rejected {}

/// Event counters since construction (restored with a snapshot).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// Actions handed out.
    pub decisions: u64,
    /// Transitions learned from.
    pub updates: u64,
    /// Transitions skipped or observations rejected because of a non-finite number.
    pub skipped_non_finite: u64,
    /// Transitions dropped by [`crate::ActorCritic::skip`].
    pub skipped_by_caller: u64,
    /// Episodes completed ([`crate::ActorCritic::end_episode`],
    /// [`crate::ActorCritic::terminate`]).
    pub episodes: u64,
}
