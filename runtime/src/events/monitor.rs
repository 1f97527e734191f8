//! The scan's side of the events: compare each scan with the one before, queue an event on
//! every change, update the live status. Runs inside the scan: no allocation, no logging,
//! no clock, no panic.

use std::sync::Arc;

use crate::control::{Actuator, Discrepancies, DiscrepancyAlarms, InterlockId, InterlockTrips};
use crate::process::{CounterImplausible, Demoted};
use crate::report::{PlantClockFault, SafeState};
use crate::transport::{ConnectFailure, TransportCounters};

use super::{Event, EventSender, LinkState, LiveStatus, RequestFailure, Status};

/// What one scan saw, as the monitor needs it.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// The scan's index.
    pub scan: u64,
    /// Its plant time (s).
    pub plant_time_s: f64,
    /// The read failed for lack of communication.
    pub comm_lost: bool,
    /// The scan's first failed request.
    pub failure: Option<RequestFailure>,
    /// The transport's counters after the scan.
    pub transport: TransportCounters,
    /// The transport's last connection failure.
    pub connect_failure: Option<ConnectFailure>,
    /// The device's watchdog bit, if good.
    pub watchdog_tripped: Option<bool>,
    /// The interlocks' trip counters.
    pub trips: &'a InterlockTrips,
    /// Interlocks forcing an actuator off in this scan.
    pub interlocks_active: u32,
    /// The feedback monitor (discrepancy alarms).
    pub discrepancies: &'a Discrepancies,
    /// Supply-station energy so far (kJ).
    pub energy_kj: f64,
}

/// The scan's event monitor. See the module documentation.
#[derive(Debug)]
pub struct Monitor {
    sender: EventSender,
    live: Arc<LiveStatus>,
    link: LinkState,
    lost_scans: u64,
    failing_scans: u64,
    failing: bool,
    failed_scans: u64,
    watchdog_tripped: bool,
    connect_attempts: u64,
    connect_failures: u64,
    tripped: [bool; InterlockId::COUNT],
    discrepancy_alarms: DiscrepancyAlarms,
}

impl Monitor {
    /// A monitor that queues into `sender` and keeps `live` up to date.
    pub fn new(sender: EventSender, live: Arc<LiveStatus>) -> Self {
        Monitor {
            sender,
            live,
            link: LinkState::Unknown,
            lost_scans: 0,
            failing_scans: 0,
            failing: false,
            failed_scans: 0,
            watchdog_tripped: false,
            connect_attempts: 0,
            connect_failures: 0,
            tripped: [false; InterlockId::COUNT],
            discrepancy_alarms: DiscrepancyAlarms::default(),
        }
    }

    /// Events dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.sender.dropped()
    }

    /// Compare the scan `o` with the one before; queue an event for every change.
    pub fn observe(&mut self, o: &Observation<'_>) {
        let scan = o.scan;
        // Connection attempts: the first connect is not counted as a reconnect attempt, so
        // a device that never answered shows only in `connect_failures`.
        let attempts = o.transport.reconnect_attempts;
        let failures = o.transport.connect_failures;
        if attempts > self.connect_attempts || failures > self.connect_failures {
            let failed = failures > self.connect_failures;
            self.sender.send(Event::ConnectAttempt {
                scan,
                failure: if failed { o.connect_failure } else { None },
                failures,
            });
        }
        self.connect_attempts = attempts;
        self.connect_failures = failures;
        // The link.
        match (o.comm_lost, self.link) {
            (true, LinkState::Unknown | LinkState::Up) => {
                self.sender.send(Event::LinkLost {
                    scan,
                    plant_time_s: o.plant_time_s,
                    request: o.failure,
                    connect: o.connect_failure.filter(|_| failures > 0),
                });
                self.link = LinkState::Lost;
                self.lost_scans = 1;
            }
            (true, LinkState::Lost) => self.lost_scans += 1,
            (false, LinkState::Lost) => {
                self.sender.send(Event::LinkRestored {
                    scan,
                    plant_time_s: o.plant_time_s,
                    lost_scans: self.lost_scans,
                });
                self.link = LinkState::Up;
            }
            (false, LinkState::Unknown) => {
                self.sender.send(Event::Connected { scan });
                self.link = LinkState::Up;
            }
            (false, LinkState::Up) => {}
        }
        // Requests the device refused while the link is up.
        self.failed_scans += u64::from(o.failure.is_some());
        match (o.failure, self.failing) {
            (Some(request), false) if !o.comm_lost => {
                self.sender.send(Event::RequestsFailing { scan, request });
                self.failing = true;
                self.failing_scans = 1;
            }
            (Some(_), true) => self.failing_scans += 1,
            (None, true) => {
                self.sender.send(Event::RequestsOk {
                    scan,
                    failing_scans: self.failing_scans,
                });
                self.failing = false;
            }
            _ => {}
        }
        // The device's watchdog (unknown while its bit is not good: no change).
        match o.watchdog_tripped {
            Some(true) if !self.watchdog_tripped => {
                self.sender.send(Event::WatchdogTripped { scan });
                self.watchdog_tripped = true;
            }
            Some(false) if self.watchdog_tripped => {
                self.sender.send(Event::WatchdogCleared { scan });
                self.watchdog_tripped = false;
            }
            _ => {}
        }
        // The first trip of each interlock.
        for (seen, id) in self.tripped.iter_mut().zip(InterlockId::ALL) {
            if !*seen && o.trips.get(id) > 0 {
                *seen = true;
                self.sender.send(Event::InterlockFirstTrip {
                    scan,
                    plant_time_s: o.plant_time_s,
                    interlock: id,
                });
            }
        }
        // Every discrepancy alarm raised.
        let alarms = *o.discrepancies.counts();
        for a in Actuator::ALL {
            if let (true, Some(disagreement)) = (
                alarms.get(a) > self.discrepancy_alarms.get(a),
                o.discrepancies.alarm(a),
            ) {
                self.sender.send(Event::DiscrepancyAlarm {
                    scan,
                    plant_time_s: o.plant_time_s,
                    actuator: a,
                    disagreement,
                });
            }
        }
        self.discrepancy_alarms = alarms;
        self.live.store(&Status {
            scans: scan + 1,
            plant_time_s: o.plant_time_s,
            link: self.link,
            interlocks_active: o.interlocks_active,
            energy_kj: o.energy_kj,
            failed_scans: self.failed_scans,
            events_dropped: self.sender.dropped(),
        });
    }

    /// The safe state written at the end of the run.
    pub fn safe_state(&mut self, state: SafeState, request: Option<RequestFailure>) {
        self.sender.send(Event::SafeState { state, request });
    }

    /// Queue a counter's first implausible reading (the check reports each counter once).
    pub fn counter_implausible(&mut self, scan: u64, fault: CounterImplausible) {
        self.sender.send(Event::CounterImplausible { scan, fault });
    }

    /// Queue an optional signal's demotion (the fallback reports each signal once).
    pub fn signal_demoted(&mut self, demoted: Demoted) {
        self.sender.send(Event::SignalDemoted { demoted });
    }

    /// Queue the device's plant clock diverging (`fatal`: past the bound).
    pub fn plant_clock_diverged(&mut self, fault: PlantClockFault, fatal: bool) {
        self.sender.send(Event::PlantClockDiverged { fault, fatal });
    }
}
