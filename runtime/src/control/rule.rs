//! `rule`: what a good automation engineer writes with the plant's data sheet in hand.
//!
//! Every stage moves material only when the next one needs it, and then in its most
//! efficient mode:
//!
//! - belt conveyor: at its lowest specific energy (J/L; with the published linear power and
//!   flow, eq. 26/31, that is its maximum speed) while mini hopper 1 is below a start level,
//!   until it reaches a stop level (two-point control with hysteresis);
//! - vibration conveyor (on/off, fixed J/L): the same on mini hopper 2;
//! - vacuum pumps: a pump's evacuation phase costs energy and moves nothing and its flow rises
//!   during conveying (section 5.2), so the energy per litre is lowest for a full cycle —
//!   the priming time is the full useful on-time (4.575 s, 9.5 s). A pump is started only
//!   when its source mini hopper holds a full load (plus a margin), and its destination
//!   buffer is filled by two-point control on its switches: filling starts when the 20 %
//!   empty switch comes on and stops when the 80 % full switch does (the interlock also
//!   refuses a start into a full buffer).
//!
//! An input that is not good makes the stage it controls stop for that decision (and the
//! interlocks agree), without resetting the stage's two-point latch: after a lost scan the
//! controller carries on where it was in its bands.
//! Nothing here allocates or panics.

use serde::{Deserialize, Serialize};

use super::{
    Action, Controller, ControllerKind, PeriodOutcome, PlantConstants, ProcessInputs, Signal,
};

/// Settings of the rule controller (levels in % of the element's volume).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleConfig {
    /// Belt conveyor speed while running (rpm).
    pub belt_conveyor_rpm: f64,
    /// Start the belt below this mini hopper 1 level.
    pub mini_hopper_1_start_pct: f64,
    /// Stop the belt at this mini hopper 1 level.
    pub mini_hopper_1_stop_pct: f64,
    /// Start the vibration conveyor below this mini hopper 2 level.
    pub mini_hopper_2_start_pct: f64,
    /// Stop the vibration conveyor at this mini hopper 2 level.
    pub mini_hopper_2_stop_pct: f64,
    /// Vacuum pump 1 priming time (s).
    pub vacuum_pump_1_priming_s: f64,
    /// Vacuum pump 2 priming time (s).
    pub vacuum_pump_2_priming_s: f64,
    /// Start vacuum pump 1 only with at least this mini hopper 1 level.
    pub vacuum_pump_1_min_source_pct: f64,
    /// Start vacuum pump 2 only with at least this mini hopper 2 level.
    pub vacuum_pump_2_min_source_pct: f64,
}

impl RuleConfig {
    /// Tuned from the plant's constants: full cycles, a source holding a full load + 5 %,
    /// the belt at its most efficient speed, hopper bands clear of the interlock limits.
    pub fn from_plant(plant: &PlantConstants) -> Self {
        let load_pct = |load_l: f64| 100.0 * load_l / plant.mini_hopper_volume_l + 5.0;
        RuleConfig {
            belt_conveyor_rpm: plant.belt_conveyor.most_efficient_rpm(),
            mini_hopper_1_start_pct: 60.0,
            mini_hopper_1_stop_pct: 80.0,
            mini_hopper_2_start_pct: 60.0,
            mini_hopper_2_stop_pct: 80.0,
            vacuum_pump_1_priming_s: plant.vacuum_pump_1.full_after_s,
            vacuum_pump_2_priming_s: plant.vacuum_pump_2.full_after_s,
            vacuum_pump_1_min_source_pct: load_pct(plant.vacuum_pump_1.nominal_load_l()),
            vacuum_pump_2_min_source_pct: load_pct(plant.vacuum_pump_2.nominal_load_l()),
        }
    }
}

impl Default for RuleConfig {
    fn default() -> Self {
        RuleConfig::from_plant(&PlantConstants::default())
    }
}

/// The rule controller, with its two-point latches.
#[derive(Debug, Clone)]
pub struct Rule {
    config: RuleConfig,
    belt_on: bool,
    vibration_on: bool,
    filling_buffer_2: bool,
    filling_buffer_3: bool,
}

impl Rule {
    /// A rule controller with these settings. Both buffers start in "filling" (up to their
    /// full switch), both conveyors off until a level below their start level is seen.
    pub fn new(config: RuleConfig) -> Self {
        Rule {
            config,
            belt_on: false,
            vibration_on: false,
            filling_buffer_2: true,
            filling_buffer_3: true,
        }
    }
}

/// Two-point control of a feeder on a continuous level: updates the latch `on` and returns
/// whether to run now. A level that is not good runs nothing and leaves the latch as it was
/// (a lost scan must not make the controller forget where it was in its band).
fn hysteresis(on: &mut bool, level: &Signal<f64>, start: f64, stop: f64) -> bool {
    match level.get() {
        Some(l) if l.is_finite() => {
            if l >= stop {
                *on = false;
            } else if l < start {
                *on = true;
            }
            *on
        }
        _ => false,
    }
}

/// Two-point control of a buffer on its empty and full switches: updates the latch and
/// returns whether to fill now. Switches that are not good fill nothing and leave the latch.
fn filling(latch: &mut bool, empty: &Signal<bool>, full: &Signal<bool>) -> bool {
    match (empty.get(), full.get()) {
        (Some(_), Some(true)) => {
            *latch = false;
            false
        }
        (Some(true), Some(false)) => {
            *latch = true;
            true
        }
        (Some(false), Some(false)) => *latch,
        _ => false,
    }
}

impl Controller for Rule {
    fn name(&self) -> &'static str {
        ControllerKind::Rule.name()
    }

    fn decide(&mut self, inputs: &ProcessInputs, _: f64, _: Option<&PeriodOutcome>) -> Action {
        let c = &self.config;
        let belt_on = hysteresis(
            &mut self.belt_on,
            &inputs.mini_hopper_1_level_pct,
            c.mini_hopper_1_start_pct,
            c.mini_hopper_1_stop_pct,
        );
        let vibration_on = hysteresis(
            &mut self.vibration_on,
            &inputs.mini_hopper_2_level_pct,
            c.mini_hopper_2_start_pct,
            c.mini_hopper_2_stop_pct,
        );
        let filling_buffer_2 = filling(
            &mut self.filling_buffer_2,
            &inputs.buffer_2_empty,
            &inputs.buffer_2_full,
        );
        let filling_buffer_3 = filling(
            &mut self.filling_buffer_3,
            &inputs.buffer_3_empty,
            &inputs.buffer_3_full,
        );
        let has_load = |level: &Signal<f64>, min: f64| level.get().is_some_and(|l| l >= min);
        let pump_1 = filling_buffer_2
            && has_load(
                &inputs.mini_hopper_1_level_pct,
                c.vacuum_pump_1_min_source_pct,
            );
        let pump_2 = filling_buffer_3
            && has_load(
                &inputs.mini_hopper_2_level_pct,
                c.vacuum_pump_2_min_source_pct,
            );
        Action {
            vacuum_pump_1_priming_s: if pump_1 {
                c.vacuum_pump_1_priming_s
            } else {
                0.0
            },
            vacuum_pump_2_priming_s: if pump_2 {
                c.vacuum_pump_2_priming_s
            } else {
                0.0
            },
            belt_conveyor_rpm: if belt_on { c.belt_conveyor_rpm } else { 0.0 },
            vibration_conveyor_on: vibration_on,
        }
    }
}
