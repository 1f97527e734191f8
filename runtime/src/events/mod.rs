//! The run's events and live status, handed from the scan to a thread outside it.
//!
//! The scan must not log, print or allocate, yet every change of state of a run should be
//! told when it happens: the link lost (with the failed request and its cause), each
//! connection attempt, the link restored — each of these per device, naming it — an
//! actuator not commanded because the device of its output is lost (and commanded again), requests the device refuses, the device's
//! watchdog tripped or cleared, the first trip of each interlock, the device's plant clock
//! diverging from the steps it confirmed, each discrepancy alarm (an actuator whose feedback
//! disagrees with its command), the first implausible reading of each counter (with the
//! word-order hint), each optional signal demoted for never being good (read as unmapped
//! from then on), the final safe-state write. So the scan's [`Monitor`]
//! compares each scan with the one before and, on a change,
//! pushes a small `Copy` [`Event`] into a bounded queue made up front ([`channel`]: a std
//! `sync_channel`, whose buffer is allocated when it is created; [`EventSender::send`] is a
//! `try_send` that never blocks and never allocates). When the queue is full the event is
//! dropped and counted ([`Monitor::dropped`], [`crate::scan::RunReport::events_dropped`]).
//! The monitor also keeps a [`LiveStatus`] of atomics (scans, link, interlocks active,
//! energy so far) for a status line.
//!
//! Another thread ([`EventReceiver`], e.g. the CLI's event log) turns the events into text
//! with [`Describer`], which names the request of a failure (function, table, address range,
//! signals) from the map and the plan. Only that side formats and allocates; this module
//! never prints and reads no clock. Nothing here panics.
//!
//! [`RunProblem`]: what makes a finished run a failure (no good scan, a request failed on
//! every scan, the safe state not confirmed), from its report.

mod describe;
mod monitor;
mod verdict;

use core::sync::atomic::{AtomicU8, AtomicU32, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::time::Duration;

use crate::control::{Actuator, Disagreement, InterlockId};
use crate::io_map::{DeviceId, MAX_DEVICES};
use crate::process::{CounterImplausible, Demoted};
use crate::report::{PlantClockFault, SafeState};
use crate::transport::{ConnectFailure, TransportError};

pub use describe::{Describer, Severity};
pub use monitor::{DeviceLink, Monitor, Observation};
pub use verdict::RunProblem;

/// Which exchange of a scan a failed request belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// The lockstep step write (the plan's on-demand request).
    Step,
    /// A read request, by its index in the plan's reads.
    Read,
    /// A cyclic write request, by its index in the plan's writes.
    Write,
}

/// A failed request: where in the plan, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RequestFailure {
    /// The exchange.
    pub phase: Phase,
    /// The request's index within its phase's requests of the plan.
    pub index: u16,
    /// The transport's error.
    pub error: TransportError,
}

/// One change of state of a run. `scan` is the scan's index (0-based), `plant_time_s` its
/// plant time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The first scan with the device answering.
    Connected {
        /// Scan index.
        scan: u64,
        /// The device (of the map).
        device: DeviceId,
    },
    /// A scan lost communication after one that had it (or the first scan never had it).
    LinkLost {
        /// Scan index.
        scan: u64,
        /// The device (of the map).
        device: DeviceId,
        /// Plant time (s).
        plant_time_s: f64,
        /// The scan's first failed request.
        request: Option<RequestFailure>,
        /// Why the last connection attempt failed, if one failed.
        connect: Option<ConnectFailure>,
    },
    /// A connection attempt while the link was down.
    ConnectAttempt {
        /// Scan index.
        scan: u64,
        /// The device (of the map).
        device: DeviceId,
        /// None: connected; otherwise why it failed.
        failure: Option<ConnectFailure>,
        /// Failed connection attempts so far.
        failures: u64,
    },
    /// The first scan with communication after a loss.
    LinkRestored {
        /// Scan index.
        scan: u64,
        /// The device (of the map).
        device: DeviceId,
        /// Plant time (s).
        plant_time_s: f64,
        /// Scans lost in between.
        lost_scans: u64,
    },
    /// The device answers but a request failed (e.g. an exception) after a scan without
    /// failed requests.
    RequestsFailing {
        /// Scan index.
        scan: u64,
        /// The scan's first failed request.
        request: RequestFailure,
    },
    /// Every request succeeded again.
    RequestsOk {
        /// Scan index.
        scan: u64,
        /// Scans with a failed request in between.
        failing_scans: u64,
    },
    /// The device reports its heartbeat watchdog tripped.
    WatchdogTripped {
        /// Scan index.
        scan: u64,
    },
    /// The device's heartbeat watchdog cleared.
    WatchdogCleared {
        /// Scan index.
        scan: u64,
    },
    /// The first trip of an interlock in this run.
    InterlockFirstTrip {
        /// Scan index.
        scan: u64,
        /// Plant time (s).
        plant_time_s: f64,
        /// The interlock.
        interlock: InterlockId,
    },
    /// In a run that steps the device, the device's plant clock diverged from the steps
    /// it confirmed by more than one scan cycle ([`crate::scan::PlantClockCheck`]); `fatal`
    /// when past the bound, which ends the run.
    PlantClockDiverged {
        /// The two clocks at the scan.
        fault: PlantClockFault,
        /// Past the bound: the run ends.
        fatal: bool,
    },
    /// An actuator's discrepancy alarm was raised: its running feedback disagreed with its
    /// command for the discrepancy time (it is locked out, see [`crate::control::interlock`]).
    DiscrepancyAlarm {
        /// Scan index.
        scan: u64,
        /// Plant time (s).
        plant_time_s: f64,
        /// The actuator.
        actuator: Actuator,
        /// How it disagrees.
        disagreement: Disagreement,
    },
    /// A counter's first implausible reading of the run
    /// ([`crate::process::CounterCheck`]): refused, its periods not good.
    CounterImplausible {
        /// Scan index.
        scan: u64,
        /// The refused reading.
        fault: CounterImplausible,
    },
    /// A mapped optional signal was not good for a whole episode: from this scan on it is
    /// read as unmapped, for the rest of the run ([`crate::process::Fallback`]).
    SignalDemoted {
        /// The signal and what the program does without it.
        demoted: Demoted,
    },
    /// An actuator's command output sits on a device whose link was just lost (or whose
    /// write failed) while the scan still runs: the actuator is not commanded until that
    /// device answers again; what it does meanwhile is up to the device's own watchdog.
    ActuatorUncommanded {
        /// Scan index.
        scan: u64,
        /// The actuator.
        actuator: Actuator,
        /// The device of its command output.
        device: DeviceId,
    },
    /// The actuator's command reaches its device again.
    ActuatorCommanded {
        /// Scan index.
        scan: u64,
        /// The actuator.
        actuator: Actuator,
        /// Scans it was not commanded.
        uncommanded_scans: u64,
    },
    /// The safe state written when the loop ended.
    SafeState {
        /// Confirmed or not, and why.
        state: SafeState,
        /// The failed write request, if one failed.
        request: Option<RequestFailure>,
    },
}

/// The scan's end of the event queue.
#[derive(Debug)]
pub struct EventSender {
    tx: SyncSender<Event>,
    dropped: u64,
}

impl EventSender {
    /// Queue `event` without blocking or allocating; a full (or closed) queue drops it and
    /// counts it.
    pub fn send(&mut self, event: Event) {
        match self.tx.try_send(event) {
            Ok(()) => {}
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => self.dropped += 1,
        }
    }

    /// Events dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// The other end: read by a thread outside the scan.
#[derive(Debug)]
pub struct EventReceiver {
    rx: Receiver<Event>,
}

/// What [`EventReceiver::next`] got.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Received {
    /// An event.
    Event(Event),
    /// Nothing within the timeout.
    Timeout,
    /// The sender is gone and the queue is empty: the run is over.
    Closed,
}

impl EventReceiver {
    /// The next event, waiting at most `timeout`.
    pub fn next(&self, timeout: Duration) -> Received {
        match self.rx.recv_timeout(timeout) {
            Ok(e) => Received::Event(e),
            Err(RecvTimeoutError::Timeout) => Received::Timeout,
            Err(RecvTimeoutError::Disconnected) => Received::Closed,
        }
    }
}

/// A bounded event queue of `capacity` events, allocated now.
pub fn channel(capacity: usize) -> (EventSender, EventReceiver) {
    let (tx, rx) = mpsc::sync_channel(capacity);
    (EventSender { tx, dropped: 0 }, EventReceiver { rx })
}

/// The link as the last scan saw it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkState {
    /// No scan yet.
    Unknown,
    /// The last scan had communication.
    Up,
    /// The last scan lost communication.
    Lost,
}

impl LinkState {
    /// The state's name for a status line.
    pub const fn name(self) -> &'static str {
        match self {
            LinkState::Unknown => "connecting",
            LinkState::Up => "up",
            LinkState::Lost => "LOST",
        }
    }

    /// The state as stored in an atomic cell ([`LiveStatus`], [`crate::snapshot`]).
    pub(crate) const fn code(self) -> u8 {
        match self {
            LinkState::Unknown => 0,
            LinkState::Up => 1,
            LinkState::Lost => 2,
        }
    }

    /// The state of a [`LinkState::code`].
    pub(crate) const fn from_code(code: u8) -> Self {
        match code {
            1 => LinkState::Up,
            2 => LinkState::Lost,
            _ => LinkState::Unknown,
        }
    }
}

/// The run's state for a status line, updated by the scan's [`Monitor`] every scan with
/// relaxed atomic stores (no lock, no allocation) and read by any thread.
#[derive(Debug, Default)]
pub struct LiveStatus {
    scans: AtomicU64,
    plant_time_bits: AtomicU64,
    energy_kj_bits: AtomicU64,
    links: [AtomicU8; MAX_DEVICES],
    devices: AtomicU8,
    interlocks_active: AtomicU32,
    failed_scans: AtomicU64,
    dropped: AtomicU64,
}

/// One reading of a [`LiveStatus`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    /// Scans done.
    pub scans: u64,
    /// Plant time of the last scan (s).
    pub plant_time_s: f64,
    /// Each device's link (map order; the first [`Status::devices`] are used).
    pub links: [LinkState; MAX_DEVICES],
    /// The map's devices.
    pub devices: usize,
    /// Interlocks forcing an actuator off in the last scan.
    pub interlocks_active: u32,
    /// Supply-station energy so far (kJ).
    pub energy_kj: f64,
    /// Scans with a failed request.
    pub failed_scans: u64,
    /// Events dropped (queue full).
    pub events_dropped: u64,
}

impl Status {
    /// The devices' links taken together: lost when any is lost, connecting while any has
    /// not answered yet, up when all are.
    pub fn link(&self) -> LinkState {
        let used = &self.links[..self.devices.min(MAX_DEVICES)];
        if used.contains(&LinkState::Lost) {
            LinkState::Lost
        } else if used.is_empty() || used.contains(&LinkState::Unknown) {
            LinkState::Unknown
        } else {
            LinkState::Up
        }
    }
}

impl LiveStatus {
    /// Read it (each field atomically; the fields of one reading may be a scan apart).
    pub fn read(&self) -> Status {
        Status {
            scans: self.scans.load(Ordering::Relaxed),
            plant_time_s: f64::from_bits(self.plant_time_bits.load(Ordering::Relaxed)),
            links: core::array::from_fn(|i| {
                LinkState::from_code(self.links[i].load(Ordering::Relaxed))
            }),
            devices: usize::from(self.devices.load(Ordering::Relaxed)),
            interlocks_active: self.interlocks_active.load(Ordering::Relaxed),
            energy_kj: f64::from_bits(self.energy_kj_bits.load(Ordering::Relaxed)),
            failed_scans: self.failed_scans.load(Ordering::Relaxed),
            events_dropped: self.dropped.load(Ordering::Relaxed),
        }
    }

    fn store(&self, s: &Status) {
        self.scans.store(s.scans, Ordering::Relaxed);
        self.plant_time_bits
            .store(s.plant_time_s.to_bits(), Ordering::Relaxed);
        for (cell, link) in self.links.iter().zip(s.links) {
            cell.store(link.code(), Ordering::Relaxed);
        }
        // At most MAX_DEVICES (32) devices: fits a u8.
        self.devices
            .store(s.devices.min(MAX_DEVICES) as u8, Ordering::Relaxed);
        self.interlocks_active
            .store(s.interlocks_active, Ordering::Relaxed);
        self.energy_kj_bits
            .store(s.energy_kj.to_bits(), Ordering::Relaxed);
        self.failed_scans.store(s.failed_scans, Ordering::Relaxed);
        self.dropped.store(s.events_dropped, Ordering::Relaxed);
    }
}
