//! What makes a run a failure, from its report: a run that never had a good scan, one in
//! which a request failed on every scan, one in which an actuator did not obey its command
//! (a discrepancy alarm: the plant was not under control), one that ended because the
//! device's plant clock diverged from the steps it confirmed, or one whose final safe state
//! the device did not confirm has not done its job, whatever else it counted. With several
//! devices, each device is judged too: one that never answered a whole scan, or one that
//! did not confirm the safe state, fails the run by its name. `ecoscan run` exits non-zero
//! with these, each saying which. Nothing here panics.

use crate::control::{Actuator, DiscrepancyAlarms};
use crate::report::{PlantClockFault, RunReport, SafeState};
use crate::transport::{ConnectFailure, FailureCounts};

/// Why a run failed.
#[derive(Debug, Clone, PartialEq)]
pub enum RunProblem {
    /// A device of several never answered every request of a scan.
    DeviceNoGoodScan {
        /// The device's name in the map.
        device: String,
        /// Scans done.
        scans: u64,
        /// Of which it was lost.
        comm_lost: u64,
    },
    /// A device of several did not confirm the final safe state.
    DeviceSafeStateNotConfirmed {
        /// The device's name in the map.
        device: String,
        /// What it answered.
        state: SafeState,
    },
    /// No scan had communication and every input good.
    NoGoodScan {
        /// Scans done.
        scans: u64,
        /// Of which lost communication.
        comm_lost: u64,
        /// Why the last connection attempt failed, if one did.
        connect: Option<ConnectFailure>,
    },
    /// Every scan had a failed request.
    RequestFailedEveryScan {
        /// Scans done.
        scans: u64,
        /// The failed requests by kind.
        failures: FailureCounts,
    },
    /// An actuator's running feedback disagreed with its command for the discrepancy time.
    ActuatorsDidNotObey(DiscrepancyAlarms),
    /// The device did not confirm the final safe state.
    SafeStateNotConfirmed(SafeState),
    /// The device's plant clock diverged from the steps it confirmed past the bound.
    PlantClockDiverged(PlantClockFault),
}

impl core::fmt::Display for RunProblem {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunProblem::DeviceNoGoodScan {
                device,
                scans,
                comm_lost,
            } => write!(
                f,
                "device {device}: no scan was good (0 of {scans}; {comm_lost} lost communication)"
            ),
            RunProblem::DeviceSafeStateNotConfirmed { device, state } => write!(
                f,
                "device {device}: safe state NOT confirmed — the device's watchdog must act ({})",
                why_not_confirmed(state)
            ),
            RunProblem::NoGoodScan {
                scans,
                comm_lost,
                connect,
            } => {
                write!(
                    f,
                    "no scan was good (0 of {scans}; {comm_lost} lost communication"
                )?;
                if let Some(c) = connect {
                    write!(f, "; last {c}")?;
                }
                f.write_str(")")
            }
            RunProblem::RequestFailedEveryScan { scans, failures } => write!(
                f,
                "a request failed on every scan ({scans} of {scans}; failed requests: {failures})"
            ),
            RunProblem::PlantClockDiverged(fault) => write!(f, "{fault}"),
            RunProblem::ActuatorsDidNotObey(alarms) => {
                f.write_str("an actuator did not obey its command (discrepancy alarms:")?;
                for a in Actuator::ALL.into_iter().filter(|&a| alarms.get(a) > 0) {
                    write!(f, " {} {}", a.name(), alarms.get(a))?;
                }
                f.write_str(")")
            }
            RunProblem::SafeStateNotConfirmed(state) => write!(
                f,
                "safe state NOT confirmed — the device's watchdog must act ({})",
                why_not_confirmed(state)
            ),
        }
    }
}

/// Why a safe state is not confirmed, in words.
fn why_not_confirmed(state: &SafeState) -> String {
    match state {
        SafeState::NotConfirmed(e) => e.to_string(),
        SafeState::NotWritten | SafeState::Confirmed => "never written".to_owned(),
    }
}

impl RunReport {
    /// Why the run failed; empty when it did its job.
    pub fn problems(&self) -> Vec<RunProblem> {
        let mut problems = Vec::new();
        if self.good_scans == 0 {
            problems.push(RunProblem::NoGoodScan {
                scans: self.cycles,
                comm_lost: self.comm_lost_cycles,
                connect: self.last_connect_failure,
            });
        }
        if self.cycles > 0 && self.failed_request_scans == self.cycles {
            problems.push(RunProblem::RequestFailedEveryScan {
                scans: self.cycles,
                failures: self.failures,
            });
        }
        if let Some(fault) = self.plant_clock_fault {
            problems.push(RunProblem::PlantClockDiverged(fault));
        }
        if self.discrepancy_alarms.total() > 0 {
            problems.push(RunProblem::ActuatorsDidNotObey(self.discrepancy_alarms));
        }
        if self.devices.len() > 1 {
            for d in &self.devices {
                if d.good_scans == 0 {
                    problems.push(RunProblem::DeviceNoGoodScan {
                        device: d.name.clone(),
                        scans: self.cycles,
                        comm_lost: d.comm_lost_scans,
                    });
                }
                if !d.safe_state.is_confirmed() {
                    problems.push(RunProblem::DeviceSafeStateNotConfirmed {
                        device: d.name.clone(),
                        state: d.safe_state,
                    });
                }
            }
        } else if !self.safe_state.is_confirmed() {
            problems.push(RunProblem::SafeStateNotConfirmed(self.safe_state));
        }
        problems
    }
}
