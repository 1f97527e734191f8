//! Sequence logic and the control program's decision timing, against hand-computed numbers.

use runtime::control::{
    Action, Commands, ControlConfig, ControlProgram, Controller, InterlockId, PeriodOutcome,
    ProcessInputs, PumpPhase, Sequence, Signal,
};
use runtime::episode::{Counter, MeterCounters};

/// Plant state well inside every interlock: nothing trips.
fn calm_inputs() -> ProcessInputs {
    let pct = |v| Signal::good(v);
    ProcessInputs {
        mini_hopper_1_level_pct: pct(50.0),
        mini_hopper_2_level_pct: pct(50.0),
        buffer_1_level_pct: Signal::good(Some(50.0)),
        buffer_2_level_pct: Signal::good(Some(50.0)),
        // 5 L in the dosing buffer at 0.6 kg/L: 12.42 L of room.
        buffer_3_weight_kg: pct(3.0),
        ..ProcessInputs::good_default()
    }
}

/// Run a pump-1 cycle on a sequence and return the scans it was on and then off before the
/// next start: (on_scans, off_scans).
fn cycle_lengths(priming_s: f64, discharge_s: f64, cycle_s: f64) -> (u32, u32) {
    let mut seq = Sequence::new(discharge_s);
    let action = Action {
        vacuum_pump_1_priming_s: priming_s,
        ..Action::OFF
    };
    let mut trace = Vec::new();
    for k in 0..5000u32 {
        let now = f64::from(k) * cycle_s;
        let c = seq.commands(now, &action);
        seq.confirm(now, &c);
        trace.push(c.vacuum_pump_1_on);
    }
    assert!(trace[0], "a cycle starts on the first scan");
    let on = trace.iter().take_while(|&&b| b).count() as u32;
    let off = trace[on as usize..].iter().take_while(|&&b| !b).count() as u32;
    (on, off)
}

#[test]
fn pump_cycle_is_on_for_its_priming_time_then_off_for_the_discharge_time() {
    // (priming s, discharge s, cycle s) -> (scans on, scans off)
    let cases = [
        (4.575, 0.5, 0.010, 458, 50), // 4.575 s = 457.5 scans: off on the first scan >= it
        (9.5, 0.5, 0.010, 950, 50),
        (1.0, 0.0, 0.010, 100, 1), // no discharge time: one scan off (the flap opens)
        (2.0, 1.0, 0.100, 20, 10),
        (0.005, 0.5, 0.010, 1, 50), // shorter than a scan: on for one scan
    ];
    for (priming, discharge, cycle, on, off) in cases {
        assert_eq!(
            cycle_lengths(priming, discharge, cycle),
            (on, off),
            "priming {priming} s, discharge {discharge} s, cycle {cycle} s"
        );
    }
}

#[test]
fn priming_time_is_latched_at_the_start_of_a_cycle() {
    let mut seq = Sequence::new(0.5);
    let long = Action {
        vacuum_pump_2_priming_s: 3.0,
        ..Action::OFF
    };
    let short = Action {
        vacuum_pump_2_priming_s: 1.0,
        ..Action::OFF
    };
    let mut on_scans = Vec::new();
    let mut current = 0;
    let mut last = false;
    for k in 0..1000u32 {
        let now = f64::from(k) * 0.01;
        // The decision changes to 1 s after 0.5 s, mid-way through the first cycle.
        let a = if now < 0.5 { long } else { short };
        let c = seq.commands(now, &a);
        seq.confirm(now, &c);
        if c.vacuum_pump_2_on {
            current += 1;
        } else if last {
            on_scans.push(current);
            current = 0;
        }
        last = c.vacuum_pump_2_on;
    }
    // First cycle keeps its 3 s; the next ones use 1 s.
    assert_eq!(&on_scans[..3], &[300, 100, 100]);
    assert_eq!(seq.vacuum_pump_2.cycles(), 6); // 0, 3.5, 5.0, 6.5, 8.0, 9.5 s
}

#[test]
fn a_pump_forced_off_mid_cycle_discharges_and_reports_its_on_time() {
    let mut seq = Sequence::new(0.5);
    let a = Action {
        vacuum_pump_1_priming_s: 4.0,
        ..Action::OFF
    };
    for k in 0..150u32 {
        let now = f64::from(k) * 0.01;
        let c = seq.commands(now, &a);
        assert!(c.vacuum_pump_1_on);
        assert_eq!(seq.confirm(now, &c), [None, None]);
    }
    // At 1.5 s an interlock keeps it off.
    let now = 1.5;
    let c = seq.commands(now, &a);
    assert!(c.vacuum_pump_1_on);
    let ended = seq.confirm(now, &Commands::OFF);
    let on_s = ended[0].expect("cycle ended");
    assert!((on_s - 1.5).abs() < 1e-9, "on-time {on_s}");
    match seq.vacuum_pump_1.phase() {
        PumpPhase::Discharging { until_s, .. } => assert!((until_s - 2.0).abs() < 1e-9),
        p => panic!("expected discharging, got {p:?}"),
    }
    // It stays off until 2.0 s, then a new cycle may start.
    assert!(!seq.commands(1.99, &a).vacuum_pump_1_on);
    assert!(seq.commands(2.0, &a).vacuum_pump_1_on);
}

/// A controller that records what it is told and asks for a fixed action.
struct Probe {
    action: Action,
    decisions: Vec<f64>,
    outcomes: Vec<PeriodOutcome>,
}

impl Controller for Probe {
    fn name(&self) -> &'static str {
        "probe"
    }
    fn decide(&mut self, _: &ProcessInputs, now_s: f64, prev: Option<&PeriodOutcome>) -> Action {
        self.decisions.push(now_s);
        if let Some(p) = prev {
            self.outcomes.push(*p);
        }
        self.action
    }
}

fn probe(action: Action) -> Probe {
    Probe {
        action,
        decisions: Vec::new(),
        outcomes: Vec::new(),
    }
}

#[test]
fn the_controller_decides_every_k_scans_of_plant_time() {
    // (decision period s, cycle s, scans) -> decisions
    for (period, cycle, scans, k, decisions) in [
        (0.5, 0.01, 500u32, 50, 10usize),
        (1.0, 0.01, 1000, 100, 10),
        (0.001, 0.01, 30, 1, 30), // shorter than a scan: every scan
        (0.25, 0.1, 25, 3, 9),    // 2.5 scans rounds to 3: decisions at scans 0,3,..,24
    ] {
        let config = ControlConfig {
            decision_period_s: period,
            ..ControlConfig::default()
        };
        let mut program = ControlProgram::new(probe(Action::OFF), &config, cycle);
        assert_eq!(program.scans_per_decision(), k, "period {period}");
        let inputs = calm_inputs();
        for s in 0..scans {
            program.scan(f64::from(s) * cycle, &inputs);
        }
        assert_eq!(
            program.controller().decisions.len(),
            decisions,
            "period {period}"
        );
        assert_eq!(program.controller().outcomes.len(), decisions - 1);
    }
}

#[test]
fn the_applied_action_reward_and_quality_of_a_period_are_reported() {
    let config = ControlConfig {
        decision_period_s: 1.0,
        ..ControlConfig::default()
    };
    let action = Action {
        vacuum_pump_1_priming_s: 2.0,
        vacuum_pump_2_priming_s: 0.0,
        belt_conveyor_rpm: 1200.0,
        vibration_conveyor_on: true,
    };
    let mut program = ControlProgram::new(probe(action), &config, 0.01);
    let mut inputs = calm_inputs();
    let meters = |energy_0p1j: u32| MeterCounters {
        energy_belt_conveyor: Some(Counter::counts(energy_0p1j, 0.1)),
        ..MeterCounters::default()
    };
    // The device's volume counters (evaluation only): set, and never in the outcome.
    let device = |inputs: &mut ProcessInputs, delivered_ml: u32, spilled_ml: u32| {
        inputs.volume_delivered = Signal::good(Counter::counts(delivered_ml, 0.001));
        inputs.volume_spilled = Signal::good(Counter::counts(spilled_ml, 0.001));
    };
    // Period 1 (scans 0..100): the belt counter wraps: u32::MAX - 4999 -> 5000 is 10 000
    // counts = 1000 J = 1 kJ; delivered 100 mL; spilled 0; mini hopper 1 at its limit from
    // scan 60 on: the belt is forced off for 40 of 100 scans.
    for s in 0..100u32 {
        inputs.meters = Signal::good(meters(u32::MAX - 4999));
        device(&mut inputs, 1000, 0);
        inputs.mini_hopper_1_level_pct = Signal::good(if s < 60 { 50.0 } else { 91.0 });
        program.scan(f64::from(s) * 0.01, &inputs);
    }
    // Period 2 (scans 100..200): a bad input in one scan; meters at the end of period 1 are
    // read at scan 100.
    for s in 100..200u32 {
        inputs.meters = Signal::good(meters(5000));
        device(&mut inputs, 1100, 20);
        inputs.mini_hopper_1_level_pct = Signal::good(50.0);
        inputs.buffer_2_full = if s == 150 {
            Signal::bad(false)
        } else {
            Signal::good(false)
        };
        program.scan(f64::from(s) * 0.01, &inputs);
    }
    inputs.meters = Signal::good(meters(5000));
    program.scan(2.0, &inputs);
    let out = &program.controller().outcomes;
    assert_eq!(out.len(), 2);

    let p1 = out[0];
    assert!(p1.inputs_good);
    // The device's volume counters moved; the control program's estimates (a constant
    // scale, no overflow) did not: they are never read.
    assert_eq!(p1.volumes.delivered_l, 0.0);
    assert_eq!(p1.volumes.spilled_l, 0.0);
    assert_eq!(p1.scans, 100);
    assert!((p1.period_s - 1.0).abs() < 1e-9);
    assert!(p1.applied.overridden.belt_conveyor);
    assert!(!p1.applied.overridden.vacuum_pump_1);
    // Mean applied belt speed: 60 of 100 scans at 1200 rpm = 720 rpm.
    assert!((p1.applied.action.belt_conveyor_rpm - 720.0).abs() < 1e-9);
    assert!((p1.applied.action.vacuum_pump_1_priming_s - 2.0).abs() < 1e-12);
    assert!(p1.applied.action.vibration_conveyor_on);

    let p2 = out[1];
    assert!(!p2.inputs_good, "a bad scan makes the period not good");
    // Pump 1's 2 s cycle started at 0 s; the bad buffer-2 switch at 1.5 s cut it short:
    // the applied priming time is the 1.5 s it got.
    assert!(p2.applied.overridden.vacuum_pump_1);
    assert!((p2.applied.action.vacuum_pump_1_priming_s - 1.5).abs() < 1e-9);
    assert_eq!(program.trips()[InterlockId::VacuumPump1InputNotGood], 1);
    assert_eq!(program.trips()[InterlockId::MiniHopper1Limit], 1);
}

#[test]
fn a_non_finite_or_out_of_range_decision_is_sanitised() {
    let config = ControlConfig::default();
    let wild = Action {
        vacuum_pump_1_priming_s: f64::NAN,
        vacuum_pump_2_priming_s: 1e9,
        belt_conveyor_rpm: 300.0, // below the minimum running speed: off
        vibration_conveyor_on: false,
    };
    let mut program = ControlProgram::new(probe(wild), &config, 0.01);
    let c = program.scan(0.0, &calm_inputs());
    let a = *program.current_action();
    assert_eq!(a.vacuum_pump_1_priming_s, 0.0);
    assert_eq!(a.vacuum_pump_2_priming_s, 15.0); // the top of the priming setpoint range
    assert_eq!(a.belt_conveyor_rpm, 0.0);
    assert!(!c.vacuum_pump_1_on && c.vacuum_pump_2_on && c.belt_conveyor_rpm == 0.0);
    let fast = Action {
        belt_conveyor_rpm: 5000.0,
        ..Action::OFF
    };
    let mut program = ControlProgram::new(probe(fast), &config, 0.01);
    assert_eq!(program.scan(0.0, &calm_inputs()).belt_conveyor_rpm, 1850.0);
}
