//! The control program's cycle litres ([`runtime::control::PumpCycle::volume_l`], from the
//! source mini hopper's drop and the feeder's inflow) against the simulator's truth (the
//! litres each pump drew, `Meters::pumped_l`), cycle by cycle, for both pump models, `rule`
//! and the learner, over the drift scenario (the change at 600 s: pump 1 30 % faster, pump 2
//! 30 % slower, demand 20 % higher), 40 plant minutes at the training cycle (100 ms).
//!
//! Nothing in the measurement is told the pump model. The truth of a cycle is the pump's
//! drawn litres between the completions of its previous cycle and this one (a pump draws
//! only while on, and a cycle completes after its switch-off). Cycles below 0.2 L (the
//! learner's early, random ones) are left out of the relative errors: there a single level
//! count (0.01 % of 9.1 L) is a percent.

use ecoscan::cosim::InProcess;
use ecoscan::train::{TrainConfig, load_map, scan_config};
use plant_sim::device::{ClockMode, Device, DeviceConfig};
use plant_sim::plant::PumpModel;
use plant_sim::scenario::Scenario;
use runtime::control::{Controller, ControllerKind, PlantConstants};
use runtime::scan::Scanner;

/// Per-cycle error figures of one pump.
#[derive(Debug, Default)]
struct Errors {
    cycles: usize,
    not_good: usize,
    mean_rel: f64,
    max_rel: f64,
    max_abs_l: f64,
    truth_l: f64,
    measured_l: f64,
}

fn run(kind: ControllerKind, model: PumpModel) -> [Errors; 2] {
    let config = TrainConfig::default();
    let map_path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml");
    let map = load_map(&map_path).expect("map");
    let cfg = scan_config(&config, &map);
    let mut scenario = Scenario::drift_at(600.0);
    scenario.params.step_s = config.scan.device_step_s;
    scenario.pump_model = model;
    let device = Device::new(&scenario, DeviceConfig::for_clock(ClockMode::Lockstep));
    let mut transport = InProcess::new(device);
    let controller: Box<dyn Controller + Send> = kind
        .build(&PlantConstants::default(), 3)
        .expect("controller");
    let mut scanner = Scanner::new(&map, controller, cfg).expect("scanner");
    let mut seen = [(0u64, 0u64, 0.0f64); 2];
    let mut truth_at = [0.0f64; 2];
    let mut errors = [Errors::default(), Errors::default()];
    let mut rel_sum = [0.0f64; 2];
    for _ in 0..24_000 {
        scanner.scan(&mut transport, runtime::timing::now_ns());
        let pumped = transport.device().plant().meters().pumped_l;
        for (k, t) in scanner.program().pump_cycle_totals().iter().enumerate() {
            let (n, bad, litres) = seen[k];
            if t.cycles == n {
                continue;
            }
            assert_eq!(t.cycles, n + 1, "one cycle per scan");
            let truth = pumped[k] - truth_at[k];
            truth_at[k] = pumped[k];
            seen[k] = (t.cycles, t.not_good, t.volume_l);
            let e = &mut errors[k];
            if t.not_good != bad {
                e.not_good += 1;
                continue;
            }
            let measured = t.volume_l - litres;
            e.truth_l += truth;
            e.measured_l += measured;
            e.max_abs_l = e.max_abs_l.max((measured - truth).abs());
            if truth >= 0.2 {
                let rel = (measured - truth).abs() / truth;
                e.cycles += 1;
                rel_sum[k] += rel;
                e.max_rel = e.max_rel.max(rel);
            }
        }
    }
    for (e, s) in errors.iter_mut().zip(rel_sum) {
        e.mean_rel = s / e.cycles.max(1) as f64;
    }
    errors
}

#[test]
fn cycle_litres_match_the_simulator_for_both_pump_models() {
    // (controller, model, least cycles of ≥ 0.2 L per pump)
    let table = [
        (ControllerKind::Rule, PumpModel::Container, 100),
        (ControllerKind::Rule, PumpModel::Direct, 100),
        (ControllerKind::Learner, PumpModel::Container, 100),
        (ControllerKind::Learner, PumpModel::Direct, 100),
    ];
    // Tolerances: mean relative error per cycle, largest relative error of a cycle, and the
    // run's total within the mean's bound.
    const MEAN: f64 = 0.02;
    const MAX: f64 = 0.05;
    for (kind, model, least) in table {
        let errors = run(kind, model);
        for (k, e) in errors.iter().enumerate() {
            let case = format!("{kind} {model:?} pump {}: {e:?}", k + 1);
            eprintln!("{case}");
            assert!(e.cycles >= least, "{case}");
            assert_eq!(e.not_good, 0, "{case}");
            assert!(e.mean_rel <= MEAN, "{case}");
            assert!(e.max_rel <= MAX, "{case}");
            assert!(
                (e.measured_l - e.truth_l).abs() <= MEAN * e.truth_l,
                "{case}"
            );
        }
    }
}
