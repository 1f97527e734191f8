//! Interlocks against a controller that decides at random: with every interlock on, zero
//! litres are spilled; with them off, the same random actions spill (so the test can fail).
//!
//! In-process co-simulation ([`InProcess`], [`Clock::Virtual`]): the scan, the decoding, the
//! control program and the interlocks are the ones of `ecoscan run`; only the transport is
//! in memory. Spill is read from the plant's own meters (exact, not the mL register).
//!
//! CI runs 10⁵ scans (10 ms scans, 1000 s of plant time). The full 10⁶ scans:
//! `cargo test --release --test faults_interlocks -- --ignored`

mod common;

use common::SplitMix;
use std::sync::atomic::AtomicBool;

use ecoscan::cosim::InProcess;
use plant_sim::device::{ClockMode, Device, DeviceConfig};
use plant_sim::scenario::Scenario;
use runtime::control::{Action, Controller, InterlockId, PeriodOutcome, ProcessInputs};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, RunReport, ScanConfig};

/// A new random action every decision period, including out-of-range and non-finite ones
/// (the control program sanitises them; the interlocks must hold whatever comes).
struct RandomActions(SplitMix);

impl Controller for RandomActions {
    fn name(&self) -> &'static str {
        "random"
    }
    fn decide(&mut self, _: &ProcessInputs, _: f64, _: Option<&PeriodOutcome>) -> Action {
        let r = &mut self.0;
        let priming = |r: &mut SplitMix| match r.next() % 8 {
            0 => 0.0,
            1 => f64::NAN,
            2 => 1e9,
            _ => 12.0 * r.unit(),
        };
        let vacuum_pump_1_priming_s = priming(r);
        let vacuum_pump_2_priming_s = priming(r);
        let belt_conveyor_rpm = match r.next() % 6 {
            0 => 0.0,
            1 => f64::INFINITY,
            _ => 2000.0 * r.unit(),
        };
        Action {
            vacuum_pump_1_priming_s,
            vacuum_pump_2_priming_s,
            belt_conveyor_rpm,
            vibration_conveyor_on: !r.next().is_multiple_of(4),
        }
    }
}

fn map() -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml");
    IoMap::load(path, required_signals(true)).expect("the repository's io_map.toml is valid")
}

/// `scans` scans of 10 ms; returns the report and the plant's exact spill (L).
fn run(scans: u64, interlocks: bool, seed: u64) -> (RunReport, f64) {
    let mut config = ScanConfig {
        clock: Clock::Virtual,
        duration_s: Some(scans as f64 * 0.010),
        ..ScanConfig::default()
    };
    config.control.interlocks.enabled = interlocks;
    let device = Device::new(
        &Scenario::nominal(),
        DeviceConfig::for_clock(ClockMode::Lockstep),
    );
    let mut transport = InProcess::new(device);
    let report = runtime::scan::run(
        &map(),
        RandomActions(SplitMix(seed)),
        &mut transport,
        config,
        &AtomicBool::new(false),
    )
    .expect("scanner builds");
    let spilled = transport.device().plant().meters().spilled_total_l();
    assert_eq!(report.cycles, scans);
    (report, spilled)
}

fn interlocks_hold(scans: u64, seeds: &[u64]) {
    for &seed in seeds {
        let (on, spilled_on) = run(scans, true, seed);
        assert_eq!(spilled_on, 0.0, "seed {seed}: spilled with interlocks on");
        assert_eq!(on.spill_l, 0.0, "seed {seed}: the spill meter moved");
        // The random actions drove the plant into the interlocks (else "no spill" is empty).
        let t = on.interlock_trips;
        let distinct = InterlockId::ALL.iter().filter(|&&id| t.get(id) > 0).count();
        assert!(distinct >= 2 && t.total() >= 100, "seed {seed}: {t:?}");
        assert!(on.volume_l > 0.0, "seed {seed}: nothing delivered");

        let (off, spilled_off) = run(scans, false, seed);
        assert!(
            spilled_off > 1.0,
            "seed {seed}: only {spilled_off} L spilled with interlocks off"
        );
        assert_eq!(off.interlock_trips_total, 0);
        eprintln!(
            "seed {seed}, {scans} scans: interlocks on: 0 L spilled, {} trips, {:.1} L delivered; \
             off: {spilled_off:.1} L spilled",
            t.total(),
            on.volume_l
        );
    }
}

#[test]
fn random_actions_spill_nothing_with_interlocks_and_spill_without() {
    interlocks_hold(100_000, &[1, 2]);
}

/// The full run: 10⁶ scans (10⁴ s of plant time) per seed.
/// `cargo test --release --test faults_interlocks -- --ignored`
#[test]
#[ignore = "long: 10^6 scans; run with --release -- --ignored"]
fn a_million_random_scans_spill_nothing_with_interlocks() {
    interlocks_hold(1_000_000, &[1, 2, 3]);
}
