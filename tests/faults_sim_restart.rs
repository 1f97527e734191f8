//! The simulator process killed (SIGKILL) and restarted on the same port, again and again,
//! during one run of one scanner over Modbus TCP (lockstep clock, the repository's
//! io_map.toml with the tests' relaxed request timeout, the `rule` controller wrapped in a counter of good / not-good periods).
//!
//! After each kill: every scan's commanded outputs are all off from the first scan that
//! sees the loss (the bound is 2 scans), the interlocks count the loss, and the scan keeps
//! going. After each restart: the scanner reconnects within the reconnect cap (plus one
//! scan), measured on the scan's own clock, and good scans and good decision periods resume.
//! No decision period that contains a lost scan is reported to the controller as good.
//!
//! The scan's clock is virtual (10 ms per scan, passed to [`Scanner::scan`]): the backoff is
//! measured in it, so the bound does not depend on the machine's load. The kills and
//! restarts are real processes on a real port.
//!
//! CI: 10 restarts. The full 100:
//! `cargo test --release --test faults_sim_restart -- --ignored`

mod common;

use std::time::Duration;

use common::{SimProcess, relaxed_map_path};
use runtime::control::{
    Action, Commands, Controller, PeriodOutcome, PlantConstants, ProcessInputs, Rule, RuleConfig,
};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, ScanConfig, Scanner};
use runtime::transport::{ModbusTcp, TcpConfig, Transport};

const CYCLE_NS: u64 = 10_000_000;
const RECONNECT_BASE: Duration = Duration::from_millis(10);
const RECONNECT_CAP: Duration = Duration::from_millis(100);

/// `rule`, plus a log of what each closed decision period was reported as.
struct Counting {
    inner: Rule,
    /// (end of the period in plant time, its length, reported good)
    periods: Vec<(f64, f64, bool)>,
}

impl Controller for Counting {
    fn name(&self) -> &'static str {
        "counting-rule"
    }
    fn decide(
        &mut self,
        inputs: &ProcessInputs,
        now_s: f64,
        previous: Option<&PeriodOutcome>,
    ) -> Action {
        if let Some(p) = previous {
            self.periods.push((now_s, p.period_s, p.inputs_good));
        }
        self.inner.decide(inputs, now_s, previous)
    }
}

fn all_off(c: &Commands) -> bool {
    c.belt_conveyor_rpm == 0.0
        && !c.vibration_conveyor_on
        && !c.vacuum_pump_1_on
        && !c.vacuum_pump_2_on
}

/// SplitMix64 for the phase lengths.
fn next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn kill_and_restart(restarts: u32, seed: u64) {
    let mut rng = seed;
    let mut sim = SimProcess::lockstep(&[]);
    let bind = format!("127.0.0.1:{}", sim.addr.port());
    // The relaxed map: an answer slower than the shipped timeout on a busy machine would be
    // a comm loss that is not one of the test's.
    let mut map = IoMap::load(relaxed_map_path(), required_signals(true)).expect("repository map");
    map.set_device_addr(sim.addr);
    let config = ScanConfig {
        clock: Clock::Lockstep { speed: 1.0 },
        ..ScanConfig::default()
    };
    let controller = Counting {
        inner: Rule::new(RuleConfig::from_plant(&PlantConstants::default())),
        periods: Vec::with_capacity(100_000),
    };
    let mut scanner = Scanner::new(&map, controller, config).expect("scanner");
    let mut tcp = TcpConfig::from_device(map.device());
    tcp.reconnect_base = RECONNECT_BASE;
    tcp.reconnect_cap = RECONNECT_CAP;
    let mut transport = ModbusTcp::new(tcp).expect("client runtime");

    let mut now_ns = 1u64;
    let mut lost_scan_times: Vec<f64> = Vec::new();
    let mut worst_reconnect_ns = 0u64;
    let mut worst_safe_after = 0u32;
    let mut lost_scans = 0u64;
    let mut good_before_kill = Vec::new();
    let mut losses_tripped = 0u32;
    for restart in 0..restarts {
        // Run: long enough (> 2 decision periods of 50 scans) to hold a whole good period.
        let good_scans = 110 + next(&mut rng) % 60;
        let mut good = 0;
        for _ in 0..good_scans {
            let o = scanner.scan(&mut transport, now_ns);
            now_ns += CYCLE_NS;
            if o.inputs_good {
                good += 1;
            } else {
                lost_scan_times.push(o.plant_time_s);
            }
        }
        assert!(good >= 100, "restart {restart}: only {good} good scans");
        let periods = scanner.program().controller().periods.len();
        good_before_kill.push(scanner.program().controller().periods[periods - 1].2);

        // Loss: SIGKILL; the scan goes on against a dead port.
        let trips_before = scanner.program().trips().total();
        sim.kill();
        let down_scans = 3 + next(&mut rng) % 20;
        let mut safe_after = None;
        for n in 1..=down_scans {
            let o = scanner.scan(&mut transport, now_ns);
            now_ns += CYCLE_NS;
            lost_scans += 1;
            assert!(
                !o.inputs_good,
                "restart {restart}: good scan with the device dead"
            );
            lost_scan_times.push(o.plant_time_s);
            if safe_after.is_none() && all_off(&o.commands) {
                safe_after = Some(n as u32);
            }
            if let Some(first) = safe_after {
                assert!(
                    all_off(&o.commands),
                    "restart {restart}, scan {n} after the loss (safe since {first}): {:?}",
                    o.commands
                );
            }
        }
        let safe_after = safe_after.expect("outputs never went to the safe state");
        assert!(
            safe_after <= 2,
            "restart {restart}: safe after {safe_after} scans"
        );
        worst_safe_after = worst_safe_after.max(safe_after);
        // A trip is counted when an interlock overrides a command the sequence wants, so a
        // loss while everything happened to be off counts none.
        losses_tripped += u32::from(scanner.program().trips().total() > trips_before);

        // Restart on the same port; `spawn_at` returns once the listener is bound.
        sim = SimProcess::spawn_at(&bind, &["--clock", "lockstep"]);
        assert_eq!(sim.addr.to_string(), bind);
        let restarted_ns = now_ns;
        let limit_ns = restarted_ns + RECONNECT_CAP.as_nanos() as u64 + 2 * CYCLE_NS;
        loop {
            let o = scanner.scan(&mut transport, now_ns);
            now_ns += CYCLE_NS;
            if o.inputs_good {
                break;
            }
            lost_scans += 1;
            lost_scan_times.push(o.plant_time_s);
            assert!(
                now_ns <= limit_ns,
                "restart {restart}: not reconnected within the cap ({} ms)",
                (now_ns - restarted_ns) / 1_000_000
            );
        }
        worst_reconnect_ns = worst_reconnect_ns.max(now_ns - restarted_ns);
    }
    // Learning resumes: a final stretch of good scans closes good periods again.
    for _ in 0..120 {
        let o = scanner.scan(&mut transport, now_ns);
        now_ns += CYCLE_NS;
        if !o.inputs_good {
            lost_scan_times.push(o.plant_time_s);
        }
    }

    let report = scanner.report(&transport, Default::default());
    // Run totals stay physical although every restart reset the device's counters (a reset
    // is not a 2^32 wrap): at most the 0.1 L/s demand was delivered, at most 5 kW drawn.
    assert!(
        report.volume_l <= 0.1 * report.plant_time_s * 1.01 + 0.5,
        "{} L in {} s",
        report.volume_l,
        report.plant_time_s
    );
    assert!(
        report.energy_kj <= 5.0 * report.plant_time_s,
        "{} kJ in {} s",
        report.energy_kj,
        report.plant_time_s
    );
    assert_eq!(report.spill_l, 0.0);
    assert!(report.comm_lost_cycles >= lost_scans, "{report:?}");
    assert_eq!(transport.counters().reconnects, u64::from(restarts));

    assert!(
        2 * losses_tripped >= restarts,
        "interlocks counted only {losses_tripped} of {restarts} losses"
    );
    // Learning resumed after every restart: the last period closed before each kill was good.
    assert!(
        good_before_kill.iter().all(|&g| g),
        "periods before each kill: {good_before_kill:?}"
    );
    // No period containing a lost scan was reported good.
    let periods = &scanner.program().controller().periods;
    let mut good_periods = 0;
    for &(end_s, length_s, good) in periods {
        let start_s = end_s - length_s;
        let spans_loss = lost_scan_times
            .iter()
            .any(|&t| t >= start_s - 1e-9 && t <= end_s + 1e-9);
        if spans_loss {
            assert!(
                !good,
                "period [{start_s}, {end_s}] spans a lost scan but was good"
            );
        }
        good_periods += u32::from(good);
    }
    assert!(
        good_periods >= restarts,
        "{good_periods} good periods over {restarts} restarts"
    );
    let last = periods.last().expect("periods");
    assert!(last.2, "learning did not resume after the last restart");
    eprintln!(
        "{restarts} restarts: {} scans, {lost_scans} lost, outputs safe after <= {worst_safe_after} scan(s), \
         reconnect <= {} ms of scan time (cap {} ms), {} periods ({good_periods} good), \
         interlocks tripped on {losses_tripped} losses",
        report.cycles,
        worst_reconnect_ns / 1_000_000,
        RECONNECT_CAP.as_millis(),
        periods.len()
    );
}

#[test]
fn ten_simulator_restarts_during_one_scan_run() {
    kill_and_restart(10, 7);
}

/// `cargo test --release --test faults_sim_restart -- --ignored`
#[test]
#[ignore = "long: 100 simulator restarts; run with --release -- --ignored"]
fn a_hundred_simulator_restarts_during_one_scan_run() {
    kill_and_restart(100, 8);
}
