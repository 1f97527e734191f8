//! The control program's cycle litres ([`runtime::control::PumpCycle::volume_l`], from the
//! source mini hopper's drop and the feeder's inflow) against the simulator's truth (the
//! litres each pump drew, `Meters::pumped_l`), cycle by cycle, for both pump models, `rule`
//! and the learner, over the drift scenario (the change at 600 s: pump 1 30 % faster, pump 2
//! 30 % slower, demand 20 % higher), 50 plant minutes at the training cycle (100 ms).
//!
//! Nothing in the measurement is told the pump model. The truth of a cycle is the pump's
//! drawn litres between the completions of its previous cycle and this one (a pump draws
//! only while on, and a cycle completes after its switch-off). Cycles below 0.2 L (the
//! learner's early, random ones) are left out of the relative errors: there a single level
//! count (0.01 % of 9.1 L) is a percent.

use ecoscan::cosim::InProcess;
use ecoscan::train::{TrainConfig, scan_config};
use plant_sim::device::{ClockMode, Device, DeviceConfig};
use plant_sim::plant::PumpModel;
use plant_sim::scenario::Scenario;
use runtime::control::{Controller, ControllerKind, PumpCycleTotals, PumpKind};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::Scanner;

/// The repository's map with both pumps of `kind`.
fn map_of_kind(kind: PumpKind) -> IoMap {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/io_map.toml");
    let text = std::fs::read_to_string(path).expect("io_map.toml");
    let line = format!("kind = \"{}\"", kind.name());
    let text = text.replace("kind = \"container\"", &line);
    assert_eq!(
        text.matches(&line).count(),
        2,
        "both pumps' kind in the map"
    );
    IoMap::parse("kind.toml", &text, required_signals(true)).expect("map")
}

/// What a run gave: per pump the cycle errors and the control program's totals; the
/// simulator's spilled litres.
struct Run {
    errors: [Errors; 2],
    totals: [PumpCycleTotals; 2],
    spilled_l: f64,
}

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

/// `kind` on the drift scenario with `model` pumps, the map saying `map_kind`.
fn run(kind: ControllerKind, model: PumpModel, map_kind: PumpKind) -> Run {
    let config = TrainConfig::default();
    let map = map_of_kind(map_kind);
    let cfg = scan_config(&config, &map);
    let mut scenario = Scenario::drift_at(600.0);
    scenario.params.step_s = config.scan.device_step_s;
    scenario.pump_model = model;
    let device = Device::new(&scenario, DeviceConfig::for_clock(ClockMode::Lockstep));
    let mut transport = InProcess::new(device);
    let controller: Box<dyn Controller + Send> = kind.build(map.plant(), 3).expect("controller");
    let mut scanner = Scanner::new(&map, controller, cfg).expect("scanner");
    let mut seen = [(0u64, 0u64, 0.0f64); 2];
    let mut truth_at = [0.0f64; 2];
    let mut errors = [Errors::default(), Errors::default()];
    let mut rel_sum = [0.0f64; 2];
    for _ in 0..30_000 {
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
    Run {
        errors,
        totals: *scanner.program().pump_cycle_totals(),
        spilled_l: transport.device().plant().meters().spilled_total_l(),
    }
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
        let map_kind = match model {
            PumpModel::Container => PumpKind::Container,
            PumpModel::Direct => PumpKind::Direct,
        };
        let r = run(kind, model, map_kind);
        assert_eq!(r.spilled_l, 0.0, "{kind} {model:?}: spill");
        for (k, e) in r.errors.iter().enumerate() {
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

#[test]
fn direct_pumps_are_no_longer_cut_short_cycle_after_cycle() {
    // A map that calls the direct pumps containers lets a controller restart pump 2 as soon
    // as the dosing buffer's full switch goes off: the pump evacuates, conveys the switch's
    // hysteresis and is stopped by the switch again (paper-baseline: nearly every cycle).
    // The map saying direct holds a restart back until a load fits below the switch: each
    // fill phase ends with one cycle the switch stops, the rest run their priming time.
    // (controller, the map's kind, pump 2's cycles cut short: least and most %, least mean
    // on-time s)
    let table = [
        (
            ControllerKind::PaperBaseline,
            PumpKind::Container,
            90.0,
            100.0,
            0.0,
        ),
        (
            ControllerKind::PaperBaseline,
            PumpKind::Direct,
            0.0,
            35.0,
            7.0,
        ),
        (ControllerKind::Rule, PumpKind::Container, 30.0, 50.0, 6.0),
        (ControllerKind::Rule, PumpKind::Direct, 0.0, 25.0, 8.0),
    ];
    for (kind, map_kind, least_cut, most_cut, least_on_s) in table {
        let r = run(kind, PumpModel::Direct, map_kind);
        let t = &r.totals[1];
        let cut_pct = 100.0 * t.cut_short as f64 / t.cycles.max(1) as f64;
        let on_s = t.mean_on_s().unwrap_or(0.0);
        let case = format!(
            "{kind}, map {map_kind:?}: pump 2 {} cycles, {} cut short ({cut_pct:.1} %), mean on {on_s:.2} s, {:.0} J/L; pump 1 {} cut of {}; spilled {} L",
            t.cycles,
            t.cut_short,
            t.j_per_l().unwrap_or(f64::NAN),
            r.totals[0].cut_short,
            r.totals[0].cycles,
            r.spilled_l
        );
        eprintln!("{case}");
        assert!((least_cut..=most_cut).contains(&cut_pct), "{case}");
        assert!(on_s >= least_on_s, "{case}");
        assert_eq!(r.spilled_l, 0.0, "{case}");
    }
}
