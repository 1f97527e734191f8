//! The direct pump model (`pump_model = "direct"`, the lab's open model's kind of vacuum
//! pump) against hand-computed numbers: a cycle of on-time `T` conveys `f·q̄·(T − d)`
//! straight into the buffer below, nothing is discharged at switch-off, the source limits
//! it, an overfull buffer below spills, and power and air are those of the container model.

use plant_sim::params::Params;
use plant_sim::plant::{Commands, Plant, PumpModel};
use plant_sim::scenario::{Demand, InitialLevels, Scenario};

/// Closed-form integration makes every cycle exact up to rounding: this relative tolerance
/// (of the hand value, plus 1e-12 L absolute) is the whole error allowed.
const TOL: f64 = 1e-9;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TOL * b.abs() + 1e-12
}

/// A quiet direct-model plant: no supply, no demand, levels given (%), step `dt`, flow
/// factors `f`.
fn quiet(dt: f64, levels: [f64; 5], f: [f64; 2]) -> Scenario {
    Scenario {
        params: Params {
            step_s: dt,
            supply_l_per_s: 0.0,
            vacuum_pump_1_flow_factor: f[0],
            vacuum_pump_2_flow_factor: f[1],
            ..Params::default()
        },
        initial: InitialLevels {
            buffer_1_pct: levels[0],
            mini_hopper_1_pct: levels[1],
            buffer_2_pct: levels[2],
            mini_hopper_2_pct: levels[3],
            buffer_3_pct: levels[4],
        },
        demand: Demand::Constant(0.0),
        pump_model: PumpModel::Direct,
        ..Scenario::nominal()
    }
}

/// Run both pumps on for `on_s` (a whole number of steps: the table is aligned), then one
/// step off.
fn cycle(scenario: &Scenario, on_s: f64) -> Plant {
    let mut plant = Plant::new(scenario);
    plant.set_commands(Commands {
        vacuum_pump_1_on: true,
        vacuum_pump_2_on: true,
        ..Commands::default()
    });
    let steps = (on_s / scenario.params.step_s).round() as u64;
    for _ in 0..steps {
        plant.step();
    }
    plant.set_commands(Commands::default());
    plant.step();
    plant
}

#[test]
fn a_cycle_conveys_rate_times_on_time_after_evacuation() {
    // (step s, on-time s, flow factors): litres = f·q̄·max(T − d, 0) per pump, with
    // pump 1: q̄ = 0.53 L/s, d = 0.567 s; pump 2: q̄ = 0.373 L/s, d = 0.979 s.
    let table = [
        (0.01, 0.5, [1.0, 1.0]),  // inside both evacuations: nothing
        (0.01, 0.9, [1.0, 1.0]),  // pump 1 conveys, pump 2 still evacuates
        (0.01, 1.56, [1.0, 1.0]), // the reported mean on-time of the open model
        (0.01, 4.58, [1.0, 1.0]), // about the container model's full time of pump 1
        (0.01, 9.5, [1.0, 1.0]),  // and of pump 2: no container, so no stop there
        (0.01, 13.0, [1.3, 0.7]), // drifted rates (the source does not run dry)
        (0.5, 1.0, [1.0, 1.0]),   // coarse steps across the evacuation end
        (0.5, 12.0, [1.3, 0.7]),
    ];
    for (dt, on_s, f) in table {
        let s = quiet(dt, [0.0, 100.0, 0.0, 100.0, 0.0], f);
        let plant = cycle(&s, on_s);
        let inv = plant.inventory();
        let want_1 = f[0] * 0.53 * (on_s - 0.567_f64).max(0.0);
        let want_2 = f[1] * 0.373 * (on_s - 0.979_f64).max(0.0);
        let case = format!("dt {dt}, T {on_s}, f {f:?}");
        assert!(close(inv.buffer_2_l, want_1), "{case}: {inv:?} vs {want_1}");
        assert!(close(inv.buffer_3_l, want_2), "{case}: {inv:?} vs {want_2}");
        assert!(close(9.1 - inv.mini_hopper_1_l, want_1), "{case}: {inv:?}");
        assert!(close(9.1 - inv.mini_hopper_2_l, want_2), "{case}: {inv:?}");
        assert_eq!(inv.in_pumps_l, 0.0, "{case}");
        // Energy: the container model's power and air for every second on.
        let m = plant.meters();
        let air_j = on_s / 3600.0 * 0.11 * 3.6e6;
        assert!(close(m.electrical_j.vacuum_pump_1, 305.0 * on_s), "{case}");
        assert!(close(m.electrical_j.vacuum_pump_2, 456.0 * on_s), "{case}");
        assert!(close(m.air_j.vacuum_pump_1, air_j), "{case}");
        assert!(close(m.air_j.vacuum_pump_2, air_j), "{case}");
        assert_eq!(m.spilled_total_l(), 0.0, "{case}");
    }
}

/// A plant of `pump_model` with a full mini hopper 1 after vacuum pump 1 ran 2 s.
fn pump_1_on_for_2_s(pump_model: PumpModel) -> Plant {
    let s = Scenario {
        pump_model,
        ..quiet(0.01, [0.0, 100.0, 0.0, 0.0, 0.0], [1.0, 1.0])
    };
    let mut plant = Plant::new(&s);
    plant.set_commands(Commands {
        vacuum_pump_1_on: true,
        ..Commands::default()
    });
    for _ in 0..200 {
        plant.step();
    }
    plant
}

#[test]
fn nothing_is_discharged_at_switch_off_and_flow_is_immediate() {
    let mut plant = pump_1_on_for_2_s(PumpModel::Direct);
    // While on, the buffer below already holds what was conveyed.
    let on = plant.inventory().buffer_2_l;
    assert!(close(on, 0.53 * (2.0 - 0.567)), "{on}");
    plant.set_commands(Commands::default());
    plant.step();
    assert_eq!(plant.inventory().buffer_2_l, on);
    assert!(!plant.readings().vacuum_pump_1_running);
}

#[test]
fn an_empty_source_limits_the_cycle() {
    // Mini hoppers at 10 % (0.91 L) and no inflow: a 20 s cycle moves exactly 0.91 L each.
    let s = quiet(0.01, [0.0, 10.0, 0.0, 10.0, 0.0], [1.0, 1.0]);
    let inv = cycle(&s, 20.0).inventory();
    assert!(close(inv.buffer_2_l, 0.91), "{inv:?}");
    assert!(close(inv.buffer_3_l, 0.91), "{inv:?}");
    assert!(inv.mini_hopper_1_l.abs() < 1e-12 && inv.mini_hopper_2_l.abs() < 1e-12);
}

#[test]
fn a_full_buffer_below_spills_what_is_conveyed() {
    // Buffers 2 and 3 full: every litre conveyed spills there and is counted.
    let s = quiet(0.01, [0.0, 100.0, 100.0, 100.0, 100.0], [1.0, 1.0]);
    let plant = cycle(&s, 5.0);
    let inv = plant.inventory();
    let spilled = plant.meters().spilled_l;
    assert!(close(spilled.buffer_2, 0.53 * (5.0 - 0.567)), "{spilled:?}");
    assert!(
        close(spilled.buffer_3, 0.373 * (5.0 - 0.979)),
        "{spilled:?}"
    );
    assert_eq!(inv.buffer_2_l, 17.42);
    assert_eq!(inv.buffer_3_l, 17.42);
    assert_eq!(
        spilled.mini_hopper_1 + spilled.mini_hopper_2 + spilled.buffer_1,
        0.0
    );
    // Partly full: buffer 2 at 95 % takes 0.871 L, the rest of the cycle spills.
    let s = quiet(0.01, [0.0, 100.0, 95.0, 0.0, 0.0], [1.0, 1.0]);
    let plant = cycle(&s, 5.0);
    let spilled = plant.meters().spilled_l.buffer_2;
    assert!(
        close(spilled, 0.53 * (5.0 - 0.567) - 0.05 * 17.42),
        "{spilled}"
    );
}

#[test]
fn the_container_model_is_still_the_default() {
    assert_eq!(Scenario::nominal().pump_model, PumpModel::Container);
    let parsed = Scenario::from_toml_str("seed = 1\n", "plant.toml").expect("parses");
    assert_eq!(parsed.pump_model, PumpModel::Container);
    let direct =
        Scenario::from_toml_str("pump_model = \"direct\"\n", "plant.toml").expect("parses");
    assert_eq!(direct.pump_model, PumpModel::Direct);
    assert_eq!(Plant::new(&direct).pump_model(), PumpModel::Direct);
    // A container-model cycle of 2 s holds its litres in the pump until switch-off.
    let plant = pump_1_on_for_2_s(PumpModel::Container);
    assert_eq!(plant.inventory().buffer_2_l, 0.0);
    assert!(plant.inventory().in_pumps_l > 0.0);
}
