//! The energy limit (the yardstick of README's Results) against a hand computation, and against a
//! real run that cannot beat it.

use plant_sim::params::Params;
use plant_sim::plant::{
    Commands, Plant, PumpModel, energy_limit, energy_limit_for, energy_limit_j_per_l,
};
use plant_sim::scenario::Scenario;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs()
}

#[test]
fn energy_limit_by_hand() {
    let p = Params::default();
    let air_w = |nm3_per_h: f64| nm3_per_h / 3600.0 * 0.11 * 3.6e6; // W electrical equivalent
    // (stage, electrical J/L, air J/L), from the published figures:
    let rpm_feeder = 0.1 * 60.0 / 0.01249;
    let expected = [
        // Belt at 1850 rpm: 50.5 W / (1850·0.01/60 L/s).
        ("belt_conveyor", 50.5 / (1850.0 * 0.01 / 60.0), 0.0),
        // Pump 1 full cycle: 305 W · 4.575 s / (0.53 L/s · 4.008 s); air 1 Nm³/h.
        (
            "vacuum_pump_1",
            305.0 * 4.575 / (0.53 * 4.008),
            air_w(1.0) * 4.575 / (0.53 * 4.008),
        ),
        ("vibration_conveyor", 26.9 / 0.40, air_w(0.5) / 0.40),
        (
            "vacuum_pump_2",
            456.0 * 9.5 / (0.373 * 8.521),
            air_w(1.0) * 9.5 / (0.373 * 8.521),
        ),
        // Rotary feeder at 480.38 rpm for 0.1 L/s.
        (
            "rotary_feeder",
            (114.8 + 255.2 * (rpm_feeder - 450.0) / 1000.0) / 0.1,
            0.0,
        ),
    ];
    let limit = energy_limit(&p, 0.1, true);
    for ((name, e, a), (got_name, got)) in expected.iter().zip(limit.stages()) {
        assert_eq!(*name, got_name);
        assert!(close(got.electrical_j_per_l, *e), "{name}: {got:?} vs {e}");
        assert!(close(got.air_j_per_l, *a), "{name}: {got:?} vs {a}");
    }
    let electrical: f64 = expected.iter().map(|s| s.1).sum();
    let air: f64 = expected.iter().map(|s| s.2).sum();
    assert!(close(energy_limit_j_per_l(&p, 0.1, false), electrical));
    assert!(close(energy_limit_j_per_l(&p, 0.1, true), electrical + air));
    // The figures in numbers (J/L), rounded.
    assert!((electrical - 3476.44).abs() < 0.01, "{electrical}");
    assert!((air - 703.20).abs() < 0.01, "{air}");
    assert_eq!(limit.belt_conveyor_best_rpm, 1850.0);
    assert!((limit.vacuum_pump_1_best_on_s - 4.575).abs() < 1e-9);
}

#[test]
fn drifted_pumps_change_the_limit() {
    // Pump 1 at 1.3× flow fills 2.124 L sooner: its J/L falls; pump 2 at 0.7× rises.
    let p = Params {
        vacuum_pump_1_flow_factor: 1.3,
        vacuum_pump_2_flow_factor: 0.7,
        ..Params::default()
    };
    let nominal = energy_limit(&Params::default(), 0.12, true);
    let drift = energy_limit(&p, 0.12, true);
    assert!(drift.vacuum_pump_1.electrical_j_per_l < nominal.vacuum_pump_1.electrical_j_per_l);
    assert!(drift.vacuum_pump_2.electrical_j_per_l > nominal.vacuum_pump_2.electrical_j_per_l);
    // Energy per cycle = P · full time, volume unchanged.
    let t1 = drift.vacuum_pump_1_best_on_s;
    assert!(close(
        drift.vacuum_pump_1.electrical_j_per_l,
        305.0 * t1 / (0.53 * 4.008)
    ));
}

#[test]
fn direct_pump_limit_by_hand() {
    // Constant-rate pumps: P / (f·q̄) and air / (f·q̄), the evacuation amortised over an
    // unbounded cycle; the other stages as for the container model.
    let p = Params::default();
    let air_w = 1.0 / 3600.0 * 0.11 * 3.6e6; // 1 Nm³/h = 110 W electrical equivalent
    let container = energy_limit(&p, 0.1, true);
    let direct = energy_limit_for(&p, PumpModel::Direct, 0.1, true);
    for (got, e, a) in [
        (direct.vacuum_pump_1, 305.0 / 0.53, air_w / 0.53),
        (direct.vacuum_pump_2, 456.0 / 0.373, air_w / 0.373),
    ] {
        assert!(close(got.electrical_j_per_l, e), "{got:?} vs {e}");
        assert!(close(got.air_j_per_l, a), "{got:?} vs {a}");
    }
    assert_eq!(direct.vacuum_pump_1_best_on_s, f64::INFINITY);
    assert_eq!(direct.vacuum_pump_2_best_on_s, f64::INFINITY);
    for ((_, c), (_, d)) in [0, 2, 4].map(|i| (container.stages()[i], direct.stages()[i])) {
        assert_eq!(c, d);
    }
    // The figures in numbers (J/L), rounded: pumps 575.47 + 1222.52 electrical,
    // 207.55 + 294.91 air; with the other stages of `energy_limit_by_hand`: 3254.57 electrical, 639.95 air.
    let electrical =
        direct.total_j_per_l() - direct.stages().iter().map(|s| s.1.air_j_per_l).sum::<f64>();
    assert!((electrical - 3254.57).abs() < 0.01, "{electrical}");
    assert!(
        (direct.total_j_per_l() - 3254.57 - 639.95).abs() < 0.01,
        "{}",
        direct.total_j_per_l()
    );
    // The default is the container model.
    assert_eq!(
        energy_limit_for(&p, PumpModel::Container, 0.1, true),
        container
    );
    // Drift scales the rate: pump 1 at 1.3×.
    let drift = Params {
        vacuum_pump_1_flow_factor: 1.3,
        ..Params::default()
    };
    let d = energy_limit_for(&drift, PumpModel::Direct, 0.1, false);
    assert!(close(
        d.vacuum_pump_1.electrical_j_per_l,
        305.0 / (1.3 * 0.53)
    ));
}

#[test]
fn a_level_switch_controller_does_not_beat_the_limit() {
    for model in [PumpModel::Container, PumpModel::Direct] {
        level_switch_run(model);
    }
}

/// Full pump cycles on the switches, belt at 1850 rpm: close to, but above, the limit.
/// The limit is a steady-state bound, so the run must not live off stored material: it
/// ends with at least the initial inventory (checked below).
fn level_switch_run(pump_model: PumpModel) {
    let mut scenario = Scenario {
        pump_model,
        ..Scenario::nominal()
    };
    scenario.params.step_s = 0.025;
    let mut plant = Plant::new(&scenario);
    let (mut on1, mut on2) = (0u32, 0u32);
    for _ in 0..(3600.0 / 0.025) as u32 {
        let r = plant.readings();
        if on1 > 0 || !r.buffer_2_full {
            on1 += 1;
        }
        if on1 > 183 {
            on1 = 0;
        }
        if on2 > 0 || !r.buffer_3_full {
            on2 += 1;
        }
        if on2 > 380 {
            on2 = 0;
        }
        plant.set_commands(Commands {
            belt_conveyor_rpm: if r.mini_hopper_1_level_pct < 80.0 {
                1850.0
            } else {
                0.0
            },
            vacuum_pump_1_on: on1 > 0,
            vibration_conveyor_on: r.mini_hopper_2_level_pct < 80.0 && !r.buffer_2_empty,
            vacuum_pump_2_on: on2 > 0,
        });
        plant.step();
    }
    let m = plant.meters();
    let inv = plant.inventory();
    assert!(
        inv.stored_l + inv.in_pumps_l >= plant.initial_l(),
        "{inv:?}"
    );
    assert!(m.shortfall_l < 1e-9 && m.spilled_total_l() == 0.0, "{m:?}");
    let limit = energy_limit_for(plant.params(), pump_model, 0.1, true).total_j_per_l();
    if pump_model == PumpModel::Container {
        assert_eq!(limit, energy_limit_j_per_l(plant.params(), 0.1, true));
    }
    let j_per_l = m.total_j(true) / m.delivered_l;
    assert!(
        j_per_l > limit,
        "{pump_model:?}: {j_per_l} J/L vs limit {limit}"
    );
    assert!(
        j_per_l < 1.5 * limit,
        "{pump_model:?}: {j_per_l} J/L vs limit {limit}"
    );
}
