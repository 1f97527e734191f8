//! Plant time in a run that steps the device ([`runtime::scan`]): it counts only the steps
//! the device confirmed, the device's own plant clock is compared with it, a divergence is
//! an event and, past its bound, the end of the run with a problem that says why; and the
//! clock a device runs is read from its status word at start ([`device_clock`]).
//!
//! On a stepping device made of the in-memory register bank of the default map: each
//! confirmed step write advances its `plant_time` register by the steps written (or by a
//! fraction of them, for a device whose clock runs slow), and it refuses chosen step writes
//! with an exception.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use runtime::control::{Rule, RuleConfig};
use runtime::events::{self, Event, LiveStatus, Monitor, Received, RunProblem};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{
    Clock, ClockMismatch, DeviceClock, STATUS_LOCKSTEP_BIT, ScanConfig, Scanner, check_clock,
    device_clock,
};
use runtime::transport::{
    BitTable, ExceptionCode, FunctionCode, Link, MemoryBank, RegisterTable, Transport,
    TransportCounters, TransportError,
};

fn map() -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    IoMap::load(&path, required_signals(true)).unwrap_or_else(|e| panic!("io_map.toml: {e}"))
}

/// The address of a register signal of the default map.
fn address(map: &IoMap, name: &str) -> u16 {
    let id = map
        .signal(name)
        .unwrap_or_else(|| panic!("the default map has {name}"));
    map[id].address
}

/// A device that steps: the bank of the default map with a plant clock of 10 ms steps.
struct SteppingDevice {
    bank: MemoryBank,
    step: u16,
    plant_time: usize,
    /// Device milliseconds per step written (10 for a device that keeps up).
    ms_per_step: u32,
    /// Step writes seen, and which of them (by index) are refused.
    step_writes: u64,
    refuse: fn(u64) -> bool,
    plant_time_ms: u32,
}

impl SteppingDevice {
    fn new(map: &IoMap, ms_per_step: u32, refuse: fn(u64) -> bool) -> Self {
        SteppingDevice {
            bank: MemoryBank::for_map(map),
            step: address(map, "step"),
            plant_time: usize::from(address(map, "plant_time")),
            ms_per_step,
            step_writes: 0,
            refuse,
            plant_time_ms: 0,
        }
    }
}

impl Transport for SteppingDevice {
    fn read_bits(
        &mut self,
        table: BitTable,
        address: u16,
        out: &mut [bool],
    ) -> Result<(), TransportError> {
        self.bank.read_bits(table, address, out)
    }

    fn read_registers(
        &mut self,
        table: RegisterTable,
        address: u16,
        out: &mut [u16],
    ) -> Result<(), TransportError> {
        // The default map's plant_time is a big-endian u32 of ms.
        let words = self.bank.input_registers_mut();
        words[self.plant_time] = (self.plant_time_ms >> 16) as u16;
        words[self.plant_time + 1] = self.plant_time_ms as u16;
        self.bank.read_registers(table, address, out)
    }

    fn write_coils(&mut self, address: u16, values: &[bool]) -> Result<(), TransportError> {
        self.bank.write_coils(address, values)
    }

    fn write_registers(&mut self, address: u16, values: &[u16]) -> Result<(), TransportError> {
        if address == self.step && values.len() == 1 {
            let n = self.step_writes;
            self.step_writes += 1;
            if (self.refuse)(n) {
                return Err(TransportError::Exception {
                    function: FunctionCode::WriteMultipleRegisters,
                    code: ExceptionCode::ServerDeviceBusy,
                });
            }
            self.plant_time_ms += u32::from(values[0]) * self.ms_per_step;
            return Ok(());
        }
        self.bank.write_registers(address, values)
    }

    fn is_connected(&self) -> bool {
        self.bank.is_connected()
    }

    fn poll_reconnect(&mut self, now_ns: u64) -> Link {
        self.bank.poll_reconnect(now_ns)
    }

    fn counters(&self) -> TransportCounters {
        self.bank.counters()
    }
}

fn config(duration_s: f64) -> ScanConfig {
    ScanConfig {
        clock: Clock::Virtual,
        duration_s: Some(duration_s),
        ..ScanConfig::default()
    }
}

fn drain(rx: &events::EventReceiver) -> Vec<Event> {
    let mut out = Vec::new();
    while let Received::Event(e) = rx.next(Duration::ZERO) {
        out.push(e);
    }
    out
}

#[test]
fn plant_time_counts_only_the_steps_the_device_confirmed() {
    let map = map();
    // Every fourth step write is refused: 100 of 400 scans did not advance the plant.
    let mut device = SteppingDevice::new(&map, 10, |n| n % 4 == 3);
    let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config(4.0))
        .unwrap_or_else(|e| panic!("{e}"));
    let (tx, rx) = events::channel(64);
    s.attach_monitor(Monitor::new(tx, Arc::new(LiveStatus::default())));
    let r = s.run(&mut device, &AtomicBool::new(false));
    assert_eq!(r.cycles, 400, "the run's length counts scans");
    assert_eq!(r.unconfirmed_steps, 100);
    assert!((r.plant_time_s - 3.0).abs() < 1e-9, "{}", r.plant_time_s);
    // The device's clock agrees with the confirmed steps: no divergence, no clock event.
    assert!(r.plant_clock_max_divergence_s < 1e-6, "{r:?}");
    assert_eq!(r.plant_clock_fault, None);
    assert!(
        !drain(&rx)
            .iter()
            .any(|e| matches!(e, Event::PlantClockDiverged { .. }))
    );
    assert!(
        !r.problems()
            .iter()
            .any(|p| matches!(p, RunProblem::PlantClockDiverged(_)))
    );
}

#[test]
fn a_device_clock_that_runs_slow_is_an_event_then_ends_the_run() {
    let map = map();
    // The device confirms every step but advances its clock 9 ms per 10 ms step: 10 % slow.
    let mut device = SteppingDevice::new(&map, 9, |_| false);
    let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config(60.0))
        .unwrap_or_else(|e| panic!("{e}"));
    let (tx, rx) = events::channel(64);
    s.attach_monitor(Monitor::new(tx, Arc::new(LiveStatus::default())));
    let r = s.run(&mut device, &AtomicBool::new(false));
    // The bound is 1 s until 100 s of plant time: passed after about 10 s, not 60.
    let fault = r.plant_clock_fault.expect("the divergence ended the run");
    assert!(r.cycles < 1200, "{}", r.cycles);
    assert!(
        fault.divergence_s < -1.0 && fault.bound_s == 1.0,
        "{fault:?}"
    );
    assert!((fault.confirmed_s - 10.0).abs() < 0.2, "{fault:?}");
    let clock_events: Vec<bool> = drain(&rx)
        .iter()
        .filter_map(|e| match e {
            Event::PlantClockDiverged { fatal, .. } => Some(*fatal),
            _ => None,
        })
        .collect();
    assert_eq!(
        clock_events,
        [false, true],
        "first the warning, then the end"
    );
    let problems = r.problems();
    let text: Vec<String> = problems.iter().map(ToString::to_string).collect();
    assert!(
        problems.contains(&RunProblem::PlantClockDiverged(fault)),
        "{text:?}"
    );
    assert!(
        text.iter()
            .any(|t| t.contains("the device's plant clock diverged from the steps it confirmed")),
        "{text:?}"
    );
    // The safe state is still written when the run ends this way.
    assert!(r.safe_state.is_confirmed());
}

#[test]
fn a_restarted_device_clock_is_a_new_origin_not_a_divergence() {
    let map = map();
    let mut device = SteppingDevice::new(&map, 10, |_| false);
    device.plant_time_ms = 500_000;
    let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config(1.0))
        .unwrap_or_else(|e| panic!("{e}"));
    for _ in 0..50 {
        s.scan(&mut device, 0);
    }
    // The device restarts with its clock at 0 (once without, once with a lost link).
    device.plant_time_ms = 0;
    for _ in 0..50 {
        s.scan(&mut device, 0);
    }
    device.plant_time_ms = 0;
    device.bank.set_connected(false);
    s.scan(&mut device, 0);
    device.bank.set_connected(true);
    for _ in 0..100 {
        s.scan(&mut device, 0);
    }
    let r = s.report(&device, Default::default());
    assert_eq!(r.plant_clock_fault, None, "{r:?}");
    assert!(r.plant_clock_max_divergence_s < 1e-6, "{r:?}");
}

#[test]
fn the_status_word_says_which_clock_the_device_runs() {
    let map = map();
    let status = usize::from(address(&map, "status"));
    let mut bank = MemoryBank::for_map(&map);
    let lockstep = Clock::Lockstep { speed: 1.0 };
    let realtime = Clock::Realtime { speed: 1.0 };

    let own = device_clock(&map, &mut bank, 0).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(own, DeviceClock::Own);
    assert!(!own.auto_steps());
    assert_eq!(
        check_clock(lockstep, own),
        Err(ClockMismatch::DeviceRunsOwnClock)
    );
    assert_eq!(ClockMismatch::DeviceRunsOwnClock.wanted(), "realtime");
    assert_eq!(check_clock(realtime, own), Ok(()));

    bank.input_registers_mut()[status] = 1 << STATUS_LOCKSTEP_BIT;
    let steps = device_clock(&map, &mut bank, 0).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(steps, DeviceClock::Steps);
    assert!(steps.auto_steps());
    assert_eq!(
        check_clock(realtime, steps),
        Err(ClockMismatch::DeviceSteps)
    );
    assert_eq!(ClockMismatch::DeviceSteps.wanted(), "lockstep");
    assert_eq!(check_clock(Clock::Virtual, steps), Ok(()));

    // Unreadable: any clock is let through; auto falls back on the map's `step` signal.
    bank.set_connected(false);
    let unknown = device_clock(&map, &mut bank, 0).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        matches!(
            unknown,
            DeviceClock::Unknown {
                map_has_step: true,
                ..
            }
        ),
        "{unknown:?}"
    );
    assert!(unknown.auto_steps());
    assert_eq!(check_clock(realtime, unknown), Ok(()));
    assert_eq!(check_clock(lockstep, unknown), Ok(()));

    // No status word in the map (a real plant, the testbed maps): the device does not say;
    // auto runs realtime, an explicit clock is taken as asked.
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/testbed_map.toml"),
    )
    .expect("the testbed map");
    let testbed = IoMap::parse("testbed_map.toml", &text, &[]).expect("valid");
    let mut bank = MemoryBank::for_map(&testbed);
    let silent = device_clock(&testbed, &mut bank, 0).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(silent, DeviceClock::NotSaid);
    assert!(!silent.auto_steps());
    assert_eq!(check_clock(realtime, silent), Ok(()));
    assert_eq!(check_clock(lockstep, silent), Ok(()));
}
