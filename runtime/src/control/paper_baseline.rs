//! `paper-baseline`: the conventional PLC program the paper compares against.
//!
//! Paper section 5.4 describes the baseline only by its behaviour: "a deceleration or
//! increased shut-off times of the conveyors in contrast to a continuous operation in the
//! baseline", with vacuum pumps that are "periodic by nature". So: both conveyors are commanded on all the time, the belt at its nominal speed,
//! and both vacuum pumps cycle continuously with fixed priming times; the interlocks (always
//! on) stop what would overflow.
//!
//! It is deliberately *not* made more wasteful than that: the nominal belt speed defaults to
//! the top of the published range (1850 rpm, also its best specific energy, eq. 26/31) and the
//! priming times to each pump's full useful on-time (4.575 s, 9.5 s), the best energy per
//! litre a fixed cycle can have. Both are configurable.
//!
//! Consequence worth knowing when comparing against it: with the interlocks gating every
//! stage (feeders stop at the mini hoppers' level limit, pumps do not start into a full
//! buffer) and every stage at its best setting, this program moves material only when the
//! next stage has room and each litre at the stage's best specific energy. On a plant whose
//! stages have fixed best operating points it is therefore efficient per litre; it differs
//! from `rule` in that it is run by its interlocks (they trip in normal operation) instead of
//! by control levels, and in holding every buffer near full.

use serde::{Deserialize, Serialize};

use super::{Action, Controller, ControllerKind, PeriodOutcome, PlantConstants, ProcessInputs};

/// Settings of the paper baseline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperBaselineConfig {
    /// Nominal belt conveyor speed (rpm), running continuously.
    pub belt_conveyor_rpm: f64,
    /// Fixed priming time of vacuum pump 1 (s).
    pub vacuum_pump_1_priming_s: f64,
    /// Fixed priming time of vacuum pump 2 (s).
    pub vacuum_pump_2_priming_s: f64,
}

impl PaperBaselineConfig {
    /// Defaults from the plant: belt at its maximum speed, pumps at their full useful on-time.
    pub fn from_plant(plant: &PlantConstants) -> Self {
        PaperBaselineConfig {
            belt_conveyor_rpm: plant.belt_conveyor.max_rpm,
            vacuum_pump_1_priming_s: plant.vacuum_pump_1.full_after_s,
            vacuum_pump_2_priming_s: plant.vacuum_pump_2.full_after_s,
        }
    }
}

impl Default for PaperBaselineConfig {
    fn default() -> Self {
        PaperBaselineConfig::from_plant(&PlantConstants::default())
    }
}

/// The conventional PLC program: the same action every decision.
#[derive(Debug, Clone)]
pub struct PaperBaseline {
    config: PaperBaselineConfig,
}

impl PaperBaseline {
    /// A baseline with these settings.
    pub fn new(config: PaperBaselineConfig) -> Self {
        PaperBaseline { config }
    }
}

impl Controller for PaperBaseline {
    fn name(&self) -> &'static str {
        ControllerKind::PaperBaseline.name()
    }

    fn decide(&mut self, _: &ProcessInputs, _: f64, _: Option<&PeriodOutcome>) -> Action {
        Action {
            vacuum_pump_1_priming_s: self.config.vacuum_pump_1_priming_s,
            vacuum_pump_2_priming_s: self.config.vacuum_pump_2_priming_s,
            belt_conveyor_rpm: self.config.belt_conveyor_rpm,
            vibration_conveyor_on: true,
        }
    }
}
