//! The scan loop, in the order of a PLC's cyclic task: 1. wait for the absolute deadline,
//! 2. read the inputs, 3. decode them into the process inputs ([`crate::process`]), 4. run
//! the control program, 5. let the interlocks have the last word, 6. write the outputs and
//! the heartbeat, 7. record the cycle's statistics and account the meters
//! ([`crate::episode`]).
//!
//! [`Scanner::scan`] is one scan without waiting (steps 2–7); [`Scanner::run`] is the loop
//! with its [`Clock`]:
//!
//! - [`Clock::Realtime`]: the device runs on its own clock; the scan's wall period is the
//!   plant cycle divided by `speed`. Missed deadlines (skip policy) advance the scan's plant
//!   time too, so it stays aligned with the device's.
//! - [`Clock::Lockstep`]: each scan first writes the device's `step` register with the number
//!   of integration steps per scan (the device answers when they are done), then reads. A run
//!   over TCP is reproducible bit for bit; the loop is paced at plant cycle / `speed`.
//! - [`Clock::Virtual`]: as lockstep, but without sleeping (co-simulation as fast as the CPU
//!   goes; no lateness is recorded).
//!
//! The control program's plant time is `steps × plant_cycle_s`: in realtime `steps` counts
//! scans plus missed deadlines; in a clock that steps the device it counts only the scans
//! whose step write the device confirmed (a refused step did not advance the plant; such
//! scans are [`RunReport::unconfirmed_steps`]). Deterministic, and independent of the wall
//! clock. The run's length (`duration_s`) counts scans, so a device that refuses steps
//! cannot keep a run going. In a stepping run the device's `plant_time` register, when
//! mapped, is compared with that plant time ([`PlantClockCheck`]); a divergence past its
//! bound ends the run ([`RunReport::plant_clock_fault`]).
//!
//! Comm loss: a failed read marks the tags Stale, then CommLost (see [`crate::image`]), and
//! the scan distrusts every input ([`crate::process::ProcessInputs::distrust`]); the interlocks then force
//! every output off (their inputs are not good), the loop keeps its cadence, the transport
//! reconnects in the background with capped backoff, a decision period with a non-good scan
//! is reported to the controller as not good (no learning from it), and the cycle is counted
//! in `comm_lost_cycles`.
//!
//! Several devices ([`Scanner::scan_devices`], [`Scanner::run_devices`]: one transport per
//! device of the map): each device's requests go to its own transport, which reconnects on
//! its own. A lost device marks only its own tags not good; every input is distrusted only
//! when every device is lost. The per-actuator `*_input_not_good` interlocks then force off
//! exactly the actuators whose interlock inputs are on a lost device, while the rest of the
//! plant runs and is interlocked as usual. A scan with any device lost counts in
//! `comm_lost_cycles`, and each device's lost scans, failed requests, reconnects and safe
//! state are in [`RunReport::devices`]; the safe state goes to every device and is
//! confirmed only when every device confirmed it. The events see the devices' links
//! together (their transport counters summed).
//!
//! Events: with a [`crate::events::Monitor`] attached ([`Scanner::attach_monitor`]) each
//! scan compares its link, failed requests, the device's watchdog and the interlocks' trips
//! with the scan before and queues a `Copy` event on a change, and each counter's first
//! implausible reading and each optional signal demoted for never being good
//! ([`crate::process::Fallback`]; no allocation, no logging);
//! the report counts good scans, scans with a failed request and the failures by kind.
//!
//! Live snapshot: with a [`Snapshot`] attached ([`Scanner::attach_snapshot`], refused for a
//! snapshot of another map: [`SnapshotMismatch`]) each scan ends, after its statistics and
//! in every clock, by publishing its tags, devices, interlocks, controller and statistics
//! into it ([`crate::snapshot`]: a seqlock of atomics; the scan never waits for a reader and
//! allocates nothing; the lateness percentiles are recomputed every
//! [`crate::snapshot::LATENESS_EVERY_SCANS`] scans).
//!
//! End of a run: every output is commanded off and written once; whether the device
//! confirmed that write is [`RunReport::safe_state`]. When it did not, the actuators are
//! where the last confirmed write left them until the device's own watchdog acts.
//!
//! Allocation: everything is allocated in [`Scanner::new`] (the episode log up to a fixed
//! capacity); a scan allocates nothing. The wall clock is read only for statistics, never for
//! logic. Nothing here panics on outside input.

use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::sync::Arc;

use serde::Serialize;

use crate::control::{
    Actuator, ActuatorCounts, Commands, ControlConfig, ControlProgram, Controller, InterlockId,
};
use crate::episode::{AccountInputs, DeviceVolumeCounters, EpisodeAccount, EpisodeRecord};
use crate::events::{DeviceLink, LinkState, Monitor, Observation, Phase, RequestFailure};
use crate::image::{Image, OutputError};
use crate::io_map::{DeviceId, IoMap, SignalId};
use crate::metering::ModuleSplit;
use crate::plan::PlanError;
use crate::process::{BindError, Binding, CounterCheck, Fallback, NumberOutput};
use crate::snapshot::{
    ControllerLive, DeviceLive, InterlockLive, LATENESS_EVERY_SCANS, Publish, ScanLive, Snapshot,
};
use crate::stats::CycleStats;
use crate::timing::{self, OverrunPolicy, RtConfig, RtReport, Ticker, WakeStrategy};
use crate::transport::{Transport, TransportError, combined};

mod clock;
pub use crate::report::{
    DeviceReport, ExecUs, LatenessUs, PlantClockFault, RunReport, SafeState, SafeStateError,
};
pub use clock::{
    ClockError, ClockMismatch, ClockVerdict, DeviceClock, PlantClockCheck, STATUS_LOCKSTEP_BIT,
    check_clock, clock_device, device_clock,
};

/// How scan time relates to plant time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Clock {
    /// The device steps on its own; wall cycle = plant cycle / `speed`.
    Realtime {
        /// Plant seconds per wall second.
        speed: f64,
    },
    /// Write `step` each scan, then read; paced at plant cycle / `speed` of wall time.
    Lockstep {
        /// Plant seconds per wall second for pacing.
        speed: f64,
    },
    /// As lockstep, without sleeping.
    Virtual,
}

impl Clock {
    /// The clock's name in reports.
    pub const fn name(&self) -> &'static str {
        match self {
            Clock::Realtime { .. } => "realtime",
            Clock::Lockstep { .. } => "lockstep",
            Clock::Virtual => "virtual",
        }
    }

    /// Whether the clock steps the device (lockstep, virtual): then the map needs the
    /// lockstep signals too ([`crate::process::required_signals`]).
    pub const fn steps(&self) -> bool {
        !matches!(self, Clock::Realtime { .. })
    }
}

/// Configuration of a scanner and its loop.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanConfig {
    /// Scan period in plant time (s), e.g. 0.010.
    pub plant_cycle_s: f64,
    /// The device's integration step (s); lockstep writes `plant_cycle_s / device_step_s`
    /// steps per scan, which must be a whole number in 1..=65535.
    pub device_step_s: f64,
    /// The clock.
    pub clock: Clock,
    /// Run length in plant time (s); None = until stopped.
    pub duration_s: Option<f64>,
    /// Episode length in plant time (s), 15 in the paper.
    pub episode_s: f64,
    /// Episode records kept in the report (allocated up front; later ones are only totalled).
    pub max_episode_records: usize,
    /// Control program settings.
    pub control: ControlConfig,
    /// Wake-up strategy.
    pub wake: WakeStrategy,
    /// Overrun policy.
    pub overrun: OverrunPolicy,
    /// Real-time settings of the scan thread.
    pub realtime: RtConfig,
}

impl Default for ScanConfig {
    fn default() -> Self {
        ScanConfig {
            plant_cycle_s: 0.010,
            device_step_s: 0.010,
            clock: Clock::Lockstep { speed: 1.0 },
            duration_s: None,
            episode_s: 15.0,
            max_episode_records: 100_000,
            control: ControlConfig::default(),
            wake: WakeStrategy::AbsoluteSleep,
            overrun: OverrunPolicy::Skip,
            realtime: RtConfig::default(),
        }
    }
}

/// Why a scanner could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// The map lacks a signal the control program needs, or has it with another kind.
    #[error(transparent)]
    Signals(#[from] BindError),
    /// The request plan could not be built.
    #[error("{file}: {source}")]
    Plan {
        /// The map's file.
        file: String,
        /// The plan's error.
        source: PlanError,
    },
    /// A configuration value is unusable.
    #[error("scan configuration: {0}")]
    Config(String),
    /// The controller's setting reads an optional signal the map does not have.
    #[error(
        "{file}: controller `{controller}` as configured reads signal \"{signal}\" (optional), which the map does not have; map it or choose a setting that does without it"
    )]
    ControllerNeeds {
        /// The map's file.
        file: String,
        /// The controller ([`Controller::name`]).
        controller: &'static str,
        /// The signal it needs.
        signal: &'static str,
    },
}

/// Why [`Scanner::attach_snapshot`] refused a snapshot: it was made for another map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "snapshot made for a map of {snapshot_signals} signals and {snapshot_devices} devices; this scanner's map has {signals} signals and {devices} devices"
)]
pub struct SnapshotMismatch {
    /// The snapshot's signal cells.
    pub snapshot_signals: usize,
    /// The snapshot's device cells.
    pub snapshot_devices: usize,
    /// The scanner's signals.
    pub signals: usize,
    /// The scanner's devices.
    pub devices: usize,
}

/// The scanner's side of an attached [`Snapshot`]: its buffers, allocated when attached.
#[derive(Debug)]
struct Publisher {
    snapshot: Arc<Snapshot>,
    devices: Vec<DeviceLive>,
    /// Lateness p50, p99, max (µs), recomputed every [`LATENESS_EVERY_SCANS`] scans.
    lateness_us: [f64; 3],
}

/// What one scan did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanOutcome {
    /// The commands written (post-interlock).
    pub commands: Commands,
    /// Plant time of the scan (s).
    pub plant_time_s: f64,
    /// The read exchange failed for lack of communication.
    pub comm_lost: bool,
    /// Every input was good.
    pub inputs_good: bool,
    /// An episode that ended at this scan.
    pub episode: Option<EpisodeRecord>,
}

/// Run-level counters kept by the scanner.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct RunCounters {
    scans: u64,
    requests: u64,
    comm_lost_cycles: u64,
    unwritten_scans: u64,
    good_scans: u64,
    failed_request_scans: u64,
    unconfirmed_steps: u64,
    last_error: Option<TransportError>,
}

/// The soft-PLC: image, control program, episode accounting and statistics of one map.
#[derive(Debug)]
pub struct Scanner<C> {
    image: Image,
    binding: Binding,
    counter_check: CounterCheck,
    fallback: Fallback,
    /// The step register, written before each read by a clock that steps the device.
    step: Option<NumberOutput>,
    program: ControlProgram<C>,
    account: EpisodeAccount,
    /// The pumps' shares of their module meters (metering per module).
    split: ModuleSplit,
    /// The commands of the last scan: what the actuators ran by until this scan's reading.
    last_commands: Commands,
    episode_log: Vec<EpisodeRecord>,
    stats: CycleStats,
    counters: RunCounters,
    safe_state: SafeState,
    monitor: Option<Monitor>,
    /// The live snapshot, published at the end of every scan.
    snapshot: Option<Publisher>,
    heartbeat: u16,
    cycle: u64,
    /// Scans whose step write the device confirmed (stepping clocks).
    confirmed_steps: u64,
    plant_clock: PlantClockCheck,
    plant_clock_fault: Option<PlantClockFault>,
    steps_per_scan: u16,
    /// The device of the step register.
    step_device: DeviceId,
    /// Per device (map order): its name and run counters; `lost` is this scan's link.
    devices: Vec<DeviceState>,
    /// Per device: this scan's link for the monitor (allocated in `new`).
    links: Vec<DeviceLink>,
    /// Per actuator ([`Actuator::ALL`] order): the device of its command output.
    actuator_devices: [DeviceId; Actuator::COUNT],
    /// Per actuator: scans in which its command did not reach its device.
    uncommanded_scans: ActuatorCounts,
    config: ScanConfig,
}

/// One device's link in the run.
#[derive(Debug, Clone, PartialEq)]
struct DeviceState {
    name: String,
    lost: bool,
    comm_lost_scans: u64,
    failed_requests: u64,
    /// Scans in which it answered every request.
    good_scans: u64,
    /// This scan: one of its requests failed.
    failed: bool,
    /// This scan: one of its writes failed (its outputs may not hold the commands).
    write_failed: bool,
    safe_state: SafeState,
}

impl<C: Controller> Scanner<C> {
    /// A scanner for `map` around `controller`. Allocates everything the loop will need.
    pub fn new(map: &IoMap, controller: C, config: ScanConfig) -> Result<Self, ScanError> {
        if !(config.plant_cycle_s.is_finite() && config.plant_cycle_s > 0.0) {
            return Err(ScanError::Config(format!(
                "plant_cycle_s must be a positive number of seconds, got {}",
                config.plant_cycle_s
            )));
        }
        if let Clock::Realtime { speed } | Clock::Lockstep { speed } = config.clock
            && !(speed.is_finite() && speed > 0.0)
        {
            return Err(ScanError::Config(format!(
                "clock speed must be a positive number, got {speed}"
            )));
        }
        let steps_per_scan = if config.clock.steps() {
            let n = config.plant_cycle_s / config.device_step_s;
            let r = n.round();
            if !(r.is_finite() && (1.0..=65535.0).contains(&r) && (n - r).abs() < 1e-6) {
                return Err(ScanError::Config(format!(
                    "plant_cycle_s {} is not a whole number (1..=65535) of device steps of {} s",
                    config.plant_cycle_s, config.device_step_s
                )));
            }
            r as u16
        } else {
            0
        };
        let binding = Binding::bind(map, config.clock.steps())?;
        let fallback = Fallback::new(map, config.episode_s, controller.needs());
        if let Some(&signal) = controller.needs().iter().find(|n| map.signal(n).is_none()) {
            return Err(ScanError::ControllerNeeds {
                file: map.file().to_owned(),
                controller: controller.name(),
                signal,
            });
        }
        // `step` is never a cyclic output, whatever the clock: a realtime device refuses any
        // write that includes it (IllegalDataValue), which would refuse the heartbeat and the
        // setpoint written in the same request. Only a stepping scan writes it, on demand.
        let mapped_step = binding.outputs().step;
        let on_demand: &[SignalId] = match &mapped_step {
            Some(step) => &[step.id()],
            None => &[],
        };
        let image = Image::new(map, on_demand).map_err(|source| ScanError::Plan {
            file: map.file().to_owned(),
            source,
        })?;
        let program = ControlProgram::new(controller, &config.control, config.plant_cycle_s);
        let split = ModuleSplit::new(binding.metering().energy);
        let out = binding.outputs();
        let actuator_devices = Actuator::ALL.map(|a| {
            let id = match a {
                Actuator::BeltConveyor => out.belt_conveyor_speed_setpoint.id(),
                Actuator::VacuumPump1 => out.vacuum_pump_1_on.id(),
                Actuator::VibrationConveyor => out.vibration_conveyor_on.id(),
                Actuator::VacuumPump2 => out.vacuum_pump_2_on.id(),
            };
            map[id].device
        });
        Ok(Scanner {
            image,
            binding,
            counter_check: CounterCheck::new(map),
            fallback,
            step: mapped_step.filter(|_| config.clock.steps()),
            program,
            account: EpisodeAccount::new(config.episode_s, config.control.reward),
            split,
            last_commands: Commands::OFF,
            episode_log: Vec::with_capacity(config.max_episode_records),
            stats: CycleStats::new(),
            counters: RunCounters::default(),
            safe_state: SafeState::NotWritten,
            monitor: None,
            snapshot: None,
            heartbeat: 0,
            cycle: 0,
            confirmed_steps: 0,
            plant_clock: PlantClockCheck::new(config.plant_cycle_s),
            plant_clock_fault: None,
            steps_per_scan,
            step_device: mapped_step.map_or(DeviceId::FIRST, |s| map[s.id()].device),
            devices: map
                .devices()
                .iter()
                .map(|d| DeviceState {
                    name: d.name.clone(),
                    lost: false,
                    comm_lost_scans: 0,
                    failed_requests: 0,
                    good_scans: 0,
                    failed: false,
                    write_failed: false,
                    safe_state: SafeState::NotWritten,
                })
                .collect(),
            links: vec![DeviceLink::default(); map.devices().len()],
            actuator_devices,
            uncommanded_scans: ActuatorCounts::default(),
            config,
        })
    }

    /// One scan at the current cycle (no waiting): lockstep step, read, decode, control
    /// program, interlocks, write outputs and heartbeat, statistics. `woke_ns` is the scan's
    /// start on CLOCK_MONOTONIC (for the execution-time statistics).
    ///
    /// Outputs that cannot be encoded are not written at all (nor is the step): the
    /// heartbeat then stops and the device's watchdog acts; such scans are counted in
    /// [`RunReport::unwritten_scans`]. Binding the map rules this out.
    pub fn scan<T: Transport + ?Sized>(&mut self, transport: &mut T, woke_ns: u64) -> ScanOutcome {
        self.scan_devices(&mut [transport], woke_ns)
    }

    /// [`Scanner::scan`] over a map's devices: `transports[i]` is the transport of the
    /// map's device `i` (a device without one is lost: its inputs CommLost). Each device's
    /// requests go to its own transport; a device whose link is lost marks only its own
    /// inputs not good, so only the actuators whose inputs depend on it are interlocked off
    /// (the per-actuator `*_input_not_good` interlocks) while the rest of the plant runs.
    /// Every input is distrusted ([`crate::process::ProcessInputs::distrust`]) only when
    /// every device is lost, as on a single device's loss. [`ScanOutcome::comm_lost`] is
    /// true when any device is lost; each device's lost scans are in
    /// [`RunReport::devices`].
    pub fn scan_devices<T: Transport + ?Sized>(
        &mut self,
        transports: &mut [&mut T],
        woke_ns: u64,
    ) -> ScanOutcome {
        let now_s = self.plant_time_s();
        // The scan's first failed request, for the events.
        let mut failure: Option<RequestFailure> = None;
        for link in &mut self.links {
            link.failure = None;
        }
        // 2. (lockstep) advance the plant, then read the inputs.
        if let Some(step) = self.step {
            match step.set(&mut self.image, f64::from(self.steps_per_scan)) {
                Ok(_) => {
                    self.counters.requests += 1;
                    let result = match transports.get_mut(self.step_device.index()) {
                        Some(t) => self.image.write_on_demand(&mut **t, step.id(), woke_ns),
                        None => Err(TransportError::Disconnected {
                            function: crate::transport::FunctionCode::WriteMultipleRegisters,
                        }),
                    };
                    match result {
                        Ok(()) => self.confirmed_steps += 1,
                        Err(e) => {
                            self.counters.unconfirmed_steps += 1;
                            self.counters.last_error = Some(e);
                            let step_failure = failed(Phase::Step, 0, Some(e));
                            failure = failure.or(step_failure);
                            if let Some(link) = self.links.get_mut(self.step_device.index()) {
                                link.failure = step_failure;
                            }
                        }
                    }
                }
                Err(_) => {
                    self.counters.unconfirmed_steps += 1;
                    self.counters.unwritten_scans += 1;
                }
            }
        }
        for (d, state) in self.devices.iter_mut().enumerate() {
            let Some(device) = DeviceId::from_index(d) else {
                continue; // a validated map has at most MAX_DEVICES devices
            };
            state.write_failed = false;
            let Some(transport) = transports.get_mut(d) else {
                self.image.lose_device(device);
                state.lost = true;
                state.failed = true;
                continue;
            };
            let read = self.image.read_device(device, &mut **transport, woke_ns);
            self.counters.requests += u64::from(read.requests);
            state.failed_requests += u64::from(read.failed);
            state.failed = read.failed > 0;
            state.lost =
                read.first_error.is_some_and(|e| e.is_comm_failure()) || !transport.is_connected();
            if let Some(e) = read.first_error {
                self.counters.last_error = Some(e);
            }
            let read_failure = failed(Phase::Read, read.first_failed, read.first_error);
            failure = failure.or(read_failure);
            if let Some(link) = self.links.get_mut(d) {
                link.failure = link.failure.or(read_failure);
            }
        }
        let comm_lost = self.devices.iter().any(|d| d.lost);
        let all_lost = self.devices.iter().all(|d| d.lost);
        let t_read = timing::now_ns();
        // 3. refuse implausible counters, decode (demoting optional signals never good),
        // 4.–5. control program and interlocks.
        let (scan, monitor) = (self.counters.scans, &mut self.monitor);
        self.counter_check.check(&mut self.image, now_s, |fault| {
            if let Some(m) = monitor {
                m.counter_implausible(scan, fault);
            }
        });
        let mut inputs = self.binding.decode(&self.image);
        // An optional signal not good for a whole episode is read as unmapped from now on.
        let demoted =
            self.fallback
                .observe(&inputs, comm_lost, scan, now_s, &mut self.binding, |d| {
                    if let Some(m) = monitor {
                        m.signal_demoted(d);
                    }
                });
        if demoted {
            inputs = self.binding.decode(&self.image);
        }
        if all_lost {
            inputs.distrust();
        }
        self.split
            .scan(now_s, &mut inputs.meters, &self.last_commands);
        let inputs_good = inputs.all_good();
        if comm_lost {
            self.plant_clock.restart();
        } else if self.step.is_some() {
            self.compare_plant_clock(inputs.device_plant_time_s);
        }
        let commands = self.program.scan(now_s, &inputs);
        self.last_commands = commands;
        let episode = self.account.scan(
            now_s,
            AccountInputs {
                meters: inputs.meters.get().as_ref(),
                volumes: *self.program.volumes(),
                device: DeviceVolumeCounters::of(&inputs),
                inputs_good: inputs_good && !comm_lost,
            },
        );
        if let Some(record) = episode {
            if self.episode_log.len() < self.episode_log.capacity() {
                self.episode_log.push(record);
            }
            self.program.controller_mut().episode_end(&record);
        }
        let t_logic = timing::now_ns();
        // 6. encode and write the outputs and the heartbeat.
        if self.set_outputs(&commands).is_ok() {
            for (d, transport) in transports.iter_mut().enumerate() {
                let Some(device) = DeviceId::from_index(d).filter(|_| d < self.devices.len())
                else {
                    continue;
                };
                let written = self.image.write_device(device, &mut **transport, woke_ns);
                self.counters.requests += u64::from(written.requests);
                if let Some(state) = self.devices.get_mut(d) {
                    state.failed_requests += u64::from(written.failed);
                    state.failed |= written.failed > 0;
                    state.write_failed = written.failed > 0;
                }
                if let Some(e) = written.first_error {
                    self.counters.last_error = Some(e);
                }
                let write_failure = failed(Phase::Write, written.first_failed, written.first_error);
                failure = failure.or(write_failure);
                if let Some(link) = self.links.get_mut(d) {
                    link.failure = link.failure.or(write_failure);
                }
            }
        } else {
            self.counters.unwritten_scans += 1;
        }
        // An actuator whose command output sits on a lost device (or one whose write
        // failed) was not commanded this scan.
        let uncommanded = self.actuator_devices.map(|device| {
            self.devices
                .get(device.index())
                .is_none_or(|d| d.lost || d.write_failed)
                .then_some(device)
        });
        for (a, device) in Actuator::ALL.into_iter().zip(uncommanded) {
            if device.is_some() {
                self.uncommanded_scans.add(a);
            }
        }
        let t_write = timing::now_ns();
        // 7. statistics.
        self.stats.read.record(t_read.saturating_sub(woke_ns));
        self.stats.logic.record(t_logic.saturating_sub(t_read));
        self.stats.write.record(t_write.saturating_sub(t_logic));
        self.stats.exec.record(t_write.saturating_sub(woke_ns));
        self.counters.scans += 1;
        self.counters.comm_lost_cycles += u64::from(comm_lost);
        for d in &mut self.devices {
            d.comm_lost_scans += u64::from(d.lost);
            d.good_scans += u64::from(!d.lost && !d.failed);
        }
        self.counters.good_scans += u64::from(inputs_good && !comm_lost);
        self.counters.failed_request_scans += u64::from(failure.is_some());
        if let Some(monitor) = &mut self.monitor {
            for ((link, state), d) in self.links.iter_mut().zip(&self.devices).zip(0..) {
                link.lost = state.lost;
                if let Some(t) = transports.get(d) {
                    link.transport = t.counters();
                    link.connect_failure = t.last_connect_failure();
                }
            }
            monitor.observe(&Observation {
                scan: self.counters.scans - 1,
                plant_time_s: now_s,
                devices: &self.links,
                failure,
                uncommanded,
                watchdog_tripped: inputs.watchdog_tripped.get(),
                trips: self.program.trips(),
                interlocks_active: self.program.interlocks_active(),
                discrepancies: self.program.discrepancies(),
                energy_kj: self.account.run().energy_kj.supply_kj(),
            });
        }
        self.publish(transports, t_write.saturating_sub(woke_ns), now_s);
        self.cycle += 1;
        ScanOutcome {
            commands,
            plant_time_s: now_s,
            comm_lost,
            inputs_good,
            episode,
        }
    }

    /// Publish the scan's state into the attached snapshot, if any (the scan's last step,
    /// after the statistics; `exec_ns` the scan's execution time, `now_s` its plant time).
    fn publish<T: Transport + ?Sized>(&mut self, transports: &[&mut T], exec_ns: u64, now_s: f64) {
        let Some(p) = &mut self.snapshot else {
            return;
        };
        let scans = self.counters.scans;
        if scans % LATENESS_EVERY_SCANS == 1 {
            let l = self.stats.lateness.summary_us();
            p.lateness_us = [l.p50, l.p99, l.max];
        }
        for ((live, state), d) in p.devices.iter_mut().zip(&self.devices).zip(0..) {
            *live = DeviceLive {
                link: if state.lost {
                    LinkState::Lost
                } else {
                    LinkState::Up
                },
                reconnects: transports.get(d).map_or(0, |t| t.counters().reconnects),
                failed_requests: state.failed_requests,
            };
        }
        let program = &self.program;
        let interlocks = InterlockId::ALL.map(|id| InterlockLive {
            active: program.interlock_active(id),
            trips: program.trips().get(id),
        });
        let [p50, p99, max] = p.lateness_us;
        p.snapshot.publish(&Publish {
            tags: self.image.tags(),
            devices: &p.devices,
            interlocks: &interlocks,
            controller: ControllerLive {
                action: *program.current_action(),
                exploration_sigma: program.controller().exploration_sigma().unwrap_or(f64::NAN),
                episode: self.account.totals().episodes,
                plant_time_s: now_s,
                energy_kj: self.account.run().energy_kj.supply_kj(),
                episode_energy_per_litre_j: self.account.running_energy_per_litre_j(),
            },
            scan: ScanLive {
                scans,
                overruns: self.stats.overruns,
                missed_cycles: self.stats.missed_cycles,
                comm_lost_cycles: self.counters.comm_lost_cycles,
                exec_last_us: exec_ns as f64 / 1000.0,
                lateness_p50_us: p50,
                lateness_p99_us: p99,
                lateness_max_us: max,
            },
        });
    }

    /// The plant time of the next scan (s): confirmed steps in a clock that steps the
    /// device, cycles otherwise.
    fn plant_time_s(&self) -> f64 {
        let steps = if self.step.is_some() {
            self.confirmed_steps
        } else {
            self.cycle
        };
        steps as f64 * self.config.plant_cycle_s
    }

    /// Compare the device's plant clock, read after this scan's step, with the confirmed
    /// steps; queue an event on a divergence and keep the fault that ends the run.
    fn compare_plant_clock(&mut self, device: crate::process::Signal<f64>) {
        let scan = self.counters.scans;
        match self.plant_clock.observe(scan, self.plant_time_s(), device) {
            ClockVerdict::Agrees | ClockVerdict::StillDiverged => {}
            ClockVerdict::Diverged(fault) => {
                if let Some(monitor) = &mut self.monitor {
                    monitor.plant_clock_diverged(fault, false);
                }
            }
            ClockVerdict::Fault(fault) => {
                if self.plant_clock_fault.is_none() {
                    self.plant_clock_fault = Some(fault);
                    if let Some(monitor) = &mut self.monitor {
                        monitor.plant_clock_diverged(fault, true);
                    }
                }
            }
        }
    }

    /// Encode `commands` and the next heartbeat into the output image.
    fn set_outputs(&mut self, commands: &Commands) -> Result<(), OutputError> {
        self.heartbeat = self.heartbeat.wrapping_add(1);
        let out = self.binding.outputs();
        let image = &mut self.image;
        out.vacuum_pump_1_on.set(image, commands.vacuum_pump_1_on)?;
        out.vibration_conveyor_on
            .set(image, commands.vibration_conveyor_on)?;
        out.vacuum_pump_2_on.set(image, commands.vacuum_pump_2_on)?;
        // A clamped setpoint is counted by the image.
        out.belt_conveyor_speed_setpoint
            .set(image, commands.belt_conveyor_rpm)?;
        out.heartbeat.set(image, f64::from(self.heartbeat))?;
        Ok(())
    }

    /// Command every output off and write once (used when the loop ends). The outcome is
    /// also kept for the report ([`RunReport::safe_state`]).
    pub fn write_safe_state<T: Transport + ?Sized>(
        &mut self,
        transport: &mut T,
        now_ns: u64,
    ) -> Result<(), SafeStateError> {
        self.write_safe_state_devices(&mut [transport], now_ns)
    }

    /// [`Scanner::write_safe_state`] to every device of the map through its transport
    /// (`transports[i]` of device `i`): confirmed only when every device confirmed it; each
    /// device's own outcome is in [`RunReport::devices`]. The first refusal is the error.
    pub fn write_safe_state_devices<T: Transport + ?Sized>(
        &mut self,
        transports: &mut [&mut T],
        now_ns: u64,
    ) -> Result<(), SafeStateError> {
        self.command_safe_state(transports, now_ns);
        match self.safe_state {
            SafeState::NotConfirmed(e) => Err(e),
            SafeState::Confirmed | SafeState::NotWritten => Ok(()),
        }
    }

    /// [`Scanner::write_safe_state_devices`], keeping the outcome only in `self.safe_state`
    /// and each device's.
    fn command_safe_state<T: Transport + ?Sized>(
        &mut self,
        transports: &mut [&mut T],
        now_ns: u64,
    ) {
        let mut request = None;
        match self.set_outputs(&Commands::OFF) {
            Err(e) => {
                for d in &mut self.devices {
                    d.safe_state = SafeState::NotConfirmed(SafeStateError::Encode(e));
                }
            }
            Ok(()) => {
                for (d, state) in self.devices.iter_mut().enumerate() {
                    let (Some(device), Some(transport)) =
                        (DeviceId::from_index(d), transports.get_mut(d))
                    else {
                        let function = crate::transport::FunctionCode::WriteMultipleCoils;
                        let e = TransportError::Disconnected { function };
                        state.safe_state = SafeState::NotConfirmed(SafeStateError::Write(e));
                        continue;
                    };
                    // The last word to a device: a link that dropped (a timeout of the last
                    // scan, a restart) is reconnected first, and a write that dropped it is
                    // tried once more on a new connection, before the state counts as not
                    // confirmed.
                    if !transport.is_connected() {
                        transport.reconnect_now();
                    }
                    let mut written = self.image.write_device(device, &mut **transport, now_ns);
                    if written.first_error.is_some() && !transport.is_connected() {
                        transport.reconnect_now();
                        written = self.image.write_device(device, &mut **transport, now_ns);
                    }
                    request = request.or(failed(
                        Phase::Write,
                        written.first_failed,
                        written.first_error,
                    ));
                    state.safe_state = match written.first_error {
                        Some(e) => SafeState::NotConfirmed(SafeStateError::Write(e)),
                        None => SafeState::Confirmed,
                    };
                }
            }
        }
        // The run's safe state: the first device's refusal, else confirmed by all.
        self.safe_state = self
            .devices
            .iter()
            .map(|d| d.safe_state)
            .find(|s| !s.is_confirmed())
            .unwrap_or(SafeState::Confirmed);
        if let Some(monitor) = &mut self.monitor {
            monitor.safe_state(self.safe_state, request);
        }
    }

    /// Attach an event monitor ([`crate::events`]): from the next scan on, every change of
    /// state is queued as an event and the live status is kept.
    pub fn attach_monitor(&mut self, monitor: Monitor) {
        self.monitor = Some(monitor);
    }

    /// Detach the monitor (dropping it closes its queue: the reader sees the end).
    pub fn detach_monitor(&mut self) -> Option<Monitor> {
        self.monitor.take()
    }

    /// Attach a live snapshot ([`crate::snapshot`]): from the next scan on, each scan ends
    /// by publishing its state into it, in every clock. Refused (and not attached) when the
    /// snapshot was made for a map with another number of signals or devices.
    pub fn attach_snapshot(&mut self, snapshot: Arc<Snapshot>) -> Result<(), SnapshotMismatch> {
        let (signals, devices) = (self.image.tags().len(), self.devices.len());
        if snapshot.signals() != signals || snapshot.devices() != devices {
            return Err(SnapshotMismatch {
                snapshot_signals: snapshot.signals(),
                snapshot_devices: snapshot.devices(),
                signals,
                devices,
            });
        }
        let l = self.stats.lateness.summary_us();
        self.snapshot = Some(Publisher {
            snapshot,
            devices: vec![
                DeviceLive {
                    link: LinkState::Unknown,
                    reconnects: 0,
                    failed_requests: 0,
                };
                devices
            ],
            lateness_us: [l.p50, l.p99, l.max],
        });
        Ok(())
    }

    /// Detach the snapshot (it keeps the last publish).
    pub fn detach_snapshot(&mut self) -> Option<Arc<Snapshot>> {
        self.snapshot.take().map(|p| p.snapshot)
    }

    /// The loop: scan on the configured clock until the duration has elapsed (in scans of
    /// `plant_cycle_s`), `stop` is set or the device's plant clock diverged past its bound
    /// ([`RunReport::plant_clock_fault`]); then write the safe state once and report (whether the device
    /// confirmed it is [`RunReport::safe_state`]).
    ///
    /// Applies the real-time settings to the calling thread first (reported in
    /// [`RunReport::realtime`]); call it from the thread that should run the scan.
    pub fn run<T: Transport + ?Sized>(
        &mut self,
        transport: &mut T,
        stop: &AtomicBool,
    ) -> RunReport {
        self.run_devices(&mut [transport], stop)
    }

    /// [`Scanner::run`] over the map's devices, `transports[i]` the transport of device `i`
    /// ([`Scanner::scan_devices`]); the safe state goes to every device.
    pub fn run_devices<T: Transport + ?Sized>(
        &mut self,
        transports: &mut [&mut T],
        stop: &AtomicBool,
    ) -> RunReport {
        let (rt, _keep_alive) = match self.config.clock {
            Clock::Virtual => (RtReport::default(), None),
            _ => timing::apply_realtime(&self.config.realtime),
        };
        let total_cycles = self
            .config
            .duration_s
            .map(|d| (d / self.config.plant_cycle_s).round().max(0.0) as u64);
        let mut ticker = match self.config.clock {
            Clock::Realtime { speed } | Clock::Lockstep { speed } => {
                let wall = Duration::from_secs_f64(self.config.plant_cycle_s / speed);
                Some(Ticker::new(wall, self.config.wake, self.config.overrun))
            }
            Clock::Virtual => None,
        };
        let realtime = matches!(self.config.clock, Clock::Realtime { .. });
        loop {
            if stop.load(Ordering::Relaxed)
                || total_cycles.is_some_and(|n| self.cycle >= n)
                || self.plant_clock_fault.is_some()
            {
                break;
            }
            let woke = match ticker.as_mut() {
                Some(t) => {
                    let tick = t.wait();
                    self.stats.lateness.record(tick.lateness_ns);
                    self.stats.overruns += u64::from(tick.overrun);
                    self.stats.missed_cycles += tick.missed;
                    if realtime {
                        self.cycle += tick.missed;
                    }
                    tick.woke_ns
                }
                None => timing::now_ns(),
            };
            self.scan_devices(transports, woke);
        }
        self.command_safe_state(transports, timing::now_ns());
        self.report_devices(transports, rt)
    }

    /// The report so far.
    pub fn report<T: Transport + ?Sized>(&self, transport: &T, realtime: RtReport) -> RunReport {
        let counters = transport.counters();
        self.report_with(
            counters,
            transport.last_connect_failure(),
            &[counters.reconnects],
            realtime,
        )
    }

    /// The report so far of a run over several devices (`transports[i]` of device `i`).
    pub fn report_devices<T: Transport + ?Sized>(
        &self,
        transports: &[&mut T],
        realtime: RtReport,
    ) -> RunReport {
        let (counters, connect_failure) = combined(transports);
        let reconnects: Vec<u64> = transports.iter().map(|t| t.counters().reconnects).collect();
        self.report_with(counters, connect_failure, &reconnects, realtime)
    }

    /// The report from the transports' summed counters and each device's reconnects.
    fn report_with(
        &self,
        transport: crate::transport::TransportCounters,
        last_connect_failure: Option<crate::transport::ConnectFailure>,
        reconnects: &[u64],
        realtime: RtReport,
    ) -> RunReport {
        let scans = self.counters.scans.max(1) as f64;
        let l = self.stats.lateness.summary_us();
        let e = self.stats.exec.summary_us();
        let episodes = self.account.totals();
        let run = self.account.run();
        let volumes = self.account.run_volumes();
        RunReport {
            controller: self.program.controller().name(),
            clock: self.config.clock.name(),
            cycle_ms: self.config.plant_cycle_s * 1000.0,
            plant_time_s: self.plant_time_s(),
            cycles: self.counters.scans,
            overruns: self.stats.overruns,
            missed_cycles: self.stats.missed_cycles,
            lateness_us: LatenessUs {
                p50: l.p50,
                p99: l.p99,
                p999: l.p999,
                max: l.max,
            },
            exec_us: ExecUs {
                p50: e.p50,
                p99: e.p99,
                max: e.max,
            },
            read_us: self.stats.read.summary_us(),
            logic_us: self.stats.logic.summary_us(),
            write_us: self.stats.write.summary_us(),
            requests_per_cycle: self.counters.requests as f64 / scans,
            comm_lost_cycles: self.counters.comm_lost_cycles,
            reconnects: transport.reconnects,
            failed_requests: self.image.counters().failed_requests,
            failures: self.image.counters().failures,
            connect_failures: transport.connect_failures,
            last_connect_failure,
            good_scans: self.counters.good_scans,
            failed_request_scans: self.counters.failed_request_scans,
            events_dropped: self.monitor.as_ref().map_or(0, Monitor::dropped),
            unwritten_scans: self.counters.unwritten_scans,
            unconfirmed_steps: self.counters.unconfirmed_steps,
            plant_clock_max_divergence_s: self.plant_clock.max_divergence_s(),
            plant_clock_fault: self.plant_clock_fault,
            pump_cycles: *self.program.pump_cycle_totals(),
            interlock_trips: *self.program.trips(),
            interlock_trips_total: self.program.trips().total(),
            discrepancy_alarms: *self.program.discrepancies().counts(),
            uncommanded_scans: self.uncommanded_scans,
            energy_kj: run.energy_kj.supply_kj(),
            energy_by_actuator_kj: run.energy_kj,
            energy_total_kj: run.energy_total_kj,
            energy_metered_kj: run.energy_metered_kj,
            metering: self.binding.metering(),
            split_blind_intervals: self.split.shares().blind,
            volume_l: volumes.delivered_l,
            spill_l: volumes.spilled_l,
            shortfall_l: volumes.shortfall_l,
            overflow_events: volumes.overflow_events,
            overflow_risks: volumes.overflow_risks,
            device: self.account.run_device().copied(),
            episodes: episodes.episodes,
            good_episodes: episodes.good_episodes,
            episode_reward_sum: episodes.reward,
            episode_records: self.episode_log.clone(),
            safe_state: self.safe_state,
            counter_faults: self.counter_check.faults(),
            demoted_signals: self.fallback.demoted(),
            devices: self
                .devices
                .iter()
                .enumerate()
                .map(|(i, d)| DeviceReport {
                    name: d.name.clone(),
                    comm_lost_scans: d.comm_lost_scans,
                    failed_requests: d.failed_requests,
                    reconnects: reconnects.get(i).copied().unwrap_or(0),
                    good_scans: d.good_scans,
                    safe_state: d.safe_state,
                })
                .collect(),
            realtime,
        }
    }

    /// Whether the device confirmed the safe state ([`Scanner::write_safe_state`]).
    pub fn safe_state(&self) -> SafeState {
        self.safe_state
    }

    /// Cycle statistics so far.
    pub fn stats(&self) -> &CycleStats {
        &self.stats
    }

    /// The control program.
    pub fn program(&self) -> &ControlProgram<C> {
        &self.program
    }

    /// The controller, mutably (between scans: e.g. to persist a learner's weights).
    pub fn controller_mut(&mut self) -> &mut C {
        self.program.controller_mut()
    }

    /// The I/O image.
    pub fn image(&self) -> &Image {
        &self.image
    }

    /// Scans done.
    pub fn scans(&self) -> u64 {
        self.counters.scans
    }

    /// The cycle counter (scans plus deadlines skipped in realtime).
    pub fn cycle(&self) -> u64 {
        self.cycle
    }

    /// The last transport error seen, if any.
    pub fn last_error(&self) -> Option<TransportError> {
        self.counters.last_error
    }

    /// Episodes recorded (up to the configured capacity).
    pub fn episode_records(&self) -> &[EpisodeRecord] {
        &self.episode_log
    }
}

/// A request failure of `phase`, if `error` is one.
fn failed(phase: Phase, index: u16, error: Option<TransportError>) -> Option<RequestFailure> {
    error.map(|error| RequestFailure {
        phase,
        index,
        error,
    })
}

/// Build a scanner and run it: the entry point for `ecoscan run`.
pub fn run<C: Controller, T: Transport + ?Sized>(
    map: &IoMap,
    controller: C,
    transport: &mut T,
    config: ScanConfig,
    stop: &AtomicBool,
) -> Result<RunReport, ScanError> {
    let mut scanner = Scanner::new(map, controller, config)?;
    Ok(scanner.run(transport, stop))
}
