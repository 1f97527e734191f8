//! `learner`: the RBF actor-critic of the paper (sections 3–4) as a `no_std`, allocation-free
//! library that could run inside a PLC task.
//!
//! - [`rbf`]: normalized Gaussian RBF features on a product grid (eq. 18–21), computed as a
//!   product of per-dimension factors.
//! - [`critic`]: `Q(s,a) = ωᵀφ(s,a)` (eq. 17, 20) learned by SARSA(λ) with accumulating or
//!   replacing eligibility traces.
//! - [`actor`]: the hybrid policy, Gibbs sampling for binary actions (eq. 23) and a Gaussian
//!   with RBF mean for continuous ones (eq. 24); policy-gradient (eq. 12–16) or natural
//!   actor-critic (eq. 22) updates.
//! - [`cycle`]: cycle-level (semi-Markov) credit for continuous actions that a caller latches
//!   at an event and that act for a whole cycle, such as a pump's priming time.
//! - [`config`]: what a learner is built from ([`Config`], [`HyperParameters`], [`Range`],
//!   [`Credit`]) and why a configuration is refused.
//! - [`io`]: what crosses the API at each decision ([`Observation`], [`Action`],
//!   [`Decision`], [`Outcome`], [`Counters`]).
//! - [`ActorCritic`] ([`agent`]): the learner the control program calls once per decision;
//!   its fixed feature map (which signal goes to which RBF axis) is a private module.
//! - [`snapshot`]: a flat, versioned, checksummed byte form for persistence, over a leaf
//!   byte codec with CRC-32.
//!
//! One decision flows: observation → state features `φ_s` → policy `π(·|s)` (actor) → action
//! drawn; then SARSA(λ) on the previous pair with the reward it earned (critic), and the actor
//! step with the advantage estimated from the critic (see [`agent`]).
//!
//! Only weights are learned; centers and widths are fixed from the signal ranges, as the paper
//! proposes for PLCs (section 4). All sizes are const generics, all storage fixed arrays of
//! `f32`; there is no clock, no allocation, no `unsafe`, and no panic on any number (non-finite
//! inputs are rejected or skipped and counted; see [`agent`]). Random numbers come from
//! `rand_xoshiro`'s xoshiro128++ through `rand`'s `Rng` trait.
//!
//! ```
//! use learner::{Action, Config, HyperParameters, Observation, PaperLearner, Range};
//! let config = Config {
//!     state_ranges: [Range::new(0.0, 100.0), Range::new(0.0, 100.0)], // mini hopper levels, %
//!     action_ranges: [Range::new(0.5, 5.0), Range::new(0.5, 5.0), Range::new(0.0, 1.0)],
//!     hyper: HyperParameters::default(),
//! };
//! let mut learner = PaperLearner::new(&config, 42).unwrap();
//! let obs = Observation { binary: [false, true], continuous: [40.0, 55.0] };
//! let first = learner.step(&obs, 0.0, &Action { continuous: [0.0; 3], binary: [false] }).unwrap();
//! // ... apply first.action through the interlocks, run the plant, measure the reward ...
//! let next = learner.step(&obs, -1.5, &first.action).unwrap();
//! assert!(matches!(next.outcome, learner::Outcome::Learned { .. }));
//! let mut buf = [0u8; PaperLearner::SNAPSHOT_LEN];
//! learner.export(&mut buf).unwrap();
//! ```
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod actor;
pub mod agent;
mod codec;
pub mod config;
pub mod critic;
pub mod cycle;
mod features;
pub mod io;
mod math;
pub mod rbf;
pub mod snapshot;

pub use actor::ActorUpdate;
pub use agent::{ActorCritic, PaperLearner};
pub use config::{
    Advantage, Config, ConfigError, Credit, HyperParameters, MIN_SIGMA, Range, WIDTHS,
};
pub use critic::{Traces, WEIGHT_LIMIT};
pub use cycle::CycleOutcome;
pub use io::{Action, Counters, Decision, Observation, Outcome, Rejected, SkipReason};
pub use snapshot::{ExportError, RestoreError};
