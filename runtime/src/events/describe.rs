//! The events as text, for a thread outside the scan (this side allocates). A failed
//! request is named by function code, table, address range (0-based protocol addresses)
//! and the map's signals it serves, so the engineer sees which registers the device
//! refused or never answered. A read refused with IllegalDataAddress (Modbus Application
//! Protocol Specification V1.1b3 section 7, code 0x02) that bridges unmapped addresses gets
//! the hint that many devices refuse those (`[device] max_gap = 0`). Nothing here panics.

use crate::io_map::IoMap;
use crate::modbus::ExceptionCode;
use crate::plan::{Plan, Request};
use crate::transport::TransportError;

use super::{Event, Phase, RequestFailure};

/// How serious an event is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// A normal change (connected, restored, cleared).
    Info,
    /// Something the engineer should look at (an interlock's first trip, a failed request).
    Warning,
    /// The plant is not under control or not safe (link lost, safe state not confirmed).
    Error,
}

/// Names the requests of one map's plan. See the module documentation.
#[derive(Debug, Clone)]
pub struct Describer {
    map: IoMap,
    plan: Plan,
}

impl Describer {
    /// For the scanner's `map` and `plan` ([`crate::image::Image::plan`]).
    pub fn new(map: IoMap, plan: Plan) -> Self {
        Describer { map, plan }
    }

    /// A device's name for a message: `device module_2: ` when the map has several,
    /// nothing when it has one.
    pub fn device(&self, device: crate::io_map::DeviceId) -> String {
        match self.map.device_by_id(device) {
            Some(d) if self.map.devices().len() > 1 => format!("device {}: ", d.name),
            Some(_) => String::new(),
            None => format!("device #{}: ", device.index()),
        }
    }

    /// The request of a failure, e.g. `FC 4 ReadInputRegisters input_register 0..=42
    /// [buffer_1_level, ...]`.
    pub fn request(&self, failure: &RequestFailure) -> String {
        let index = usize::from(failure.index);
        let request: Option<&Request> = match failure.phase {
            // The step register is the plan's only on-demand request (`Scanner::new`).
            Phase::Step => self.plan.on_demand().get(index),
            Phase::Read => self.plan.reads().get(index),
            Phase::Write => self.plan.writes().get(index),
        };
        let Some(r) = request else {
            return format!("{:?} request #{index} (not in the plan)", failure.phase);
        };
        let names: Vec<&str> = self
            .plan
            .members(r)
            .iter()
            .filter_map(|&id| self.map.get(id).map(|s| s.name.as_str()))
            .collect();
        let last = u32::from(r.address) + u32::from(r.quantity).max(1) - 1;
        let device = match self.map.device_by_id(r.device) {
            Some(d) if self.map.devices().len() > 1 => format!("device {} ", d.name),
            _ => String::new(),
        };
        format!(
            "{device}FC {} {} {} {}..={} [{}]",
            r.function.code(),
            r.function.name(),
            r.table.name(),
            r.address,
            last,
            names.join(", ")
        )
    }

    /// Whether the read of `failure` spans addresses no signal of the map covers.
    fn bridges_gaps(&self, failure: &RequestFailure) -> bool {
        let Some(r) = self.plan.reads().get(usize::from(failure.index)) else {
            return false;
        };
        let covered: u32 = self
            .plan
            .members(r)
            .iter()
            .filter_map(|&id| self.map.get(id))
            .map(|s| {
                if s.table.is_bit() {
                    1
                } else {
                    u32::from(s.data_type.width())
                }
            })
            .sum();
        covered < u32::from(r.quantity)
    }

    /// A failed request with its cause and, where one applies, a hint.
    fn failed(&self, f: &RequestFailure) -> String {
        let mut text = format!("{} — request {}", f.error, self.request(f));
        let refused_address = matches!(
            f.error,
            TransportError::Exception {
                code: ExceptionCode::IllegalDataAddress,
                ..
            }
        );
        if f.phase == Phase::Read && refused_address && self.bridges_gaps(f) {
            text.push_str(
                " (the read bridges unmapped addresses: set [device] max_gap = 0 for a \
                 device that refuses them)",
            );
        }
        text
    }

    /// One line for `event`, with its severity.
    pub fn describe(&self, event: &Event) -> (Severity, String) {
        let failed = |f: &RequestFailure| self.failed(f);
        match *event {
            Event::Connected { scan, device } => (
                Severity::Info,
                format!(
                    "{}link up: the device answers (scan {scan})",
                    self.device(device)
                ),
            ),
            Event::LinkLost {
                scan,
                device,
                plant_time_s,
                request,
                connect,
            } => {
                let mut text = format!(
                    "{}link lost at scan {scan} ({plant_time_s:.2} s plant time)",
                    self.device(device)
                );
                if let Some(c) = connect {
                    text.push_str(&format!(": {c}"));
                }
                if let Some(f) = request {
                    text.push_str(&format!("; {}", failed(&f)));
                }
                (Severity::Error, text)
            }
            Event::ConnectAttempt {
                scan,
                device,
                failure,
                failures,
            } => match failure {
                None => (
                    Severity::Info,
                    format!(
                        "{}connect attempt at scan {scan}: connected",
                        self.device(device)
                    ),
                ),
                Some(c) => (
                    Severity::Warning,
                    format!(
                        "{}connect attempt at scan {scan} failed: {c} ({failures} failed so far)",
                        self.device(device)
                    ),
                ),
            },
            Event::LinkRestored {
                scan,
                device,
                plant_time_s,
                lost_scans,
            } => (
                Severity::Info,
                format!(
                    "{}link restored at scan {scan} ({plant_time_s:.2} s plant time) after {lost_scans} lost scans",
                    self.device(device)
                ),
            ),
            Event::ActuatorUncommanded {
                scan,
                actuator,
                device,
            } => (
                Severity::Error,
                format!(
                    "{}{} is not commanded from scan {scan} on: the device of its command output does not take writes; the scan cannot bring it to its safe state — the device's watchdog must act",
                    self.device(device),
                    actuator.name()
                ),
            ),
            Event::ActuatorCommanded {
                scan,
                actuator,
                uncommanded_scans,
            } => (
                Severity::Info,
                format!(
                    "{} commanded again at scan {scan}, after {uncommanded_scans} scans without its command",
                    actuator.name()
                ),
            ),
            Event::RequestsFailing { scan, request } => (
                Severity::Warning,
                format!(
                    "request failed at scan {scan} (the device answers): {}",
                    failed(&request)
                ),
            ),
            Event::RequestsOk {
                scan,
                failing_scans,
            } => (
                Severity::Info,
                format!(
                    "every request answered again at scan {scan}, after {failing_scans} scans with failed requests"
                ),
            ),
            Event::WatchdogTripped { scan } => (
                Severity::Error,
                format!(
                    "device watchdog tripped at scan {scan}: the device holds every actuator off"
                ),
            ),
            Event::WatchdogCleared { scan } => (
                Severity::Info,
                format!("device watchdog cleared at scan {scan}"),
            ),
            Event::InterlockFirstTrip {
                scan,
                plant_time_s,
                interlock,
            } => (
                Severity::Warning,
                format!(
                    "interlock {} tripped for the first time at scan {scan} ({plant_time_s:.2} s plant time)",
                    interlock.name()
                ),
            ),
            Event::PlantClockDiverged { fault, fatal } => {
                if fatal {
                    (Severity::Error, format!("{fault}: the run ends"))
                } else {
                    (
                        Severity::Warning,
                        format!(
                            "the device's plant clock is {:+.3} s from the steps it confirmed at scan {} ({:.3} s confirmed)",
                            fault.divergence_s, fault.scan, fault.confirmed_s
                        ),
                    )
                }
            }
            Event::DiscrepancyAlarm {
                scan,
                plant_time_s,
                actuator,
                disagreement,
            } => (
                Severity::Error,
                format!(
                    "discrepancy alarm at scan {scan} ({plant_time_s:.2} s plant time): {} {} (its running feedback disagreed for the discrepancy time); locked out for the rest of the run",
                    actuator.name(),
                    disagreement.describe()
                ),
            ),
            Event::CounterImplausible { scan, fault } => (
                Severity::Error,
                format!(
                    "at scan {scan} ({:.2} s plant time): {}; its readings are refused, their periods not good",
                    fault.at_s,
                    fault.describe(&self.map)
                ),
            ),
            Event::SignalDemoted { demoted: d } => (
                Severity::Warning,
                format!(
                    "signal \"{}\" (optional) not good for {:.2} s of plant time since {:.2} s: from scan {} on it is read as unmapped for the rest of the run — {}",
                    d.signal,
                    d.demoted_at_s - d.not_good_since_s,
                    d.not_good_since_s,
                    d.scan,
                    d.without
                ),
            ),
            Event::SafeState { state, request } => {
                if state.is_confirmed() {
                    (
                        Severity::Info,
                        "safe state (every output off) confirmed by the device".to_owned(),
                    )
                } else {
                    let mut text = format!("safe state {state} — the device's watchdog must act");
                    if let Some(f) = request {
                        text.push_str(&format!("; request {}", self.request(&f)));
                    }
                    (Severity::Error, text)
                }
            }
        }
    }
}
