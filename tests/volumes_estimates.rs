//! The runtime's volume estimates (`runtime::control::volumes`: delivered litres by loss in
//! weight, unmet demand, overflow) against the simulator's truth, over episodes of the
//! co-simulated plant (in-process device, virtual clock: the scan, control program and
//! interlocks of `ecoscan run`).
//!
//! Truth is the device's own volume counters (1 mL registers), reported in each episode
//! record next to the estimates, and the plant's exact meters.
//!
//! CI runs short versions; the full runs (600 episodes per seed, the drift after 450):
//! `cargo run --release -- train --scenario tests/data/drift_direct.toml --episodes 600`
//! (and `drift_container.toml`), whose episodes.csv holds both columns.

mod common;

use common::SplitMix;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use ecoscan::cosim::InProcess;
use ecoscan::train::{TrainConfig, scan_config, sim};
use plant_sim::device::{ClockMode, Device, DeviceConfig};
use plant_sim::scenario::{Demand, Scenario};
use runtime::control::{Action, Controller, ControllerKind, PeriodOutcome, ProcessInputs};
use runtime::episode::EpisodeRecord;
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, ScanConfig};

fn map() -> IoMap {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml");
    IoMap::load(path, required_signals(true)).expect("the repository's io_map.toml is valid")
}

/// A drift scenario file with its change moved to `change_at_s`.
fn scenario(file: &str, change_at_s: f64) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(file);
    let mut s = Scenario::load(&path).expect("scenario file");
    s.changes[0].at_s = change_at_s;
    s
}

fn records(scenario: &Scenario, kind: ControllerKind, episodes: u32) -> Vec<EpisodeRecord> {
    let controller = kind
        .build(
            &scan_config(&TrainConfig::default(), &map()).control.plant,
            1,
        )
        .expect("controller builds");
    records_of(scenario, controller, episodes)
}

/// Short pump-2 cycles (3 s): less than a demand of 0.25 L/s, so the dosing buffer runs
/// empty again and again.
struct Starving;

impl Controller for Starving {
    fn name(&self) -> &'static str {
        "starving"
    }
    fn decide(&mut self, _: &ProcessInputs, _: f64, _: Option<&PeriodOutcome>) -> Action {
        Action {
            vacuum_pump_1_priming_s: 4.5,
            vacuum_pump_2_priming_s: 3.0,
            belt_conveyor_rpm: 1850.0,
            vibration_conveyor_on: true,
        }
    }
}

fn records_of<C: Controller>(
    scenario: &Scenario,
    controller: C,
    episodes: u32,
) -> Vec<EpisodeRecord> {
    let map = map();
    let train = TrainConfig::default();
    let config = scan_config(&train, &map);
    let mut scenario = scenario.clone();
    scenario.params.step_s = train.scan.device_step_s;
    let rows = sim::run_episodes(&map, &scenario, controller, &config, episodes, |_, _| true)
        .expect("run");
    rows.episodes.into_iter().map(|r| r.record).collect()
}

/// Per episode: (max, mean) relative error of the delivered litres, and the total device
/// spill and estimated overflow events.
fn delivered_errors(records: &[EpisodeRecord]) -> (f64, f64) {
    let errors: Vec<f64> = records
        .iter()
        .filter_map(|r| {
            let d = r.device.expect("the device's volume counters are mapped");
            (d.volume_l >= 0.1).then(|| ((r.volume_l - d.volume_l) / d.volume_l).abs())
        })
        .collect();
    assert!(!errors.is_empty());
    let max = errors.iter().copied().fold(0.0, f64::max);
    (max, errors.iter().sum::<f64>() / errors.len() as f64)
}

#[test]
fn delivered_litres_within_2_percent_per_episode_for_both_pump_models() {
    // (scenario file, controller, episodes, change after) -> max relative error per episode
    let cases = [
        ("drift_container.toml", ControllerKind::Rule, 80),
        ("drift_container.toml", ControllerKind::PaperBaseline, 80),
        ("drift_direct.toml", ControllerKind::Rule, 80),
        ("drift_direct.toml", ControllerKind::PaperBaseline, 80),
        ("drift_direct.toml", ControllerKind::Learner, 80),
    ];
    for (file, kind, episodes) in cases {
        let s = scenario(file, 40.0 * 15.0);
        let r = records(&s, kind, episodes);
        assert_eq!(r.len(), episodes as usize);
        let (max, mean) = delivered_errors(&r);
        eprintln!(
            "{file} {kind}: delivered litres per episode: max error {max:.4}, mean {mean:.5}"
        );
        assert!(max <= 0.02, "{file} {kind}: max error {max}");
        // Normal runs: no spill by truth, no overflow alarm, no unmet demand either way.
        for e in &r {
            let d = e.device.expect("mapped");
            assert_eq!(d.spill_l, 0.0, "{file} {kind}: episode {}", e.index);
            assert_eq!(e.overflow_events, 0, "{file} {kind}: false alarm {e:?}");
            assert_eq!(e.spill_l, 0.0, "{file} {kind}: {e:?}");
            assert!(e.shortfall_l.abs() < 1e-9 && d.shortfall_l == 0.0, "{e:?}");
        }
    }
}

#[test]
fn unmet_demand_is_measured_when_the_dosing_buffer_runs_empty() {
    // Demand above what pump 2 brings, within the feeder's range (at most 0.30 L/s): buffer
    // 3 runs empty and the demand goes unmet for part of each cycle. (A demand beyond the
    // feeder's range is unmet at the feeder itself, which its speed does not show: blind.)
    // (demand L/s, file, tolerance of the run's shortfall). Direct pumps: measured 21 % and
    // 35 % short: in the step where a direct pump's inflow reaches an empty buffer the
    // simulator's feeder takes first (nothing), while the scale shows the inflow, so the step
    // counts as delivered (one step of demand per pump cycle: 171 cycles × 25 mL ≈ 4.3 L of
    // the 4.4 L missing at 0.25 L/s). A container pump's discharge comes first in its step;
    // the two orders cannot be told apart from the scale at 0.1 s steps.
    for (demand, file, tolerance) in [
        (0.28, "drift_container.toml", 0.03),
        (0.28, "drift_direct.toml", 0.40),
        (0.25, "drift_direct.toml", 0.40),
    ] {
        let mut s = scenario(file, 1e6);
        s.demand = Demand::Constant(demand);
        let r = records_of(&s, Starving, 40);
        let truth: f64 = r
            .iter()
            .map(|e| e.device.expect("mapped").shortfall_l)
            .sum();
        let est: f64 = r.iter().map(|e| e.shortfall_l).sum();
        let delivered: f64 = r.iter().map(|e| e.device.expect("mapped").volume_l).sum();
        let est_delivered: f64 = r.iter().map(|e| e.volume_l).sum();
        eprintln!(
            "{file} demand {demand}: shortfall {truth:.3} L by truth, {est:.3} L measured; delivered {delivered:.3} L, {est_delivered:.3} L measured"
        );
        assert!(
            truth > 5.0,
            "{file} {demand}: the test did not run the buffer empty"
        );
        assert!(
            (est - truth).abs() <= tolerance * truth,
            "{file} {demand}: shortfall {est} against {truth}"
        );
        assert!(
            (est_delivered - delivered).abs() <= (tolerance * truth).max(0.02 * delivered),
            "{file} {demand}: delivered {est_delivered} against {delivered}"
        );
    }
}

/// Random actions from SplitMix64 (deterministic).
struct RandomActions(SplitMix);

impl Controller for RandomActions {
    fn name(&self) -> &'static str {
        "random"
    }
    fn decide(&mut self, _: &ProcessInputs, _: f64, _: Option<&PeriodOutcome>) -> Action {
        Action {
            vacuum_pump_1_priming_s: 12.0 * self.0.unit(),
            vacuum_pump_2_priming_s: 12.0 * self.0.unit(),
            belt_conveyor_rpm: 2000.0 * self.0.unit(),
            vibration_conveyor_on: !self.0.next().is_multiple_of(4),
        }
    }
}

#[test]
fn every_overflow_is_detected_and_none_is_invented() {
    // Random actions with the interlocks off spill at every element; each episode that
    // spilled by truth has an overflow event or estimated litres (in it or the one before,
    // for a spill that began there), and no event comes in an episode (or the next) that
    // spilled nothing.
    for (file, seed) in [("drift_container.toml", 3), ("drift_direct.toml", 4)] {
        let s = scenario(file, 1e6);
        let mut config = ScanConfig {
            clock: Clock::Virtual,
            duration_s: Some(1500.0),
            ..ScanConfig::default()
        };
        config.control.interlocks.enabled = false;
        let device = Device::new(&s, DeviceConfig::for_clock(ClockMode::Lockstep));
        let mut transport = InProcess::new(device);
        let report = runtime::scan::run(
            &map(),
            RandomActions(SplitMix(seed)),
            &mut transport,
            config,
            &AtomicBool::new(false),
        )
        .expect("scanner builds");
        let r = &report.episode_records;
        let spilled = |i: usize| r[i].device.expect("mapped").spill_l > 0.0;
        let seen = |i: usize| r[i].overflow_events > 0 || r[i].spill_l > 0.0;
        let mut spilling_episodes = 0;
        for i in 0..r.len() {
            if r[i].device.expect("mapped").spill_l > 0.005 {
                spilling_episodes += 1;
                assert!(
                    seen(i) || (i > 0 && seen(i - 1)),
                    "{file}: episode {i} spilled {:?} unseen: {:?}",
                    r[i].device,
                    r[i]
                );
            }
            if r[i].overflow_events > 0 {
                assert!(
                    spilled(i) || (i + 1 < r.len() && spilled(i + 1)),
                    "{file}: a false overflow alarm in episode {i}: {:?}",
                    r[i]
                );
            }
        }
        let truth = report.device.expect("mapped").spill_l;
        eprintln!(
            "{file}: {spilling_episodes} of {} episodes spilled, {truth:.2} L by truth; {} events, {:.2} L estimated",
            r.len(),
            report.overflow_events,
            report.spill_l
        );
        assert!(spilling_episodes >= 10, "{file}: the test did not spill");
    }
}
