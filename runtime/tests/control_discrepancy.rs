//! Actuators that do not obey: the control program with a belt whose running feedback says
//! it runs while it is commanded off raises the belt's discrepancy alarm after exactly the
//! discrepancy time (a table of times and cycles), locks the belt out, stops what feeds a
//! runaway further down, and raises nothing within the time or on a normal run.

use runtime::control::{
    Actuator, Commands, ControlConfig, ControlProgram, Disagreement, InterlockId, PaperBaseline,
    PaperBaselineConfig, PlantConstants, ProcessInputs, Signal,
};

/// Levels at 50 %, every switch off, every feedback agreeing with `last` (what the control
/// program wrote the scan before).
fn agreeing(last: &Commands) -> ProcessInputs {
    ProcessInputs {
        mini_hopper_1_level_pct: Signal::good(50.0),
        mini_hopper_2_level_pct: Signal::good(50.0),
        buffer_1_level_pct: Signal::good(Some(50.0)),
        buffer_2_level_pct: Signal::good(Some(50.0)),
        buffer_3_weight_kg: Signal::good(3.0),
        belt_conveyor_running: Signal::good(Some(last.belt_conveyor_rpm > 0.0)),
        vacuum_pump_1_running: Signal::good(Some(last.vacuum_pump_1_on)),
        vibration_conveyor_running: Signal::good(Some(last.vibration_conveyor_on)),
        vacuum_pump_2_running: Signal::good(Some(last.vacuum_pump_2_on)),
        ..ProcessInputs::good_default()
    }
}

/// The paper's baseline (belt always wanted on) with a discrepancy time of `discrepancy_s`.
fn program(discrepancy_s: f64, cycle_s: f64) -> ControlProgram<PaperBaseline> {
    let plant = PlantConstants {
        discrepancy_s,
        ..PlantConstants::default()
    };
    let config = ControlConfig {
        plant,
        ..ControlConfig::default()
    };
    ControlProgram::new(
        PaperBaseline::new(PaperBaselineConfig::from_plant(&plant)),
        &config,
        cycle_s,
    )
}

/// Mini hopper 1 at its limit stops the belt; its feedback keeps saying "running". The alarm
/// comes at the scan whose disagreement has lasted the discrepancy time, not one before;
/// afterwards the belt stays off although the hopper empties and the controller wants it on.
#[test]
fn a_belt_that_runs_while_commanded_off_raises_its_alarm_after_the_discrepancy_time() {
    for (discrepancy_s, cycle_s, alarm_scan) in [
        (2.0, 0.1, 20),
        (2.0, 0.01, 200),
        (0.5, 0.1, 5),
        (1.25, 0.1, 13),
        (0.05, 0.1, 1),
    ] {
        let mut p = program(discrepancy_s, cycle_s);
        let mut last = Commands::OFF;
        // A normal start: feedback agrees, the belt runs.
        for k in 0..10 {
            last = p.scan(f64::from(k) * cycle_s, &agreeing(&last));
        }
        assert!(last.belt_conveyor_rpm > 0.0);
        // The hopper at its limit: the interlock commands the belt off; it keeps running.
        let mut scan = 10;
        let full = |last: &Commands| ProcessInputs {
            mini_hopper_1_level_pct: Signal::good(95.0),
            belt_conveyor_running: Signal::good(Some(true)),
            ..agreeing(last)
        };
        last = p.scan(f64::from(scan) * cycle_s, &full(&last));
        assert_eq!(last.belt_conveyor_rpm, 0.0);
        for n in 1..=alarm_scan {
            scan += 1;
            last = p.scan(f64::from(scan) * cycle_s, &full(&last));
            let alarms = p.discrepancies().counts().get(Actuator::BeltConveyor);
            let want = u64::from(n == alarm_scan);
            assert_eq!(
                alarms, want,
                "{discrepancy_s} s at {cycle_s} s: scan {n} of disagreement"
            );
        }
        assert_eq!(
            p.discrepancies().alarm(Actuator::BeltConveyor),
            Some(Disagreement::RunsWhenOff)
        );
        // The hopper empties and the belt finally stops: it stays locked out.
        for _ in 0..50 {
            scan += 1;
            last = p.scan(f64::from(scan) * cycle_s, &agreeing(&last));
            assert_eq!(last.belt_conveyor_rpm, 0.0);
            // Nothing upstream of the belt to stop: the rest runs.
            assert!(last.vibration_conveyor_on);
        }
        assert_eq!(p.discrepancies().alarm(Actuator::BeltConveyor), None);
        assert!(p.trips().get(InterlockId::BeltConveyorDiscrepancy) >= 1);
        assert_eq!(p.discrepancies().counts().total(), 1);
    }
}

/// A vibration conveyor that runs while commanded off: the belt and vacuum pump 1, which feed
/// it, are stopped while its alarm lasts; vacuum pump 2 downstream is left to its own
/// interlocks.
#[test]
fn what_feeds_a_runaway_is_stopped() {
    let cycle_s = 0.1;
    let mut p = program(1.0, cycle_s);
    let mut last = Commands::OFF;
    for k in 0..10 {
        last = p.scan(f64::from(k) * cycle_s, &agreeing(&last));
    }
    let runaway = |last: &Commands| ProcessInputs {
        mini_hopper_2_level_pct: Signal::good(95.0),
        vibration_conveyor_running: Signal::good(Some(true)),
        ..agreeing(last)
    };
    for k in 10..21 {
        last = p.scan(f64::from(k) * cycle_s, &runaway(&last));
    }
    assert_eq!(
        p.discrepancies().alarm(Actuator::VibrationConveyor),
        Some(Disagreement::RunsWhenOff)
    );
    assert_eq!(last.belt_conveyor_rpm, 0.0);
    assert!(!last.vacuum_pump_1_on);
    assert!(!last.vibration_conveyor_on);
    assert!(
        p.trips()
            .get(InterlockId::DownstreamActuatorRunsUncommanded)
            >= 1
    );
    // It stops at last: the feeders may run again, the vibration conveyor stays locked out.
    for k in 21..40 {
        last = p.scan(f64::from(k) * cycle_s, &agreeing(&last));
    }
    assert!(last.belt_conveyor_rpm > 0.0);
    assert!(!last.vibration_conveyor_on);
}

/// A pump commanded on that does not run raises its alarm and is locked out.
#[test]
fn a_pump_that_does_not_start_is_locked_out() {
    let cycle_s = 0.1;
    let mut p = program(0.5, cycle_s);
    let mut last = Commands::OFF;
    for k in 0..30 {
        let inputs = ProcessInputs {
            vacuum_pump_1_running: Signal::good(Some(false)),
            ..agreeing(&last)
        };
        last = p.scan(f64::from(k) * cycle_s, &inputs);
    }
    assert_eq!(p.discrepancies().counts().get(Actuator::VacuumPump1), 1);
    assert!(!last.vacuum_pump_1_on);
    assert!(p.trips().get(InterlockId::VacuumPump1Discrepancy) >= 1);
}

/// Feedback that follows the commands (one scan late, as a device's does), and no feedback
/// at all: no alarm over a long run with every actuator switching.
#[test]
fn no_false_alarm_on_a_normal_run_or_without_feedback() {
    let cycle_s = 0.1;
    for mapped in [true, false] {
        let mut p = program(2.0, cycle_s);
        let mut last = Commands::OFF;
        for k in 0..3000u32 {
            // The mini hoppers fill and empty: the interlocks switch the conveyors.
            let level = if (k / 37) % 2 == 0 { 50.0 } else { 95.0 };
            let mut inputs = ProcessInputs {
                mini_hopper_1_level_pct: Signal::good(level),
                mini_hopper_2_level_pct: Signal::good(100.0 - level),
                ..agreeing(&last)
            };
            if !mapped {
                for f in [
                    &mut inputs.belt_conveyor_running,
                    &mut inputs.vacuum_pump_1_running,
                    &mut inputs.vibration_conveyor_running,
                    &mut inputs.vacuum_pump_2_running,
                ] {
                    *f = Signal::good(None);
                }
            }
            last = p.scan(f64::from(k) * cycle_s, &inputs);
        }
        assert_eq!(p.discrepancies().counts().total(), 0, "mapped {mapped}");
        assert!(p.trips().total() > 0);
    }
}
