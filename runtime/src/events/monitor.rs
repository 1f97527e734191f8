//! The scan's side of the events: compare each scan with the one before, queue an event on
//! every change, update the live status. Runs inside the scan: no allocation, no logging,
//! no clock, no panic.

use std::sync::Arc;

use crate::control::{Actuator, Discrepancies, DiscrepancyAlarms, InterlockId, InterlockTrips};
use crate::io_map::{DeviceId, MAX_DEVICES};
use crate::process::{CounterImplausible, Demoted};
use crate::report::{PlantClockFault, SafeState};
use crate::transport::{ConnectFailure, TransportCounters};

use super::{Event, EventSender, LinkState, LiveStatus, RequestFailure, Status};

/// One device's link as one scan saw it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DeviceLink {
    /// Its read failed for lack of communication.
    pub lost: bool,
    /// Its first failed request of the scan.
    pub failure: Option<RequestFailure>,
    /// Its transport's counters after the scan.
    pub transport: TransportCounters,
    /// Its transport's last connection failure.
    pub connect_failure: Option<ConnectFailure>,
}

/// What one scan saw, as the monitor needs it.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// The scan's index.
    pub scan: u64,
    /// Its plant time (s).
    pub plant_time_s: f64,
    /// Each device's link (map order; at most [`MAX_DEVICES`] are watched).
    pub devices: &'a [DeviceLink],
    /// The scan's first failed request (any device).
    pub failure: Option<RequestFailure>,
    /// Per actuator: the device of its command output when that device was lost or its
    /// write failed this scan (the actuator was not commanded).
    pub uncommanded: [Option<DeviceId>; Actuator::COUNT],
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

/// One device's link as the monitor follows it.
#[derive(Debug, Clone, Copy)]
struct LinkWatch {
    link: LinkState,
    lost_scans: u64,
    connect_attempts: u64,
    connect_failures: u64,
}

/// The scan's event monitor. See the module documentation.
#[derive(Debug)]
pub struct Monitor {
    sender: EventSender,
    live: Arc<LiveStatus>,
    links: [LinkWatch; MAX_DEVICES],
    failing_scans: u64,
    failing: bool,
    failed_scans: u64,
    watchdog_tripped: bool,
    uncommanded_scans: [u64; Actuator::COUNT],
    tripped: [bool; InterlockId::COUNT],
    discrepancy_alarms: DiscrepancyAlarms,
}

impl Monitor {
    /// A monitor that queues into `sender` and keeps `live` up to date.
    pub fn new(sender: EventSender, live: Arc<LiveStatus>) -> Self {
        Monitor {
            sender,
            live,
            links: [LinkWatch {
                link: LinkState::Unknown,
                lost_scans: 0,
                connect_attempts: 0,
                connect_failures: 0,
            }; MAX_DEVICES],
            failing_scans: 0,
            failing: false,
            failed_scans: 0,
            watchdog_tripped: false,
            uncommanded_scans: [0; Actuator::COUNT],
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
        for (d, (watch, link)) in self.links.iter_mut().zip(o.devices).enumerate() {
            let Some(device) = DeviceId::from_index(d) else {
                break;
            };
            watch.observe(&mut self.sender, scan, o.plant_time_s, device, link);
        }
        let comm_lost = o.devices.iter().any(|d| d.lost);
        // Requests the device refused while the link is up.
        self.failed_scans += u64::from(o.failure.is_some());
        match (o.failure, self.failing) {
            (Some(request), false) if !comm_lost => {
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
        // Actuators whose command output sits on a lost device.
        for ((count, device), a) in self
            .uncommanded_scans
            .iter_mut()
            .zip(o.uncommanded)
            .zip(Actuator::ALL)
        {
            match (device, *count) {
                (Some(device), 0) => {
                    self.sender.send(Event::ActuatorUncommanded {
                        scan,
                        actuator: a,
                        device,
                    });
                    *count = 1;
                }
                (Some(_), _) => *count += 1,
                (None, 0) => {}
                (None, n) => {
                    self.sender.send(Event::ActuatorCommanded {
                        scan,
                        actuator: a,
                        uncommanded_scans: n,
                    });
                    *count = 0;
                }
            }
        }
        self.live.store(&Status {
            scans: scan + 1,
            plant_time_s: o.plant_time_s,
            links: core::array::from_fn(|i| self.links[i].link),
            devices: o.devices.len(),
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

impl LinkWatch {
    /// Compare one device's link in this scan with the scan before; queue the changes.
    fn observe(
        &mut self,
        sender: &mut EventSender,
        scan: u64,
        plant_time_s: f64,
        device: DeviceId,
        o: &DeviceLink,
    ) {
        // Connection attempts: the first connect is not counted as a reconnect attempt, so
        // a device that never answered shows only in `connect_failures`.
        let attempts = o.transport.reconnect_attempts;
        let failures = o.transport.connect_failures;
        if attempts > self.connect_attempts || failures > self.connect_failures {
            let failed = failures > self.connect_failures;
            sender.send(Event::ConnectAttempt {
                scan,
                device,
                failure: if failed { o.connect_failure } else { None },
                failures,
            });
        }
        self.connect_attempts = attempts;
        self.connect_failures = failures;
        match (o.lost, self.link) {
            (true, LinkState::Unknown | LinkState::Up) => {
                sender.send(Event::LinkLost {
                    scan,
                    device,
                    plant_time_s,
                    request: o.failure,
                    connect: o.connect_failure.filter(|_| failures > 0),
                });
                self.link = LinkState::Lost;
                self.lost_scans = 1;
            }
            (true, LinkState::Lost) => self.lost_scans += 1,
            (false, LinkState::Lost) => {
                sender.send(Event::LinkRestored {
                    scan,
                    device,
                    plant_time_s,
                    lost_scans: self.lost_scans,
                });
                self.link = LinkState::Up;
            }
            (false, LinkState::Unknown) => {
                sender.send(Event::Connected { scan, device });
                self.link = LinkState::Up;
            }
            (false, LinkState::Up) => {}
        }
    }
}
