//! The energy limit (the yardstick of README's Results) against a hand computation, and against a
//! real run that cannot beat it.

use plant_sim::params::Params;
use plant_sim::plant::{
    Commands, Cut, Plant, PumpModel, direct_cycle_max_l, energy_limit, energy_limit_for,
    energy_limit_j_per_l, energy_limit_with_peak,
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
    // Constant-rate pumps (rate r, evacuation d): the best cycle is bounded by the first cut
    // of the flow path slower than the pump, V* = r·(S + ρ·d)/(r − ρ), and costs
    // P·(1/r + d/V*) per litre; the other stages as for the container model.
    let p = Params::default();
    let air_w = 1.0 / 3600.0 * 0.11 * 3.6e6; // 1 Nm³/h = 110 W electrical equivalent
    let belt = 1850.0 * 0.01 / 60.0; // L/s at the top speed
    let v = |r: f64, d: f64, s: f64, rho: f64| r * (s + rho * d) / (r - rho);
    // Pump 1 (0.53 L/s, 0.567 s): every cut (S, ρ) slower than it, by hand; the supply
    // (1 L/s) is faster. Mini hopper 1 with the belt binds.
    let pump_1_cuts = [
        ("mini hopper 1 + belt", 9.1, belt, 22.175_8),
        ("buffer 2 + vibration conveyor", 17.42, 0.40, 71.945),
        ("+ mini hopper 2 + pump 2", 17.42 + 9.1, 0.373, 90.240),
        (
            "+ dosing buffer 3 + demand",
            17.42 + 9.1 + 17.42,
            0.1,
            54.2285,
        ),
    ];
    // Pump 2 (0.373 L/s, 0.979 s): the vibration conveyor (0.40), pump 1 (0.53) and the
    // supply are faster; the dosing buffer drained by the demand binds.
    let pump_2_cuts = [
        (
            "mini hoppers 2, 1 + buffer 2 + belt",
            9.1 + 17.42 + 9.1,
            belt,
            207.1988,
        ),
        ("dosing buffer 3 + demand", 17.42, 0.1, 23.9347),
    ];
    for (r, d, cuts) in [
        (0.53, 0.567, &pump_1_cuts[..]),
        (0.373, 0.979, &pump_2_cuts[..]),
    ] {
        for (name, s, rho, litres) in cuts {
            assert!(
                (v(r, d, *s, *rho) - litres).abs() < 1e-3,
                "{name}: {}",
                v(r, d, *s, *rho)
            );
        }
    }
    let (v1, v2) = (v(0.53, 0.567, 9.1, belt), v(0.373, 0.979, 17.42, 0.1));
    let container = energy_limit(&p, 0.1, true);
    let direct = energy_limit_for(&p, PumpModel::Direct, 0.1, true);
    for (got, watts, r, d, litres, best_on) in [
        (
            direct.vacuum_pump_1,
            305.0,
            0.53,
            0.567,
            v1,
            direct.vacuum_pump_1_best_on_s,
        ),
        (
            direct.vacuum_pump_2,
            456.0,
            0.373,
            0.979,
            v2,
            direct.vacuum_pump_2_best_on_s,
        ),
    ] {
        let per_w = 1.0 / r + d / litres;
        assert!(close(got.electrical_j_per_l, watts * per_w), "{got:?}");
        assert!(close(got.air_j_per_l, air_w * per_w), "{got:?}");
        assert!(close(best_on, d + litres / r), "{best_on}");
    }
    // In numbers (J/L, s): pump 1 575.47 + 7.80 = 583.27 (air 210.36) after 42.41 s on;
    // pump 2 1222.52 + 18.65 = 1241.17 (air 299.41) after 65.15 s on.
    for (got, want) in [
        (direct.vacuum_pump_1.electrical_j_per_l, 583.270),
        (direct.vacuum_pump_1.air_j_per_l, 210.360),
        (direct.vacuum_pump_2.electrical_j_per_l, 1241.171),
        (direct.vacuum_pump_2.air_j_per_l, 299.405),
        (direct.vacuum_pump_1_best_on_s, 42.408),
        (direct.vacuum_pump_2_best_on_s, 65.147),
    ] {
        assert!((got - want).abs() < 1e-3, "{got} vs {want}");
    }
    for ((_, c), (_, d)) in [0, 2, 4].map(|i| (container.stages()[i], direct.stages()[i])) {
        assert_eq!(c, d);
    }
    // With the other stages of `energy_limit_by_hand`: 3281.02 J/L electrical, 647.26 air
    // (was 3254.57 and 639.95 with the evacuation amortised over an endless cycle).
    let electrical =
        direct.total_j_per_l() - direct.stages().iter().map(|s| s.1.air_j_per_l).sum::<f64>();
    assert!((electrical - 3281.02).abs() < 0.01, "{electrical}");
    assert!(
        (direct.total_j_per_l() - 3281.02 - 647.26).abs() < 0.01,
        "{}",
        direct.total_j_per_l()
    );
    // The default is the container model, which no cut or demand peak moves.
    assert_eq!(
        energy_limit_for(&p, PumpModel::Container, 0.1, true),
        container
    );
    assert_eq!(
        energy_limit_with_peak(&p, PumpModel::Container, 0.1, 0.15, true),
        container
    );
}

#[test]
fn direct_pump_limit_edges() {
    let p = Params::default();
    let at = |p: &Params, demand: f64, peak: f64| {
        energy_limit_with_peak(p, PumpModel::Direct, demand, peak, false)
    };
    // A higher demand peak drains dosing buffer 3 faster: pump 2's best cycle is longer and
    // cheaper (pump 1's binding cut is upstream, unmoved); a peak below the demand is the
    // demand; the rotary feeder's figure is the demand's.
    let (plain, peaked) = (at(&p, 0.1, 0.1), at(&p, 0.1, 0.15));
    assert!(peaked.vacuum_pump_2.electrical_j_per_l < plain.vacuum_pump_2.electrical_j_per_l);
    assert!(peaked.vacuum_pump_2_best_on_s > plain.vacuum_pump_2_best_on_s);
    assert_eq!(peaked.vacuum_pump_1, plain.vacuum_pump_1);
    assert_eq!(peaked.rotary_feeder, plain.rotary_feeder);
    assert_eq!(at(&p, 0.1, 0.05), plain);
    // Pump 2 at 0.7× (0.2611 L/s) under a 0.28 L/s demand: every cut around it is at least
    // as fast, so nothing bounds its cycle: P/r, the best on-time infinite.
    let slow = Params {
        vacuum_pump_2_flow_factor: 0.7,
        ..Params::default()
    };
    let unbounded = at(&slow, 0.28, 0.28);
    assert_eq!(unbounded.vacuum_pump_2_best_on_s, f64::INFINITY);
    assert!(close(
        unbounded.vacuum_pump_2.electrical_j_per_l,
        456.0 / (0.7 * 0.373)
    ));
    // A pump that cannot convey: infinite J/L, never a panic; no evacuation: P/r.
    let stopped = Params {
        vacuum_pump_1_flow_factor: 0.0,
        ..Params::default()
    };
    assert_eq!(
        at(&stopped, 0.1, 0.1).vacuum_pump_1.electrical_j_per_l,
        f64::INFINITY
    );
    let instant = Params {
        vacuum_pump_1_evacuation_s: 0.0,
        ..Params::default()
    };
    assert!(close(
        at(&instant, 0.1, 0.1).vacuum_pump_1.electrical_j_per_l,
        305.0 / 0.53
    ));
    // The cut function alone: no cut, a faster cut, a NaN cut: unbounded; one cut by hand.
    let cut = |litres: f64, rate_l_per_s: f64| Cut {
        litres,
        rate_l_per_s,
    };
    assert_eq!(direct_cycle_max_l(0.5, 1.0, &[]), f64::INFINITY);
    assert_eq!(
        direct_cycle_max_l(0.5, 1.0, &[cut(10.0, 0.5)]),
        f64::INFINITY
    );
    assert_eq!(
        direct_cycle_max_l(0.5, 1.0, &[cut(f64::NAN, 0.1)]),
        f64::INFINITY
    );
    assert_eq!(
        direct_cycle_max_l(0.0, 1.0, &[cut(10.0, 0.1)]),
        f64::INFINITY
    );
    assert!(close(
        direct_cycle_max_l(0.5, 1.0, &[cut(10.0, 0.1), cut(20.0, 0.2)]),
        0.5 * 10.1 / 0.4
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
