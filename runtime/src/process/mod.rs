//! The process image of the control program: every signal it reads or writes, described once
//! (the `process_image!` invocation below), and everything that follows from the description.
//!
//! Each signal states its field (where the control program sees it), its io_map name, its
//! kind ([`kind`]: bit, number, wrapping counter, a bit of a status word, an actuator's
//! running feedback that reads "no feedback" when unmapped, a number that reads "unavailable"
//! when unmapped), its class
//! ([`Class`]) and its doc. Generated from that one list:
//!
//! - [`SIGNALS`]: the table of every signal ([`SignalSpec`]), for tools and tests;
//! - [`required_signals`]: what [`IoMap::load`] must find for a clock;
//! - [`ProcessInputs`] (with the counter group [`MeterCounters`]): the typed inputs of one
//!   scan; [`ProcessInputs::all_good`] and [`ProcessInputs::distrust`];
//! - [`Binding`]: the signals resolved once in a map (each checked for its kind and
//!   direction), decoding of the image into [`ProcessInputs`] ([`Binding::decode`]) and the
//!   typed output handles ([`Outputs`]).
//!
//! Adding a signal is one line in the description (with its doc); a field of the control
//! program then exists, is decoded, distrusted on comm loss and counted in `all_good`.
//!
//! Classes:
//! - **required**: the control program cannot run without it; a map without it is refused.
//! - **optional**: used when mapped. Unmapped, it reads as the value after `else` (which an
//!   optional signal must have: the description does not compile without it), good: what
//!   the program assumes without the signal. Its doc says what it adds when mapped and ends
//!   with "Unmapped: " and what the program does without it ([`SignalSpec::without`]). A signal with no such value takes a kind whose
//!   value can say "unavailable".
//! - **reported**: only reported (evaluation), never a reason to distrust a scan: its quality
//!   is left out of [`ProcessInputs::all_good`] and of its group's flag. Unmapped, it reads as
//!   the value after `else`, or as not good.
//! - **lockstep**: required by the clocks that step the device (lockstep, virtual); a realtime
//!   scan never writes it.
//!
//! Counters ([`kind::Counter`]) must be integer types in the map; those with a `max_rate`
//! are checked for plausibility every scan before decoding ([`CounterCheck`]: an implausible
//! reading is marked Bad, with a word-order hint).
//!
//! Fallback: a mapped optional signal that is not good for a whole episode is demoted and
//! read as unmapped for the rest of the run ([`Fallback`]), so that one stuck Bad does not
//! keep every scan not good; a required signal never is.
//!
//! Quality: an input's `good` is true only when its tag is Good (and, for a number, finite);
//! a counter group is good when every member that the control program uses is. On comm loss
//! the scan distrusts every input, whatever it read ([`ProcessInputs::distrust`]).
//!
//! Guarantees: decoding and output encoding allocate nothing and never panic; binding (once,
//! at construction) allocates only its error messages.

#[macro_use]
mod macros;
mod bind;
mod fallback;
pub mod kind;
pub mod metering;
mod plausible;
mod signal;

use serde::{Deserialize, Serialize};

use crate::image::Image;
use crate::io_map::{Access, IoMap, Kind, Required};
pub use bind::BindError;
use bind::{Input, find, input, need, read};
pub use fallback::{Demoted, Fallback};
pub use metering::{AirMetering, EnergyMetering, Metering, PumpShares};
pub use plausible::{CounterCheck, CounterFault, CounterImplausible};
pub use signal::{BitOutput, Class, Counter, NumberOutput, Signal, SignalKind, SignalSpec};

// The description. Each signal: `field: kind [= "io_map name"], class [else value];` — the
// io_map name when it is not the field's, the value an unmapped signal reads (good) after
// `else`; the doc comment above it is the field's doc and the signal's doc in `SIGNALS`.
process_image! {
    inputs {
        /// Buffer 1 (container) below its empty switch.
        buffer_1_empty: Bit, Required;
        /// Buffer 1 at or above its full switch.
        buffer_1_full: Bit, Required;
        /// Buffer 2 below its empty switch.
        buffer_2_empty: Bit, Required;
        /// Buffer 2 at or above its full switch.
        buffer_2_full: Bit, Required;
        /// Dosing buffer 3 below its empty switch.
        buffer_3_empty: Bit, Required;
        /// Dosing buffer 3 at or above its full switch.
        buffer_3_full: Bit, Required;
        /// Mini hopper 1 overflow switch.
        mini_hopper_1_overflow: Bit, Required;
        /// Mini hopper 2 overflow switch.
        mini_hopper_2_overflow: Bit, Required;
        /// Mini hopper 1 level (%).
        mini_hopper_1_level_pct: Number = "mini_hopper_1_level", Required;
        /// Mini hopper 2 level (%).
        mini_hopper_2_level_pct: Number = "mini_hopper_2_level", Required;
        /// Buffer 1 level (%), offered to the controllers (none of the built-in ones reads
        /// it). Unmapped: unavailable; the buffer's switches tell enough.
        buffer_1_level_pct: MaybeNumber = "buffer_1_level", Optional else None;
        /// Buffer 2 level (%). Mapped, it adds the learner's `module-flow` reward term of
        /// buffer 2 and lets a direct vacuum pump 1 start again as soon as its restart room is free.
        /// Unmapped: unavailable; a direct vacuum pump 1 starts again at buffer 2's empty
        /// switch.
        buffer_2_level_pct: MaybeNumber = "buffer_2_level", Optional else None;
        /// Dosing buffer 3 weight (kg).
        buffer_3_weight_kg: Number = "buffer_3_weight", Required;
        /// The device's heartbeat watchdog has tripped (its actuators are forced off).
        /// Mapped, the control program mirrors a trip (every actuator commanded off) and the
        /// run's events tell it. Unmapped: taken as never tripped; the device's own watchdog
        /// still acts, unseen.
        watchdog_tripped: Bit, Optional else false;
        /// The device's own plant clock (s), compared with the scan's confirmed plant time.
        device_plant_time_s: Number = "plant_time", Reported;
        /// Belt conveyor running (feedback). Mapped, it adds the actuator's discrepancy
        /// monitor. Unmapped: no feedback, not monitored.
        belt_conveyor_running: Feedback, Optional else None;
        /// Vacuum pump 1 running (feedback). Mapped, it adds the actuator's discrepancy
        /// monitor. Unmapped: no feedback, not monitored.
        vacuum_pump_1_running: Feedback, Optional else None;
        /// Vibration conveyor running (feedback). Mapped, it adds the actuator's discrepancy
        /// monitor. Unmapped: no feedback, not monitored.
        vibration_conveyor_running: Feedback, Optional else None;
        /// Vacuum pump 2 running (feedback). Mapped, it adds the actuator's discrepancy
        /// monitor. Unmapped: no feedback, not monitored.
        vacuum_pump_2_running: Feedback, Optional else None;
        /// Rotary feeder speed (rpm). Mapped, it tells whether there is demand, and how the
        /// feeder's rate changes while the dosing scale cannot measure it
        /// ([`crate::control::volumes`]). Unmapped: NaN (unknown), the rate then held as last
        /// measured.
        rotary_feeder_speed_rpm: Number = "rotary_feeder_speed", Optional else f64::NAN;
        /// Volume delivered by the rotary feeder, as the device counts it. Evaluation only:
        /// a simulator's truth, no plant meters it; the runtime measures its own
        /// ([`crate::control::volumes`]).
        volume_delivered: Counter, Reported;
        /// Volume spilled, all elements, as the device counts it. Evaluation only.
        volume_spilled: Counter, Reported;
        /// Demand shortfall, as the device counts it. Evaluation only.
        volume_shortfall: Counter, Reported;
        /// Volume supplied into buffer 1, as the device counts it. Evaluation only.
        volume_supplied: Counter, Reported;
    }
    groups {
        /// The device's energy counters (J, raw, wrapping), as read in one scan; good when
        /// every counter the control program uses is. The counters are optional one by one,
        /// but a map must give a complete set ([`crate::metering::Metering::of`]): every
        /// per-drive counter or every per-module one; the three air counters or none.
        meters: MeterCounters {
            /// Belt conveyor electrical energy (metering per drive). Unmapped: metered per
            /// module.
            energy_belt_conveyor: Meter, Optional else None;
            /// Vibration conveyor electrical energy (metering per drive).
            energy_vibration_conveyor: Meter, Optional else None;
            /// Vacuum pump 1 electrical energy (metering per drive): its cycles' energy.
            energy_vacuum_pump_1: Meter, Optional else None;
            /// Vacuum pump 2 electrical energy (metering per drive): its cycles' energy.
            energy_vacuum_pump_2: Meter, Optional else None;
            /// Rotary feeder electrical energy (metering per drive).
            energy_rotary_feeder: Meter, Optional else None;
            /// Module 1 electrical energy: the belt conveyor (metering per module; unused when
            /// every per-drive counter is mapped).
            energy_module_1: Meter, Optional else None;
            /// Module 2 electrical energy: vacuum pump 1 and the vibration conveyor (metering
            /// per module: pump 1's share estimated).
            energy_module_2: Meter, Optional else None;
            /// Module 3 electrical energy: vacuum pump 2 and the rotary feeder (metering per
            /// module: pump 2's share estimated).
            energy_module_3: Meter, Optional else None;
            /// Vibration conveyor instrument air (electrical equivalent). Unmapped (with the
            /// other two): air not counted.
            air_energy_vibration_conveyor: Meter, Optional else None;
            /// Vacuum pump 1 instrument air (electrical equivalent).
            air_energy_vacuum_pump_1: Meter, Optional else None;
            /// Vacuum pump 2 instrument air (electrical equivalent).
            air_energy_vacuum_pump_2: Meter, Optional else None;
            /// Total counted energy (electrical, plus air when the device counts it), rotary
            /// feeder included: evaluation only. Unmapped: the meters' own sum is reported.
            energy_total: Meter, Reported else None;
            /// The device counts instrument air in its total (status word, bit 2).
            /// Unmapped: air is counted exactly when the map meters it ([`Binding::decode`]).
            air_counted: StatusBit<2> = "status", Optional else false;
        } + derived {
            /// Each pump's estimated share of its module's meter so far (metering per
            /// module; written by [`crate::metering::ModuleSplit`], zero otherwise).
            pump_shares: PumpShares;
        }
    }
    outputs {
        /// Vacuum pump 1 on.
        vacuum_pump_1_on: Bit, Required;
        /// Vibration conveyor on.
        vibration_conveyor_on: Bit, Required;
        /// Vacuum pump 2 on.
        vacuum_pump_2_on: Bit, Required;
        /// Belt conveyor speed setpoint (rpm); 0 = off.
        belt_conveyor_speed_setpoint: Number, Required;
        /// The scan counter the device's watchdog watches: written every scan.
        heartbeat: Number, Required;
        /// Integration steps the device makes before it answers (lockstep and virtual
        /// clocks): written on demand before each scan's read, never with the cyclic outputs
        /// (a realtime device refuses a write that includes it).
        step: Number, Lockstep;
    }
}

/// The process image resolved in one map: the inputs' ids (with their scales) and the typed
/// output handles. Built once ([`Binding::bind`]); decoding through it allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Binding {
    inputs: InputIds,
    outputs: Outputs,
    metering: Metering,
}

impl Binding {
    /// Bind the description to `map` for a clock that steps the device or not: every
    /// signal its class requires must be there, every mapped one must have the kind and
    /// direction described, and the meters must be a complete set ([`Metering::of`]).
    pub fn bind(map: &IoMap, stepping: bool) -> Result<Binding, BindError> {
        Binding::bind_signals(map, stepping, Metering::of(map)?)
    }

    /// The map's metering.
    pub fn metering(&self) -> Metering {
        self.metering
    }

    /// What decoding derives from the map rather than from one signal: instrument air is
    /// counted when the device says so (its `status` word), and, from a device that says
    /// nothing (a real plant has no such status bit), exactly when the map meters air — the
    /// engineer maps the air meters the plant has.
    fn complete(&self, mut inputs: ProcessInputs) -> ProcessInputs {
        if self.inputs.air_counted.is_none() {
            inputs.meters.value.air_counted = self.metering.air == AirMetering::Metered;
        }
        inputs
    }

    /// The typed output handles.
    pub fn outputs(&self) -> &Outputs {
        &self.outputs
    }
}

/// How many signals a map must have, for a clock that steps the device or not.
const fn required_count(stepping: bool) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < SIGNALS.len() {
        n += SIGNALS[i].class.is_required(stepping) as usize;
        i += 1;
    }
    n
}

/// The signals a map must have, in description order (`N` from [`required_count`]).
const fn required_list<const N: usize>(stepping: bool) -> [Required<'static>; N] {
    let mut out = [Required {
        name: "",
        kind: Kind::Bit,
        access: Access::Read,
        class: "",
    }; N];
    let (mut i, mut k) = (0, 0);
    while i < SIGNALS.len() {
        if SIGNALS[i].class.is_required(stepping) {
            out[k] = SIGNALS[i].required();
            k += 1;
        }
        i += 1;
    }
    out
}

const REQUIRED_REALTIME: [Required<'static>; required_count(false)] = required_list(false);
const REQUIRED_STEPPING: [Required<'static>; required_count(true)] = required_list(true);

/// The signals a map must have for the control program (pass to [`IoMap::load`]): the
/// required ones, and the lockstep ones when the clock steps the device (lockstep, virtual;
/// see [`crate::scan::Clock::steps`]).
pub const fn required_signals(stepping: bool) -> &'static [Required<'static>] {
    if stepping {
        &REQUIRED_STEPPING
    } else {
        &REQUIRED_REALTIME
    }
}
