//! The scan loop's timing against the simulator as a live device (ignored by default: each
//! runs for tens of seconds of wall time). Run them with
//!
//! ```text
//! cargo test --release -- --ignored jitter
//! ```
//!
//! Setup, as on a 2-core soft-PLC: `ecoscan sim` on its realtime clock (speed 1, its default
//! 500 ms heartbeat watchdog armed) pinned to CPU 0 at SCHED_FIFO 70 (the spawning thread is
//! pinned and prioritised, and the child inherits both, so every simulator thread starts that
//! way: it stands in for a device on its own hardware); the scan
//! thread with the runtime's measured real-time settings (`RtConfig::measured_best`: SCHED_FIFO
//! 80 on the last CPU, mlockall, 1 ns timer slack, keep-alive), over Modbus TCP on loopback
//! with the repository's io_map.toml (5 ms exchange timeout).
//!
//! Asserted (generous bounds only: the machine is shared, and its host steals the CPU for
//! milliseconds now and then): at 10 ms, missed cycles below 1e-3 of the deadlines; at 1 ms,
//! the loop keeps running (missed below 5 %). Both: nothing spilled, and the device's
//! heartbeat watchdog tripped at most at start-up and after comm losses. p50/p99/p99.9/max of the lateness and the scan time are printed for the README.

mod common;

use std::sync::atomic::AtomicBool;

use common::{SimProcess, io_map_path};
use runtime::control::{ControlConfig, ControllerKind, InterlockId, PlantConstants};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, RunReport, ScanConfig};
use runtime::timing::RtConfig;
use runtime::transport::{ModbusTcp, TcpConfig};

/// A realtime simulator whose threads all live on CPU 0.
fn sim_on_cpu0() -> SimProcess {
    std::thread::spawn(|| {
        if runtime::os::online_cpus() > 1 {
            runtime::os::pin_current_thread(0).expect("pin the spawning thread to CPU 0");
        }
        // The simulator stands in for a separate device: SCHED_FIFO 70 (inherited by the
        // child like the affinity) keeps the shared machine's other work from delaying its
        // answers past the map's 5 ms timeout. The scan thread runs at FIFO 80.
        if let Err(e) = runtime::os::set_fifo_priority(70) {
            println!("note: simulator at ordinary priority (SCHED_FIFO refused: {e})");
        }
        SimProcess::spawn_at("127.0.0.1:0", &["--clock", "realtime", "--speed", "1"])
    })
    .join()
    .expect("spawning thread")
}

fn scan_against_sim(cycle_s: f64, duration_s: f64) -> RunReport {
    let sim = sim_on_cpu0();
    let mut map = IoMap::load(io_map_path(), required_signals(false)).expect("valid io_map.toml");
    map.set_device_addr(sim.addr);
    let plant = PlantConstants::default();
    let controller = ControllerKind::Rule.build(&plant, 0).expect("builds");
    let config = ScanConfig {
        plant_cycle_s: cycle_s,
        clock: Clock::Realtime { speed: 1.0 },
        duration_s: Some(duration_s),
        control: ControlConfig {
            plant,
            ..ControlConfig::default()
        },
        realtime: RtConfig::measured_best(),
        ..ScanConfig::default()
    };
    let report = std::thread::spawn(move || {
        let mut transport =
            ModbusTcp::new(TcpConfig::from_device(map.device())).expect("client runtime");
        runtime::scan::run(
            &map,
            controller,
            &mut transport,
            config,
            &AtomicBool::new(false),
        )
        .expect("scanner builds")
    })
    .join()
    .expect("scan thread");
    drop(sim);
    let l = &report.lateness_us;
    println!(
        "scan loop at {:.0} ms against the simulator ({} s): {} cycles, missed {}, overruns {}, comm-lost {}, reconnects {}, watchdog trips {}, {:.2} requests/scan\n  lateness us p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1}; exec us p50 {:.1} p99 {:.1} max {:.1}",
        cycle_s * 1000.0,
        duration_s,
        report.cycles,
        report.missed_cycles,
        report.overruns,
        report.comm_lost_cycles,
        report.reconnects,
        report.interlock_trips[InterlockId::DeviceWatchdogTripped],
        report.requests_per_cycle,
        l.p50,
        l.p99,
        l.p999,
        l.max,
        report.exec_us.p50,
        report.exec_us.p99,
        report.exec_us.max
    );
    for w in report.realtime.warnings() {
        println!("  warning: {w}");
    }
    report
}

/// The device's watchdog (500 ms) trips 500 ms after the simulator starts if no heartbeat
/// has come yet (the scan thread's start-up, mlockall included, may take that long on a busy
/// machine), and after a comm loss long enough; otherwise a trip means the scan stopped
/// writing its heartbeat for 500 ms, which must not happen.
fn watchdog_trips_only_at_start_or_after_comm_loss(r: &RunReport) {
    let trips = r.interlock_trips[InterlockId::DeviceWatchdogTripped];
    assert!(
        trips <= 1 + r.reconnects,
        "{trips} watchdog trips with {} reconnects",
        r.reconnects
    );
}

fn deadlines(r: &RunReport) -> f64 {
    (r.cycles + r.missed_cycles) as f64
}

#[test]
#[ignore = "120 s of wall time; run with: cargo test --release -- --ignored jitter"]
fn jitter_scan_loop_at_10_ms_against_the_simulator_misses_below_1e_3() {
    let r = scan_against_sim(0.010, 120.0);
    let total = deadlines(&r);
    // Every deadline of the run is a scan or a missed cycle; the last wake-up may skip a
    // few past the end.
    assert!(
        (12_000.0..=12_100.0).contains(&total),
        "{total} deadlines in 120 s"
    );
    let missed = r.missed_cycles as f64 / total;
    assert!(missed < 1e-3, "missed {} of {total}", r.missed_cycles);
    assert_eq!(r.spill_l, 0.0);
    watchdog_trips_only_at_start_or_after_comm_loss(&r);
    // Generous: a median wake-up within a tenth of the cycle.
    assert!(r.lateness_us.p50 < 1000.0, "p50 {} us", r.lateness_us.p50);
}

#[test]
#[ignore = "20 s of wall time; run with: cargo test --release -- --ignored jitter"]
fn jitter_scan_loop_at_1_ms_against_the_simulator_keeps_running() {
    let r = scan_against_sim(0.001, 20.0);
    let total = deadlines(&r);
    assert!(
        (20_000.0..=20_100.0).contains(&total),
        "{total} deadlines in 20 s"
    );
    let missed = r.missed_cycles as f64 / total;
    assert!(missed < 0.05, "missed {} of {total}", r.missed_cycles);
    assert_eq!(r.spill_l, 0.0);
    watchdog_trips_only_at_start_or_after_comm_loss(&r);
    assert!(r.lateness_us.p50 < 500.0, "p50 {} us", r.lateness_us.p50);
}
