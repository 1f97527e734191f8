//! End to end on loopback: `ecoscan sim` as a real process (lockstep clock, kernel-chosen
//! port), the runtime's real Modbus TCP client, both controllers over whole episodes.
//!
//! What must hold: zero spill, the demand met (no shortfall), the numbers identical
//! across two runs of the same seed, and identical to the in-process co-simulation path.

mod common;

use std::sync::atomic::AtomicBool;

use common::{SimProcess, relaxed_map_path};
use ecoscan::cosim::InProcess;
use plant_sim::device::{ClockMode, Device, DeviceConfig};
use plant_sim::scenario::Scenario;
use runtime::control::{ControllerKind, PlantConstants};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, RunReport, ScanConfig};
use runtime::transport::{ModbusTcp, TcpConfig, Transport};

const EPISODES: u32 = 3;
const DEMAND_L_PER_S: f64 = 0.1;

/// The repository's map with the relaxed request timeout: a timeout on a busy machine would
/// be a comm loss that makes two runs differ for reasons that are not the runtime's (the
/// in-process path has no timeout).
fn load_map() -> IoMap {
    IoMap::load(relaxed_map_path(), required_signals(true))
        .expect("the repository's io_map.toml is valid")
}

fn config() -> ScanConfig {
    ScanConfig {
        clock: Clock::Virtual,
        // One scan past the last boundary: an episode is closed by the first scan at or
        // after its end.
        duration_s: Some(f64::from(EPISODES) * 15.0 + 0.010),
        ..ScanConfig::default()
    }
}

fn run_with(controller: &str, transport: &mut dyn Transport, map: &IoMap) -> RunReport {
    let kind: ControllerKind = controller.parse().expect("known");
    let controller = kind.build(&PlantConstants::default(), 0).expect("builds");
    runtime::scan::run(
        map,
        controller,
        transport,
        config(),
        &AtomicBool::new(false),
    )
    .expect("scanner builds")
}

fn run_over_tcp(controller: &str) -> RunReport {
    let sim = SimProcess::lockstep(&[]);
    let mut map = load_map();
    map.set_device_addr(sim.addr);
    let mut transport =
        ModbusTcp::new(TcpConfig::from_device(map.device())).expect("client runtime");
    run_with(controller, &mut transport, &map)
}

fn run_in_process(controller: &str) -> RunReport {
    let device = Device::new(
        &Scenario::nominal(),
        DeviceConfig::for_clock(ClockMode::Lockstep),
    );
    let mut transport = InProcess::new(device);
    run_with(controller, &mut transport, &load_map())
}

fn assert_healthy(r: &RunReport) {
    let plant_s = f64::from(EPISODES) * 15.0;
    assert_eq!(
        r.cycles,
        (plant_s / 0.010).round() as u64 + 1,
        "{}",
        r.controller
    );
    assert_eq!(r.episodes, u64::from(EPISODES), "{}", r.controller);
    assert_eq!(r.comm_lost_cycles, 0, "{}", r.controller);
    assert_eq!(r.spill_l, 0.0, "{}: spilled", r.controller);
    assert_eq!(r.shortfall_l, 0.0, "{}: demand not met", r.controller);
    // The rotary feeder delivers the demand to the millilitre counter resolution.
    let expected_l = DEMAND_L_PER_S * plant_s;
    assert!(
        (r.volume_l - expected_l).abs() <= 0.01 * expected_l,
        "{}: delivered {} L, expected {expected_l} L",
        r.controller,
        r.volume_l
    );
    assert!(r.energy_kj > 0.0, "{}", r.controller);
    // Default map: one read per input table (coils are outputs), one write per output table,
    // one step write: at most 2 reads + 2 writes + 1 step per scan.
    assert!(
        r.requests_per_cycle <= 5.0,
        "{}: {} requests per scan",
        r.controller,
        r.requests_per_cycle
    );
}

fn same_numbers(a: &RunReport, b: &RunReport) {
    assert_eq!(a.energy_kj, b.energy_kj);
    assert_eq!(a.energy_total_kj, b.energy_total_kj);
    assert_eq!(a.volume_l, b.volume_l);
    assert_eq!(a.interlock_trips_total, b.interlock_trips_total);
    assert_eq!(a.episode_records, b.episode_records);
}

#[test]
fn both_controllers_over_tcp_spill_nothing_meet_demand_and_repeat_exactly() {
    for controller in ["paper-baseline", "rule"] {
        let first = run_over_tcp(controller);
        assert_healthy(&first);
        let second = run_over_tcp(controller);
        same_numbers(&first, &second);
        let in_process = run_in_process(controller);
        same_numbers(&first, &in_process);
    }
}

#[test]
fn rule_uses_less_energy_than_paper_baseline() {
    let baseline = run_in_process("paper-baseline");
    let rule = run_in_process("rule");
    assert_healthy(&baseline);
    assert_healthy(&rule);
    assert!(
        rule.energy_kj < baseline.energy_kj,
        "rule {} kJ vs paper-baseline {} kJ",
        rule.energy_kj,
        baseline.energy_kj
    );
}
