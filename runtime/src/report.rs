//! What a run reports: [`RunReport`] (the JSON of `ecoscan run --report`), its timing
//! summaries, whether the device confirmed the final safe state ([`SafeState`]) and why a
//! lockstep run ended on the device's clock ([`PlantClockFault`]). Plain data, filled in by
//! [`crate::scan::Scanner::report`] and read by [`crate::events`]; it sits below both, so
//! neither imports the other back.

use serde::Serialize;

use crate::control::{ActuatorCounts, DiscrepancyAlarms, InterlockTrips, PumpCycleTotals};
use crate::episode::{ActuatorEnergy, DeviceVolumes, EpisodeRecord};
use crate::image::OutputError;
use crate::metering::Metering;
use crate::process::{CounterFault, Demoted};
use crate::stats::Percentiles;
use crate::timing::RtReport;

use crate::transport::{ConnectFailure, FailureCounts, TransportError};

/// Why the safe state was not confirmed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SafeStateError {
    /// The outputs could not be encoded into the image, so nothing was written.
    #[error("the outputs could not be encoded: {0}")]
    Encode(OutputError),
    /// The device did not confirm the write.
    #[error("{0}")]
    Write(TransportError),
}

/// Whether the device confirmed the safe state written when the loop ended (every output
/// off). In a report: `"not_written"`, `"confirmed"` or `{"not_confirmed": "<why>"}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SafeState {
    /// Not written yet: the run has not ended.
    #[default]
    NotWritten,
    /// Written and confirmed by the device (every write request answered).
    Confirmed,
    /// Written, but not confirmed: the device's own watchdog must bring it to its safe
    /// state.
    NotConfirmed(#[serde(serialize_with = "serialize_display")] SafeStateError),
}

impl SafeState {
    /// The device confirmed the safe state.
    pub fn is_confirmed(&self) -> bool {
        matches!(self, SafeState::Confirmed)
    }
}

impl core::fmt::Display for SafeState {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SafeState::NotWritten => f.write_str("not written (the run has not ended)"),
            SafeState::Confirmed => f.write_str("confirmed"),
            SafeState::NotConfirmed(e) => write!(f, "NOT confirmed ({e})"),
        }
    }
}

fn serialize_display<S: serde::Serializer>(e: &SafeStateError, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(e)
}

/// Wake-up lateness percentiles (µs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LatenessUs {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
}

/// Scan execution time percentiles (µs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ExecUs {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

/// What a run did: the JSON of `ecoscan run --report`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    /// Controller name.
    pub controller: &'static str,
    /// Clock name.
    pub clock: &'static str,
    /// Scan period in plant time (ms).
    pub cycle_ms: f64,
    /// Plant time covered (s).
    pub plant_time_s: f64,
    /// Scans executed.
    pub cycles: u64,
    /// Scans that ended after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped (skip policy).
    pub missed_cycles: u64,
    /// Wake-up lateness.
    pub lateness_us: LatenessUs,
    /// Scan execution time, wake-up to end of write.
    pub exec_us: ExecUs,
    /// Read phase (lockstep step, block reads, decode).
    pub read_us: Percentiles,
    /// Logic phase (control program, interlocks, accounting).
    pub logic_us: Percentiles,
    /// Write phase (encode, block writes, heartbeat).
    pub write_us: Percentiles,
    /// Modbus requests per scan (measured).
    pub requests_per_cycle: f64,
    /// Scans whose read failed for lack of communication.
    pub comm_lost_cycles: u64,
    /// Reconnections of the transport.
    pub reconnects: u64,
    /// Failed requests (reads and writes).
    pub failed_requests: u64,
    /// The failed requests by kind.
    pub failures: FailureCounts,
    /// Failed connection attempts (the first one included).
    pub connect_failures: u64,
    /// Why the last one failed.
    pub last_connect_failure: Option<ConnectFailure>,
    /// Scans with communication and every input good.
    pub good_scans: u64,
    /// Scans with at least one failed request.
    pub failed_request_scans: u64,
    /// Events dropped because their queue was full (0 without a monitor).
    pub events_dropped: u64,
    /// Scans that wrote nothing because an output could not be encoded (0 for a bound
    /// map; see [`Scanner::scan`](crate::scan::Scanner::scan)).
    pub unwritten_scans: u64,
    /// Scans of a stepping clock whose step the device did not confirm (their plant time
    /// was not advanced).
    pub unconfirmed_steps: u64,
    /// The largest divergence seen between the device's plant clock and the confirmed
    /// steps (s; 0 when not compared: realtime, or no `plant_time` signal).
    pub plant_clock_max_divergence_s: f64,
    /// The divergence past its bound that ended the run, if one did.
    pub plant_clock_fault: Option<PlantClockFault>,
    /// Vacuum pump 1's and 2's cycles as the control program measured them.
    pub pump_cycles: [PumpCycleTotals; 2],
    /// Trips per interlock.
    pub interlock_trips: InterlockTrips,
    /// Sum of all trips.
    pub interlock_trips_total: u64,
    /// Discrepancy alarms per actuator: its running feedback disagreed with its command for
    /// the discrepancy time (0 for an actuator whose feedback is not mapped).
    pub discrepancy_alarms: DiscrepancyAlarms,
    /// Per actuator: scans in which its command did not reach its device (the device of
    /// its command output lost, or its write failed); meanwhile the device's own watchdog
    /// must hold it safe.
    pub uncommanded_scans: ActuatorCounts,
    /// Supply-station energy over the run (kJ): belt, vibration conveyor, vacuum pumps.
    pub energy_kj: f64,
    /// Energy per actuator over the run (kJ).
    pub energy_by_actuator_kj: ActuatorEnergy,
    /// The device's total counted energy over the run (kJ), rotary feeder included
    /// (evaluation: `energy_total`; unmapped, the meters' own sum).
    pub energy_total_kj: f64,
    /// The meters' own sum over the run (kJ): every drive, rotary feeder included, air as
    /// counted; next to the device's `energy_total_kj`.
    pub energy_metered_kj: f64,
    /// How the map meters energy and air.
    pub metering: Metering,
    /// Metered per module: scan intervals in which vacuum pump 1's and 2's share of their
    /// module's meter could not be estimated (see [`crate::metering::ModuleSplit`]).
    pub split_blind_intervals: [u32; 2],
    /// Volume delivered (L), as the runtime measured it (loss in weight on the dosing buffer).
    pub volume_l: f64,
    /// Volume spilled (L), as the runtime estimated it from its level sensors and switches.
    pub spill_l: f64,
    /// Demand shortfall (L), as the runtime estimated it from the dosing buffer.
    pub shortfall_l: f64,
    /// Overflow events the runtime's sensors saw.
    pub overflow_events: u64,
    /// Discharges onto a full switch that no level could judge.
    pub overflow_risks: u64,
    /// The volumes as the device reported them over the run (evaluation only: a simulator's
    /// truth), when its volume counters are mapped.
    pub device: Option<DeviceVolumes>,
    /// Finished episodes.
    pub episodes: u64,
    /// Of which with all inputs good.
    pub good_episodes: u64,
    /// Sum of the episodes' rewards (eq. 35).
    pub episode_reward_sum: f64,
    /// The episodes (up to the configured number).
    pub episode_records: Vec<EpisodeRecord>,
    /// Whether the device confirmed the safe state written at the end.
    pub safe_state: SafeState,
    /// Counters whose readings were refused as implausible (`max_rate`), with the first.
    pub counter_faults: Vec<CounterFault>,
    /// Optional signals demoted for not being good for a whole episode: each read as
    /// unmapped from its demotion to the end of the run (never restored within a run), with
    /// what the program does without it ([`crate::process::Fallback`]).
    pub demoted_signals: Vec<Demoted>,
    /// Per device of the map (map order): its link over the run and its safe state.
    pub devices: Vec<DeviceReport>,
    /// Real-time settings applied.
    pub realtime: RtReport,
}

/// One device's account of a run (a map with several devices has one each).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeviceReport {
    /// The device's name in the map.
    pub name: String,
    /// Scans in which its link was lost (its inputs not good).
    pub comm_lost_scans: u64,
    /// Its failed requests.
    pub failed_requests: u64,
    /// Its transport's reconnects.
    pub reconnects: u64,
    /// Scans in which it answered every request (read, write and, on the device that
    /// steps, the step).
    pub good_scans: u64,
    /// Whether it confirmed the safe state written at the end.
    pub safe_state: SafeState,
}

/// The device's plant clock diverged from the steps it confirmed by more than the bound.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, thiserror::Error)]
#[error(
    "the device's plant clock diverged from the steps it confirmed: {device_s:.3} s on the device against {confirmed_s:.3} s confirmed (divergence {divergence_s:+.3} s, bound {bound_s:.3} s) at scan {scan}"
)]
pub struct PlantClockFault {
    /// Scan index.
    pub scan: u64,
    /// The scan's confirmed plant time (s), since the first reading of the device's clock.
    pub confirmed_s: f64,
    /// The device's plant time (s), since its first reading.
    pub device_s: f64,
    /// `device_s - confirmed_s`.
    pub divergence_s: f64,
    /// The bound it exceeded.
    pub bound_s: f64,
}
