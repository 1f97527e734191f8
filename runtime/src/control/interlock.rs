//! Interlocks: the last stage before the outputs, every scan, whatever the controller.
//!
//! Paper section 5.1: "to assure a safe operation of the process, some interlocks to avoid
//! buffer overflows are implemented at the basic PLC level using the available sensor
//! information". Here, per actuator:
//!
//! | interlock | actuator forced off | when |
//! |---|---|---|
//! | `mini_hopper_1_limit` | belt conveyor | mini hopper 1 overflow switch, or level ≥ limit (held until the level is back below the release level) |
//! | `mini_hopper_2_limit` | vibration conveyor | the same for mini hopper 2 |
//! | `buffer_2_full` | vacuum pump 1 | buffer 2's full switch is on (no start; a running pump stops) |
//! | `buffer_3_full` | vacuum pump 2 | dosing buffer 3's full switch is on |
//! | `vacuum_pump_1_discharge_would_not_fit` | vacuum pump 1 | what it can still put into buffer 2, one scan ahead, exceeds buffer 2's room (below) |
//! | `vacuum_pump_2_discharge_would_not_fit` | vacuum pump 2 | the same against dosing buffer 3's room |
//! | `vacuum_pump_1_waits_for_room` | vacuum pump 1 (direct kind) | no start since buffer 2's full switch was last on, until buffer 2 has its restart room free below it (below) |
//! | `vacuum_pump_2_waits_for_room` | vacuum pump 2 (direct kind) | the same for dosing buffer 3 |
//! | `*_input_not_good` | that actuator | any input the actuator's interlocks depend on is not Good |
//! | `*_discrepancy` | that actuator, for the rest of the run | its discrepancy alarm was raised ([`super::discrepancy`]): its running feedback disagreed with its command for the discrepancy time |
//! | `downstream_actuator_runs_uncommanded` | every actuator upstream of one that runs although commanded off | while that alarm is raised |
//! | `device_watchdog_tripped` | all | the device reports its heartbeat watchdog tripped: it holds every actuator off, and the control program mirrors that so its pump sequences and the applied action stay true |
//!
//! What a pump can still put into its destination depends on its kind, a data-sheet fact
//! (`kind` in the map's `[plant.vacuum_pump_1|2]`, [`super::PumpKind`];
//! [`PumpConstants::still_to_come_l`]):
//! - a **container** pump (the lab plant's, section 5.2) discharges its whole internal
//!   container when it is switched off, so stopping it cannot undo what it holds; it can only
//!   stop it holding more. Its content one scan ahead, bounded from above by
//!   [`PumpConstants::load_bound_l`], must fit in the destination's room, and the full switch
//!   stopping it is already too late for what it holds (hence the room check below);
//! - a **direct** pump conveys straight into the destination while on, and switched off its
//!   flow stops: what it conveyed is in the destination already (in the dosing buffer's
//!   weight too, so it is not counted again), and only what one more scan can add (its rate
//!   bound times the scan, nothing during its evacuation) must fit. The device obeys a
//!   command within the scan (the discrepancy monitor catches a pump that does not), so
//!   nothing runs on after that. Its full switch stops it as it stops any feeder.
//!
//!
//! Why a direct pump waits for room after its full switch: every start costs its evacuation
//! time's energy before anything flows (section 5.2), and a direct pump started as soon as
//! the switch goes off again conveys only the switch's hysteresis before the switch stops it
//! again — cycle after cycle, nearly all of each one's energy spent on evacuation. So once
//! the full switch has been on, a start is refused until the destination has its restart
//! room free below its full switch ([`PlantConstants::direct_restart_room_l`]: two nominal
//! loads, at most the band between the switches): dosing buffer 3 by its weight, buffer 2
//! by its continuous level when mapped; either by its empty switch (below it the band is
//! free). The next cycle, ended by the full switch again, then conveys at least that room.
//! A container pump does not need this: its full switch refuses a start only, its load
//! comes at switch-off.
//!
//! The rooms:
//! - buffer 2 (pump 1): while the full switch is off the buffer holds less than 80 % of
//!   17.42 L, so at least 3.484 L is free, and nothing else feeds buffer 2 while pump 1 runs.
//!   Pump 1's container bound is 2.2 L (nominal 2.124 L), so the check never needs the
//!   continuous level (which is optional).
//! - dosing buffer 3 (pump 2): pump 2's container bound is 3.5 L (nominal 3.178 L), more than
//!   the 3.484 L above the full switch, so the room is computed from the weight: 17.42 L −
//!   weight / bulk density, less a margin. The weight is therefore one of pump 2's
//!   dependencies, whatever its kind.
//!
//! What a drive that does not obey means (feedback monitoring, as a PLC's drive blocks do it):
//! its interlocks can no longer be enforced, so the stage is unsafe.
//! - An actuator whose alarm was raised is locked out: commanded off from then on, whatever
//!   the controller asks and even when its feedback agrees again — a drive that failed to
//!   start is not restarted by the next command, one that could not be stopped is not set
//!   going again. Only a new run (the operator's reset) releases it.
//! - An actuator that runs although commanded off keeps drawing from its source and filling
//!   its destination, and nothing here can stop it. What can be done is to stop feeding it:
//!   every actuator upstream of it (in the flow order belt conveyor → vacuum pump 1 →
//!   vibration conveyor → vacuum pump 2) is forced off while the alarm lasts, so what the
//!   runaway can still move is bounded by what its source holds now. The actuators
//!   downstream are not stopped: under their own interlocks, as the controller runs them,
//!   they take its material away as far as their destinations have room (an interlock only
//!   forces off, never on). A belt that cannot be stopped has nothing upstream to stop:
//!   vacuum pump 1 may keep emptying mini hopper 1 into buffer 2 until buffer 2's switch
//!   stops it, and beyond that only the plant's own protection (a main contactor) can act.
//! - An actuator that does not run although commanded on moves nothing; the level
//!   interlocks of the stages upstream act as its source fills, as they do for any stop.
//!
//! An actuator whose feedback is not mapped is not monitored; then nothing of this applies.
//!
//! Trips are counted per interlock as events: a trip is a scan where the interlock overrides
//! a command that it did not override the scan before.
//!
//! Guarantees: no allocation, no panic, no clock; any non-good dependency yields "off".

use serde::{Deserialize, Serialize};

use super::discrepancy::{Actuator, Discrepancies};
use super::{Commands, PlantConstants, ProcessInputs, PumpConstants};

/// Settings of the interlocks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InterlockConfig {
    /// Mini hopper level at which its feeder is forced off (%). The overflow switch
    /// (the simulator's is at 95 %) also forces it off.
    pub mini_hopper_level_limit_pct: f64,
    /// Mini hopper level below which a tripped feeder is released again (%): the hysteresis
    /// keeps a conveyor from chattering on the limit.
    pub mini_hopper_release_pct: f64,
    /// Safety margin on a destination's room (L).
    pub room_margin_l: f64,
    /// The interlocks act (default). `false` passes every command through unchanged and
    /// counts no trip (nor discrepancy alarm): only for tests that must show what the interlocks prevent (the fault
    /// tests run random actions with them off and require a spill). Never turn them off on a
    /// plant.
    #[serde(default = "enabled_by_default")]
    pub enabled: bool,
}

const fn enabled_by_default() -> bool {
    true
}

impl Default for InterlockConfig {
    fn default() -> Self {
        InterlockConfig {
            mini_hopper_level_limit_pct: 90.0,
            mini_hopper_release_pct: 85.0,
            room_margin_l: 0.05,
            enabled: true,
        }
    }
}

/// Declares the interlocks once: variant, report name, doc.
macro_rules! interlocks {
    ($($(#[doc = $doc:literal])* $id:ident = $name:literal,)*) => {
        /// Identifies one interlock.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum InterlockId {
            $($(#[doc = $doc])* $id,)*
        }

        impl InterlockId {
            /// Every interlock, in report order.
            pub const ALL: [InterlockId; InterlockId::COUNT] = [$(InterlockId::$id,)*];

            /// The number of interlocks.
            pub const COUNT: usize = [$($name,)*].len();

            /// The interlock's name in reports.
            pub const fn name(self) -> &'static str {
                match self {
                    $(InterlockId::$id => $name,)*
                }
            }
        }
    };
}

interlocks! {
    /// Mini hopper 1 overflow switch or level limit: belt conveyor off.
    MiniHopper1Limit = "mini_hopper_1_limit",
    /// Mini hopper 2 overflow switch or level limit: vibration conveyor off.
    MiniHopper2Limit = "mini_hopper_2_limit",
    /// Buffer 2 full: vacuum pump 1 kept off or stopped.
    Buffer2Full = "buffer_2_full",
    /// Dosing buffer 3 full: vacuum pump 2 kept off or stopped.
    Buffer3Full = "buffer_3_full",
    /// Vacuum pump 1's content would not fit into buffer 2: stopped.
    VacuumPump1DischargeWouldNotFit = "vacuum_pump_1_discharge_would_not_fit",
    /// Vacuum pump 2's content would not fit into dosing buffer 3: stopped.
    VacuumPump2DischargeWouldNotFit = "vacuum_pump_2_discharge_would_not_fit",
    /// Vacuum pump 1 (direct kind), stopped by buffer 2's full switch, waits for its restart
    /// room before it starts again.
    VacuumPump1WaitsForRoom = "vacuum_pump_1_waits_for_room",
    /// Vacuum pump 2 (direct kind), stopped by dosing buffer 3's full switch, waits for its
    /// restart room before it starts again.
    VacuumPump2WaitsForRoom = "vacuum_pump_2_waits_for_room",
    /// An input of the belt conveyor's interlock is not good: belt off.
    BeltConveyorInputNotGood = "belt_conveyor_input_not_good",
    /// An input of the vibration conveyor's interlock is not good: vibration conveyor off.
    VibrationConveyorInputNotGood = "vibration_conveyor_input_not_good",
    /// An input of vacuum pump 1's interlocks is not good: pump 1 off.
    VacuumPump1InputNotGood = "vacuum_pump_1_input_not_good",
    /// An input of vacuum pump 2's interlocks is not good: pump 2 off.
    VacuumPump2InputNotGood = "vacuum_pump_2_input_not_good",
    /// The belt conveyor's discrepancy alarm was raised: locked out.
    BeltConveyorDiscrepancy = "belt_conveyor_discrepancy",
    /// Vacuum pump 1's discrepancy alarm was raised: locked out.
    VacuumPump1Discrepancy = "vacuum_pump_1_discrepancy",
    /// The vibration conveyor's discrepancy alarm was raised: locked out.
    VibrationConveyorDiscrepancy = "vibration_conveyor_discrepancy",
    /// Vacuum pump 2's discrepancy alarm was raised: locked out.
    VacuumPump2Discrepancy = "vacuum_pump_2_discrepancy",
    /// An actuator downstream runs although commanded off: this one is stopped so as not
    /// to feed it.
    DownstreamActuatorRunsUncommanded = "downstream_actuator_runs_uncommanded",
    /// The device's heartbeat watchdog has tripped: everything off.
    DeviceWatchdogTripped = "device_watchdog_tripped",
}

impl InterlockId {
    const fn index(self) -> usize {
        self as usize
    }
}

/// Trip counters, one per interlock (events, see the module header). Serialized as an
/// object of interlock name to count, in [`InterlockId::ALL`] order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InterlockTrips([u64; InterlockId::COUNT]);

impl InterlockTrips {
    /// The count of one interlock.
    pub fn get(&self, id: InterlockId) -> u64 {
        self.0[id.index()]
    }

    /// Sum over all interlocks.
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }

    /// Add another set of counters (e.g. of another run).
    pub fn merge(&mut self, other: &InterlockTrips) {
        for (n, o) in self.0.iter_mut().zip(other.0) {
            *n += o;
        }
    }
}

impl core::ops::Index<InterlockId> for InterlockTrips {
    type Output = u64;

    fn index(&self, id: InterlockId) -> &u64 {
        &self.0[id.index()]
    }
}

impl Serialize for InterlockTrips {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap as _;
        let mut map = s.serialize_map(Some(InterlockId::COUNT))?;
        for id in InterlockId::ALL {
            map.serialize_entry(id.name(), &self.get(id))?;
        }
        map.end()
    }
}

/// The interlock stage, with its hysteresis latches and trip counters.
#[derive(Debug, Clone)]
pub struct Interlocks {
    config: InterlockConfig,
    plant: PlantConstants,
    cycle_s: f64,
    mini_hopper_1_latched: bool,
    mini_hopper_2_latched: bool,
    /// Per vacuum pump: direct, and its full switch was on since it last had room for a load.
    waits_for_room: [bool; 2],
    active: [bool; InterlockId::COUNT],
    trips: InterlockTrips,
    discrepancies: Discrepancies,
    locked_out: [bool; Actuator::COUNT],
}

/// Result of checking one actuator: the interlock that forces it off, if any.
type Verdict = Option<InterlockId>;

impl Interlocks {
    /// Interlocks for a scan of `cycle_s` plant seconds (the pump look-ahead).
    pub fn new(config: InterlockConfig, plant: PlantConstants, cycle_s: f64) -> Self {
        Interlocks {
            discrepancies: Discrepancies::new(plant.discrepancy_s, cycle_s),
            locked_out: [false; Actuator::COUNT],
            config,
            plant,
            cycle_s: if cycle_s.is_finite() {
                cycle_s.max(0.0)
            } else {
                0.0
            },
            // Latched until a good level below the release level is seen.
            mini_hopper_1_latched: true,
            mini_hopper_2_latched: true,
            waits_for_room: [false; 2],
            active: [false; InterlockId::COUNT],
            trips: InterlockTrips::default(),
        }
    }

    /// Trip counters so far.
    pub fn trips(&self) -> &InterlockTrips {
        &self.trips
    }

    /// The feedback monitor: alarms now and raised so far.
    pub fn discrepancies(&self) -> &Discrepancies {
        &self.discrepancies
    }

    /// Interlocks that forced an actuator off in the last [`Interlocks::apply`].
    pub fn active(&self) -> u32 {
        self.active.iter().map(|&a| u32::from(a)).sum()
    }

    /// Whether `id` forced an actuator off in the last [`Interlocks::apply`].
    pub fn is_active(&self, id: InterlockId) -> bool {
        self.active[id.index()]
    }

    /// Apply the interlocks to the commands `wanted`; `on_times` are the pumps' on-times in
    /// their current cycle (None when off). Returns the commands to write.
    pub fn apply(
        &mut self,
        inputs: &ProcessInputs,
        wanted: &Commands,
        on_times: [Option<f64>; 2],
    ) -> Commands {
        let cfg = self.config;
        if !cfg.enabled {
            return *wanted;
        }
        let feeder = |latched: &mut bool,
                      level: &super::Signal<f64>,
                      overflow: &super::Signal<bool>,
                      limit_id: InterlockId,
                      bad_id: InterlockId|
         -> Verdict {
            if !(level.good && overflow.good && level.value.is_finite()) {
                *latched = true;
                return Some(bad_id);
            }
            *latched = overflow.value
                || level.value >= cfg.mini_hopper_level_limit_pct
                || (*latched && level.value >= cfg.mini_hopper_release_pct);
            latched.then_some(limit_id)
        };
        let belt = feeder(
            &mut self.mini_hopper_1_latched,
            &inputs.mini_hopper_1_level_pct,
            &inputs.mini_hopper_1_overflow,
            InterlockId::MiniHopper1Limit,
            InterlockId::BeltConveyorInputNotGood,
        );
        let vibration = feeder(
            &mut self.mini_hopper_2_latched,
            &inputs.mini_hopper_2_level_pct,
            &inputs.mini_hopper_2_overflow,
            InterlockId::MiniHopper2Limit,
            InterlockId::VibrationConveyorInputNotGood,
        );

        let margin = cfg.room_margin_l;
        let ahead = self.cycle_s;
        let pump = |pump: &PumpConstants,
                    on_s: Option<f64>,
                    full: &super::Signal<bool>,
                    room_l: Option<f64>,
                    full_id: InterlockId,
                    fit_id: InterlockId,
                    bad_id: InterlockId|
         -> Verdict {
            let Some(room_l) = room_l else {
                return Some(bad_id);
            };
            if !full.good {
                return Some(bad_id);
            }
            if full.value {
                return Some(full_id);
            }
            (pump.still_to_come_l(on_s.unwrap_or(0.0), ahead) > room_l - margin).then_some(fit_id)
        };
        let plant = &self.plant;
        // Buffer 2: the room above the full switch (see the module header).
        let buffer_2_room = Some(plant.room_above_full_switch_l());
        // Dosing buffer 3: from the weight.
        let w = inputs.buffer_3_weight_kg;
        let buffer_3_room = (w.good && w.value.is_finite())
            .then(|| plant.buffer_volume_l - w.value.max(0.0) / plant.bulk_density_kg_per_l);
        // Direct pumps after their full switch (see the module header): the litres in the
        // destination, where known, and whether the restart room is free below the full
        // switch; the empty switch on says the band between the switches is.
        let full_l = plant.buffer_volume_l - plant.room_above_full_switch_l();
        let has_room = |pump: &PumpConstants, held_l: Option<f64>, empty: &super::Signal<bool>| {
            held_l.is_some_and(|l| l + plant.direct_restart_room_l(pump) <= full_l)
                || empty.get() == Some(true)
        };
        let buffer_2_has_room = has_room(
            &plant.vacuum_pump_1,
            plant.buffer_2_l(inputs),
            &inputs.buffer_2_empty,
        );
        let buffer_3_has_room = has_room(
            &plant.vacuum_pump_2,
            buffer_3_room.map(|room| plant.buffer_volume_l - room),
            &inputs.buffer_3_empty,
        );
        let waits = &mut self.waits_for_room;
        let mut wait = |k: usize,
                        pump: &PumpConstants,
                        full: &super::Signal<bool>,
                        has_room: bool,
                        on_s: Option<f64>,
                        id: InterlockId|
         -> Verdict {
            if pump.kind != super::PumpKind::Direct {
                return None;
            }
            waits[k] = full.get() == Some(true) || (waits[k] && !has_room);
            (waits[k] && on_s.is_none()).then_some(id)
        };
        let wait_1 = wait(
            0,
            &plant.vacuum_pump_1,
            &inputs.buffer_2_full,
            buffer_2_has_room,
            on_times[0],
            InterlockId::VacuumPump1WaitsForRoom,
        );
        let wait_2 = wait(
            1,
            &plant.vacuum_pump_2,
            &inputs.buffer_3_full,
            buffer_3_has_room,
            on_times[1],
            InterlockId::VacuumPump2WaitsForRoom,
        );
        let pump_1 = pump(
            &plant.vacuum_pump_1,
            on_times[0],
            &inputs.buffer_2_full,
            buffer_2_room,
            InterlockId::Buffer2Full,
            InterlockId::VacuumPump1DischargeWouldNotFit,
            InterlockId::VacuumPump1InputNotGood,
        )
        .or(wait_1);
        let pump_2 = pump(
            &plant.vacuum_pump_2,
            on_times[1],
            &inputs.buffer_3_full,
            buffer_3_room,
            InterlockId::Buffer3Full,
            InterlockId::VacuumPump2DischargeWouldNotFit,
            InterlockId::VacuumPump2InputNotGood,
        )
        .or(wait_2);

        // The device holds everything off while its watchdog is tripped.
        let watchdog = (inputs.watchdog_tripped.get() == Some(true))
            .then_some(InterlockId::DeviceWatchdogTripped);
        // Actuators that do not obey (see the module header).
        self.discrepancies.observe(inputs);
        let discrepancies = &self.discrepancies;
        let locked_out = &mut self.locked_out;
        let mut disobeys = |a: Actuator, id: InterlockId| -> Verdict {
            locked_out[a.index()] |= discrepancies.alarm(a).is_some();
            if locked_out[a.index()] {
                Some(id)
            } else {
                discrepancies
                    .runaway_downstream_of(a)
                    .then_some(InterlockId::DownstreamActuatorRunsUncommanded)
            }
        };
        let (belt, vibration, pump_1, pump_2) = (
            watchdog
                .or(disobeys(
                    Actuator::BeltConveyor,
                    InterlockId::BeltConveyorDiscrepancy,
                ))
                .or(belt),
            watchdog
                .or(disobeys(
                    Actuator::VibrationConveyor,
                    InterlockId::VibrationConveyorDiscrepancy,
                ))
                .or(vibration),
            watchdog
                .or(disobeys(
                    Actuator::VacuumPump1,
                    InterlockId::VacuumPump1Discrepancy,
                ))
                .or(pump_1),
            watchdog
                .or(disobeys(
                    Actuator::VacuumPump2,
                    InterlockId::VacuumPump2Discrepancy,
                ))
                .or(pump_2),
        );
        let mut applied = *wanted;
        let mut now_active = [false; InterlockId::COUNT];
        let mut take = |wants: bool, verdict: Verdict| -> bool {
            match (wants, verdict) {
                (true, Some(id)) => {
                    now_active[id.index()] = true;
                    false
                }
                (w, _) => w,
            }
        };
        if !take(wanted.belt_conveyor_rpm > 0.0, belt) {
            applied.belt_conveyor_rpm = 0.0;
        }
        applied.vibration_conveyor_on = take(wanted.vibration_conveyor_on, vibration);
        applied.vacuum_pump_1_on = take(wanted.vacuum_pump_1_on, pump_1);
        applied.vacuum_pump_2_on = take(wanted.vacuum_pump_2_on, pump_2);

        for ((trips, &now), &before) in self.trips.0.iter_mut().zip(&now_active).zip(&self.active) {
            *trips += u64::from(now && !before);
        }
        self.active = now_active;
        self.discrepancies.written(&applied);
        applied
    }
}
