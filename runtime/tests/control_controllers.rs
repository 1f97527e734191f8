//! The two non-learning controllers' decisions on hand-made inputs.

use runtime::control::{
    Action, ControlConfig, ControlProgram, Controller, ControllerKind, PaperBaseline,
    PaperBaselineConfig, PlantConstants, ProcessInputs, Rule, RuleConfig, Signal,
};

fn inputs(mh1: f64, mh2: f64, b2: (bool, bool), b3: (bool, bool)) -> ProcessInputs {
    ProcessInputs {
        buffer_2_empty: Signal::good(b2.0),
        buffer_2_full: Signal::good(b2.1),
        buffer_3_empty: Signal::good(b3.0),
        buffer_3_full: Signal::good(b3.1),
        mini_hopper_1_level_pct: Signal::good(mh1),
        mini_hopper_2_level_pct: Signal::good(mh2),
        buffer_1_level_pct: Signal::good(Some(50.0)),
        buffer_2_level_pct: Signal::good(Some(50.0)),
        buffer_3_weight_kg: Signal::good(3.0),
        ..ProcessInputs::good_default()
    }
}

#[test]
fn rule_is_tuned_from_the_plant_constants() {
    let c = RuleConfig::default();
    // Belt: power 40..50.5 W over 450..1850 rpm, flow 0.01/60 L/s per rpm: J/L falls with
    // speed (533 J/L at 450 rpm, 164 J/L at 1850 rpm), so the best speed is the maximum.
    assert_eq!(c.belt_conveyor_rpm, 1850.0);
    let belt = PlantConstants::default().belt_conveyor;
    assert!((belt.specific_energy_j_per_l(450.0) - 533.33).abs() < 0.01);
    assert!((belt.specific_energy_j_per_l(1850.0) - 163.78).abs() < 0.01);
    // Full cycles, sources holding a full load + 5 %: 2.124 L / 9.1 L = 23.34 %, 3.178 L /
    // 9.1 L = 34.93 %.
    assert_eq!(
        (c.vacuum_pump_1_priming_s, c.vacuum_pump_2_priming_s),
        (4.575, 9.5)
    );
    assert!((c.vacuum_pump_1_min_source_pct - 28.34).abs() < 0.01);
    assert!((c.vacuum_pump_2_min_source_pct - 39.93).abs() < 0.01);
}

#[test]
fn rule_decisions_follow_levels_and_switches() {
    // A sequence of (mh1 %, mh2 %, buffer 2 (empty, full), buffer 3 (empty, full))
    // -> (belt rpm, pump 1 priming, vibration on, pump 2 priming).
    let steps = [
        // Start-up: buffers "filling", hoppers low: belt and vibration on; pumps need a load.
        (
            (20.0, 30.0, (false, false), (false, false)),
            (1850.0, 0.0, true, 0.0),
        ),
        // Hopper 1 has a load (>= 28.34 %), hopper 2 too (>= 39.93 %): both pumps cycle.
        (
            (30.0, 45.0, (false, false), (false, false)),
            (1850.0, 4.575, true, 9.5),
        ),
        // Hoppers in their bands (60..80 %): conveyors keep their state.
        (
            (70.0, 70.0, (false, false), (false, false)),
            (1850.0, 4.575, true, 9.5),
        ),
        // Hoppers reach 80 %: conveyors stop. Buffer 2 full: pump 1 stops filling it.
        (
            (80.0, 80.0, (false, true), (false, false)),
            (0.0, 0.0, false, 9.5),
        ),
        // Hoppers drop into the band: conveyors stay off; buffer 2 not full, not empty:
        // pump 1 waits for the empty switch. Buffer 3 full: pump 2 stops.
        (
            (65.0, 65.0, (false, false), (false, true)),
            (0.0, 0.0, false, 0.0),
        ),
        // Below the start levels: conveyors on. Buffer 2 empty: filling again.
        (
            (59.0, 59.0, (true, false), (false, false)),
            (1850.0, 4.575, true, 0.0),
        ),
        // Buffer 3 empty: filling again.
        (
            (59.0, 59.0, (false, false), (true, false)),
            (1850.0, 4.575, true, 9.5),
        ),
    ];
    let mut rule = Rule::new(RuleConfig::default());
    for (k, ((mh1, mh2, b2, b3), (belt, p1, vib, p2))) in steps.into_iter().enumerate() {
        let a = rule.decide(&inputs(mh1, mh2, b2, b3), k as f64, None);
        assert_eq!(
            a,
            Action {
                vacuum_pump_1_priming_s: p1,
                vacuum_pump_2_priming_s: p2,
                belt_conveyor_rpm: belt,
                vibration_conveyor_on: vib,
            },
            "step {k}"
        );
    }
}

#[test]
fn a_lost_scan_stops_the_rule_for_that_decision_without_resetting_its_latches() {
    let mut rule = Rule::new(RuleConfig::default());
    // In the middle of the bands: buffers filling (start-up), conveyors started below 60 %.
    let calm = inputs(55.0, 55.0, (false, false), (false, false));
    let running = Action {
        vacuum_pump_1_priming_s: 4.575,
        vacuum_pump_2_priming_s: 9.5,
        belt_conveyor_rpm: 1850.0,
        vibration_conveyor_on: true,
    };
    assert_eq!(rule.decide(&calm, 0.0, None), running);
    let mid = inputs(70.0, 70.0, (false, false), (false, false));
    assert_eq!(rule.decide(&mid, 1.0, None), running);
    // Every input comm-lost for one decision: everything off.
    let mut lost = mid;
    for s in [
        &mut lost.buffer_2_empty,
        &mut lost.buffer_2_full,
        &mut lost.buffer_3_empty,
        &mut lost.buffer_3_full,
    ] {
        s.good = false;
    }
    lost.mini_hopper_1_level_pct.good = false;
    lost.mini_hopper_2_level_pct.good = false;
    assert_eq!(rule.decide(&lost, 2.0, None), Action::OFF);
    // Back, still mid-band (70 %, buffers between their switches): it carries on as before.
    assert_eq!(rule.decide(&mid, 3.0, None), running);
}

#[test]
fn rule_stops_a_stage_whose_inputs_are_not_good() {
    let mut rule = Rule::new(RuleConfig::default());
    let mut i = inputs(30.0, 45.0, (false, false), (false, false));
    i.mini_hopper_1_level_pct.good = false;
    i.buffer_3_full.good = false;
    let a = rule.decide(&i, 0.0, None);
    assert_eq!(
        (
            a.belt_conveyor_rpm,
            a.vacuum_pump_1_priming_s,
            a.vibration_conveyor_on,
            a.vacuum_pump_2_priming_s
        ),
        (0.0, 0.0, true, 0.0)
    );
}

#[test]
fn paper_baseline_runs_everything_continuously_with_fixed_priming_times() {
    let mut b = PaperBaseline::new(PaperBaselineConfig::default());
    for i in [
        inputs(0.0, 0.0, (true, false), (true, false)),
        inputs(100.0, 100.0, (false, true), (false, true)),
    ] {
        assert_eq!(
            b.decide(&i, 0.0, None),
            Action {
                vacuum_pump_1_priming_s: 4.575,
                vacuum_pump_2_priming_s: 9.5,
                belt_conveyor_rpm: 1850.0,
                vibration_conveyor_on: true,
            }
        );
    }
}

#[test]
fn controllers_by_name() {
    let plant = PlantConstants::default();
    for kind in ControllerKind::ALL {
        let parsed: ControllerKind = kind.name().parse().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(parsed, kind);
        match kind.build(&plant, 0) {
            Ok(c) => assert_eq!(c.name(), kind.name()),
            Err(e) => panic!("{e}"),
        }
    }
    match "pid".parse::<ControllerKind>() {
        Ok(_) => panic!("unknown name accepted"),
        Err(e) => assert_eq!(
            e.to_string(),
            "unknown controller `pid`; expected one of: paper-baseline, rule, learner"
        ),
    }
}

/// `priming_took_effect`: a pump's priming time counts as applied only in the period whose
/// cycle start latched it. 100 ms scans, 0.5 s periods, the paper baseline (pump 1 primed for
/// 4.575 s, 0.5 s discharge): per period (buffer 2 full switch) -> (pump 1 took effect, pump 1
/// overridden, applied priming time of pump 1).
#[test]
fn a_priming_time_takes_effect_only_when_a_cycle_latches_it() {
    let config = ControlConfig::default();
    let mut program = ControlProgram::new(
        PaperBaseline::new(PaperBaselineConfig::default()),
        &config,
        0.1,
    );
    let periods: [(bool, (bool, bool, f64)); 14] = [
        (true, (false, true, 0.0)),     // refused: buffer 2 full
        (false, (true, false, 4.575)),  // starts at 0.5 s and latches 4.575 s
        (false, (false, false, 4.575)), // on
        (false, (false, false, 4.575)),
        (false, (false, false, 4.575)),
        (false, (false, false, 4.575)),
        (false, (false, false, 4.575)),
        (false, (false, false, 4.575)),
        (false, (false, false, 4.575)),
        (false, (false, false, 4.575)), // on until 5.1 s (46 scans of 0.1 s)
        (false, (false, false, 4.575)), // discharging until 5.6 s
        (false, (true, false, 4.575)),  // idle at 5.6 s, the next cycle starts
        (false, (false, false, 4.575)),
        (false, (false, false, 4.575)),
    ];
    // The outcome of period k is closed by the first scan of period k + 1.
    let mut seen = Vec::new();
    for scan in 0..=5 * periods.len() as u32 {
        let full = periods.get(scan as usize / 5).is_some_and(|p| p.0);
        program.scan(
            f64::from(scan) * 0.1,
            &inputs(50.0, 50.0, (false, full), (false, false)),
        );
        if scan > 0 && scan % 5 == 0 {
            seen.push(program.last_outcome().map(|o| {
                (
                    o.applied.priming_took_effect[0],
                    o.applied.overridden.vacuum_pump_1,
                    o.applied.action.vacuum_pump_1_priming_s,
                )
            }));
        }
    }
    for (k, ((_, want), got)) in periods.iter().zip(&seen).enumerate() {
        let got = got.expect("an outcome per period");
        assert_eq!(
            (got.0, got.1),
            (want.0, want.1),
            "period {k}: took effect / overridden"
        );
        assert!(
            (got.2 - want.2).abs() < 1e-9,
            "period {k}: priming {}",
            got.2
        );
    }
}

/// A pump cycle the interlocks end early is marked `cut_short` (and so not learned from); one
/// that ends on its priming time is not. 100 ms scans, the paper baseline (pump 1 primed for
/// 4.575 s, 0.5 s discharge); buffer 2's full switch comes on 2 s into the second cycle.
#[test]
fn a_cycle_ended_by_an_interlock_is_marked_cut_short() {
    let mut program = ControlProgram::new(
        PaperBaseline::new(PaperBaselineConfig::default()),
        &ControlConfig::default(),
        0.1,
    );
    let mut cycles = Vec::new();
    let mut decisions = 0;
    for scan in 0..200u32 {
        let t = f64::from(scan) * 0.1;
        // First cycle 0.0–4.6 s, discharge to 5.1 s; the second starts at 5.1 s.
        let full = (7.05..9.0).contains(&t);
        program.scan(t, &inputs(50.0, 50.0, (false, full), (false, false)));
        if program.decisions() != decisions {
            decisions = program.decisions();
            if let Some(c) = program.last_outcome().and_then(|o| o.pump_cycles[0]) {
                cycles.push(c);
            }
        }
    }
    // (on-time s, cut short)
    let want = [(4.6, false), (2.0, true)];
    assert!(cycles.len() >= want.len(), "{cycles:?}");
    for (c, (on_s, cut)) in cycles.iter().zip(want) {
        assert!((c.on_s - on_s).abs() < 1e-9, "{c:?}");
        assert_eq!(c.cut_short, cut, "{c:?}");
    }
}

/// The plant the map's `[plant]` section describes is the plant `rule` is tuned from: a
/// shorter pump 1 fill time and a slower belt change its decision on the same inputs.
#[test]
fn a_changed_plant_constant_in_the_map_changes_what_rule_does() {
    let base = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/valid.toml"),
    )
    .expect("corpus base");
    let decide = |plant_text: &str| {
        let text = format!("{base}\n{plant_text}");
        let map = runtime::io_map::IoMap::parse("plant.toml", &text, &[]).expect("valid map");
        let mut rule = ControllerKind::Rule.build(map.plant(), 0).expect("builds");
        rule.decide(
            &inputs(55.0, 55.0, (false, false), (false, false)),
            0.0,
            None,
        )
    };
    assert_eq!(
        decide(""),
        Action {
            vacuum_pump_1_priming_s: 4.575,
            vacuum_pump_2_priming_s: 9.5,
            belt_conveyor_rpm: 1850.0,
            vibration_conveyor_on: true,
        }
    );
    assert_eq!(
        decide("[plant.belt_conveyor]\nmax_rpm = 1500\n[plant.vacuum_pump_1]\nfull_after_s = 3.2"),
        Action {
            vacuum_pump_1_priming_s: 3.2,
            vacuum_pump_2_priming_s: 9.5,
            belt_conveyor_rpm: 1500.0,
            vibration_conveyor_on: true,
        }
    );
}
