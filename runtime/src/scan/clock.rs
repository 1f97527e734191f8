//! Clocks that match: which clock a device runs ([`device_clock`], read once at start),
//! whether a requested [`Clock`] fits it ([`check_clock`]), and, in a run that steps the
//! device, how far the device's own plant clock is from the steps it confirmed
//! ([`PlantClockCheck`]).
//!
//! A lockstep scan against a device with its own clock has every step write refused and
//! never advances anything; a realtime scan against a device that waits for steps never
//! sees the plant move. Both are refused at start. A device whose map has no `status`
//! signal (a real plant) runs its own clock.
//!
//! Plant time in a stepping run counts only the steps the device confirmed (a refused or
//! lost step write did not advance the plant). The device's `plant_time` register, when
//! mapped, is compared with it after every scan: once the two differ by more than one scan
//! cycle the scan queues a [`crate::events::Event::PlantClockDiverged`] event, and past
//! [`PlantClockCheck::bound_s`] (the larger of 1 s and 1 % of plant time) the run ends
//! with [`PlantClockFault`]. The comparison allocates nothing and never panics.

use super::Clock;
use crate::image::Image;
use crate::io_map::{DeviceId, IoMap, SignalId};
use crate::process::{BindError, Binding, Signal};
use crate::report::PlantClockFault;
use crate::transport::{Transport, TransportError};

/// The clock a device runs, as its status word says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DeviceClock {
    /// It advances only through the `step` register (lockstep).
    Steps,
    /// It runs its own clock (realtime), or the map has no `status` signal (a real device).
    Own,
    /// The status word could not be read.
    Unknown {
        /// The first failed read request's error, if one failed.
        error: Option<TransportError>,
        /// The map has a `step` signal (what a choice of clock can fall back on).
        map_has_step: bool,
    },
}

impl DeviceClock {
    /// Whether to step the device when the clock is chosen automatically: as its status
    /// word says; when that could not be read, when the map has a `step` signal.
    pub const fn auto_steps(self) -> bool {
        match self {
            DeviceClock::Steps => true,
            DeviceClock::Own => false,
            DeviceClock::Unknown { map_has_step, .. } => map_has_step,
        }
    }
}

/// The bit of the `status` signal that says the device runs a lockstep clock (its plant
/// advances only through `step`); the simulator's device manual lists the status bits.
pub const STATUS_LOCKSTEP_BIT: u32 = 1;

/// The io_map name of the device's status word.
const STATUS: &str = "status";

/// The device whose clock [`device_clock`] asks: the one of the map's `status` signal,
/// else of its `step` signal, else the first.
pub fn clock_device(map: &IoMap) -> DeviceId {
    let step = || {
        Binding::bind(map, false)
            .ok()
            .and_then(|b| b.outputs().step.map(|s| s.id()))
    };
    map.signal(STATUS)
        .or_else(step)
        .map_or(DeviceId::FIRST, |id| map[id].device)
}

/// Read the inputs of the device of the map's `status` signal once (through `transport`,
/// that device's: [`clock_device`]) and say which clock the device runs, from bit
/// [`STATUS_LOCKSTEP_BIT`] of its `status` signal; nothing is written.
pub fn device_clock<T: Transport + ?Sized>(
    map: &IoMap,
    transport: &mut T,
    now_ns: u64,
) -> Result<DeviceClock, ClockError> {
    let binding = Binding::bind(map, false)?;
    let step: Vec<SignalId> = binding.outputs().step.iter().map(|s| s.id()).collect();
    let mut image = Image::new(map, &step).map_err(|source| ClockError::Plan {
        file: map.file().to_owned(),
        source,
    })?;
    let Some(status) = map.signal(STATUS) else {
        return Ok(DeviceClock::Own);
    };
    let read = image.read_device(map[status].device, transport, now_ns);
    Ok(match image.tag(status) {
        Some(tag) if tag.quality.is_good() => {
            if tag.raw & (1 << STATUS_LOCKSTEP_BIT) != 0 {
                DeviceClock::Steps
            } else {
                DeviceClock::Own
            }
        }
        _ => DeviceClock::Unknown {
            error: read.first_error,
            map_has_step: !step.is_empty(),
        },
    })
}

/// Why the device's clock could not be asked for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClockError {
    /// The map lacks a signal the control program needs, or has it with another kind.
    #[error(transparent)]
    Signals(#[from] BindError),
    /// The request plan could not be built.
    #[error("{file}: {source}")]
    Plan {
        /// The map's file.
        file: String,
        /// The plan's error.
        source: crate::plan::PlanError,
    },
}

/// A requested clock that does not fit the device's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ClockMismatch {
    /// A stepping clock against a device with its own clock: every step would be refused.
    #[error(
        "the device runs its own clock (its status word's lockstep bit is clear): it would refuse every step"
    )]
    DeviceRunsOwnClock,
    /// The realtime clock against a device that waits for steps: its plant would never move.
    #[error(
        "the device waits for steps (its status word's lockstep bit is set): a realtime scan would never advance it"
    )]
    DeviceSteps,
}

impl ClockMismatch {
    /// The name of the clock that fits the device ([`Clock::name`]).
    pub const fn wanted(self) -> &'static str {
        match self {
            ClockMismatch::DeviceRunsOwnClock => "realtime",
            ClockMismatch::DeviceSteps => "lockstep",
        }
    }
}

/// Whether `clock` fits `device`. An unknown device clock fits any clock (the run's own
/// events then say why the device does not answer).
pub fn check_clock(clock: Clock, device: DeviceClock) -> Result<(), ClockMismatch> {
    match (clock.steps(), device) {
        (true, DeviceClock::Own) => Err(ClockMismatch::DeviceRunsOwnClock),
        (false, DeviceClock::Steps) => Err(ClockMismatch::DeviceSteps),
        _ => Ok(()),
    }
}

/// What one comparison found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClockVerdict {
    /// Within one scan cycle, or no reading.
    Agrees,
    /// Diverged by more than one scan cycle for the first time since it last agreed.
    Diverged(PlantClockFault),
    /// Diverged, as at the scan before.
    StillDiverged,
    /// Past the bound: the run must end.
    Fault(PlantClockFault),
}

/// Compares the device's plant clock with the confirmed plant time, scan by scan, from the
/// first good reading on (the device's clock need not start at 0). A clock that has never
/// moved since that reading is not compared: it is a register with no plant behind it
/// (e.g. an in-memory bank), not a clock; once it has moved, every scan is. After a comm
/// loss ([`PlantClockCheck::restart`]) or a reading that goes back (a restarted device, or
/// its 32-bit millisecond register wrapping after 49.7 days) the next good reading is a
/// new origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantClockCheck {
    /// (device, confirmed) at the first good reading.
    origin: Option<(f64, f64)>,
    /// The last good reading.
    last_s: f64,
    moved: bool,
    tolerance_s: f64,
    diverged: bool,
    max_abs_s: f64,
}

impl PlantClockCheck {
    /// A check for scans of `plant_cycle_s`; the device's register has a 1 ms resolution.
    pub fn new(plant_cycle_s: f64) -> Self {
        PlantClockCheck {
            origin: None,
            last_s: 0.0,
            moved: false,
            tolerance_s: plant_cycle_s + 0.001,
            diverged: false,
            max_abs_s: 0.0,
        }
    }

    /// The bound past which a divergence ends the run: 1 s or 1 % of plant time,
    /// whichever is larger.
    pub fn bound_s(confirmed_s: f64) -> f64 {
        (0.01 * confirmed_s.abs()).max(1.0)
    }

    /// Start afresh at the next good reading (the device may have restarted).
    pub fn restart(&mut self) {
        self.origin = None;
        self.moved = false;
        self.diverged = false;
    }

    /// The largest divergence seen (s).
    pub fn max_divergence_s(&self) -> f64 {
        self.max_abs_s
    }

    /// Compare the device's reading (if good) with the confirmed plant time at scan `scan`.
    pub fn observe(&mut self, scan: u64, confirmed_s: f64, device: Signal<f64>) -> ClockVerdict {
        if !device.good {
            return ClockVerdict::Agrees;
        }
        if self.origin.is_some() && device.value < self.last_s {
            self.restart();
        }
        self.last_s = device.value;
        let (device0, confirmed0) = *self.origin.get_or_insert((device.value, confirmed_s));
        self.moved |= device.value != device0;
        if !self.moved {
            return ClockVerdict::Agrees;
        }
        let device_s = device.value - device0;
        let confirmed_s = confirmed_s - confirmed0;
        let divergence_s = device_s - confirmed_s;
        self.max_abs_s = self.max_abs_s.max(divergence_s.abs());
        let bound_s = Self::bound_s(confirmed_s);
        let fault = PlantClockFault {
            scan,
            confirmed_s,
            device_s,
            divergence_s,
            bound_s,
        };
        if divergence_s.abs() > bound_s {
            self.diverged = true;
            ClockVerdict::Fault(fault)
        } else if divergence_s.abs() > self.tolerance_s {
            if core::mem::replace(&mut self.diverged, true) {
                ClockVerdict::StillDiverged
            } else {
                ClockVerdict::Diverged(fault)
            }
        } else {
            self.diverged = false;
            ClockVerdict::Agrees
        }
    }
}
