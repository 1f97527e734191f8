//! Evaluation of controller runs: the figures `ecoscan train` and `ecoscan demo` report,
//! computed in one place.
//!
//! - [`limit`]: the plant and demand at a time of a scenario ([`OperatingPoint`]), its
//!   energy limit (eq. 34 over the stages of eq. 31–33) and the limit attainable within the
//!   priming setpoint ranges; a scenario's [`Segment`]s and the time-integrated limit of a
//!   window over them.
//! - [`ledger`]: a run's account against the simulator's truth, episode by episode: the stock
//!   correction and the limit of the litres delivered, right across changes of the plant and
//!   the demand, with the argument why no controller can measure below it.
//! - [`stock`]: each stage's best specific energy ([`StageValues`]) and the energy embodied
//!   in the material held in the plant ([`Stock`]), from the simulator's ground truth or from
//!   the level sensors of the scan's image ([`SensedStock`]).
//! - [`window`]: statistics over episodes: means over the last episodes of a run, energy per
//!   litre, mean and sample deviation over seeds, trailing and rolling means, and the demo's
//!   per-run [`WindowMeans`].
//!
//! # What is measured
//! - Energy is the device's total counted energy (every actuator including the rotary
//!   feeder; electrical plus instrument air as the scenario counts it), because the energy
//!   limit is defined over the same stages.
//! - Energy per litre is *inventory-corrected*: a controller that ends a window with less
//!   material in the plant than it started with has delivered litres without paying for
//!   moving them, so the stock drawn down is added to the window's energy (and stock built
//!   up is credited), each storage's litres valued at the best specific energy of the stages
//!   that moved them there (of the plant in force), a vacuum pump's cycle in progress at what
//!   it has cost so far ([`ledger`] has why this makes the limit a bound on any window).
//! - Energy per litre of no volume is undefined: `NaN` (JSON `null`), never a panic.
//!
//! Everything here is a pure function of its inputs; nothing panics.

pub mod ledger;
pub mod limit;
pub mod stock;
pub mod window;

pub use ledger::{EpisodeAccount, Ledger, Sample};
pub use limit::{
    OperatingPoint, Segment, attainable_limit_j_per_l, demanded_l, window_limit_j_per_l,
};
pub use stock::{MissingSignal, PumpCycle, SensedStock, StageValues, Stock};
pub use window::{
    Stat, WindowMeans, holds_from, j_per_l, mean, rolling_j_per_l, tail, trailing_means,
};
