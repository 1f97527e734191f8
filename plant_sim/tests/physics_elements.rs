//! Each element of the plant against hand-computed numbers (published figures of the lab's
//! BGLP model; see `plant_sim::params`).

use plant_sim::params::Params;
use plant_sim::plant::{Commands, Plant};
use plant_sim::scenario::{Demand, Faults, InitialLevels, Scenario};

/// Relative-or-absolute closeness.
fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

macro_rules! assert_close {
    ($a:expr, $b:expr, $tol:expr) => {{
        let (a, b): (f64, f64) = ($a, $b);
        assert!(close(a, b, $tol), "{} = {a}, expected {b}", stringify!($a));
    }};
}

/// A quiet plant: no supply, no demand, all levels given (%), step `dt`.
fn quiet(dt: f64, levels: [f64; 5]) -> Scenario {
    Scenario {
        params: Params {
            step_s: dt,
            supply_l_per_s: 0.0,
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
        ..Scenario::nominal()
    }
}

fn run(plant: &mut Plant, c: Commands, steps: u32) {
    plant.set_commands(c);
    for _ in 0..steps {
        plant.step();
    }
}

fn belt(rpm: f64) -> Commands {
    Commands {
        belt_conveyor_rpm: rpm,
        ..Commands::default()
    }
}

#[test]
fn belt_conveyor_flow_and_power_at_two_speeds() {
    // (rpm, L/s = rpm·0.01/60, W = 40 + 10.5·(rpm − 450)/1400), 10 s each.
    for (rpm, q, w) in [(450.0, 0.075, 40.0), (1850.0, 1850.0 * 0.01 / 60.0, 50.5)] {
        let mut plant = Plant::new(&quiet(0.01, [80.0, 0.0, 0.0, 0.0, 0.0]));
        run(&mut plant, belt(rpm), 1000);
        let inv = plant.inventory();
        assert_close!(inv.mini_hopper_1_l, 10.0 * q, 1e-12);
        assert_close!(inv.buffer_1_l, 0.8 * 17.42 - 10.0 * q, 1e-12);
        assert_close!(plant.meters().electrical_j.belt_conveyor, 10.0 * w, 1e-12);
        assert_eq!(plant.meters().air_j.belt_conveyor, 0.0);
        let r = plant.readings();
        assert_close!(r.power_w.belt_conveyor, w, 1e-12);
        assert_eq!(r.belt_conveyor_rpm, rpm);
        assert!(r.belt_conveyor_running);
    }
    // 1850 rpm moves 3.0833 L in 10 s.
    assert_close!(1850.0 * 0.01 / 60.0 * 10.0, 3.083_333_333, 1e-9);
}

#[test]
fn belt_conveyor_speed_command_is_clamped_or_off() {
    // (commanded, actual rpm, power W)
    for (cmd, rpm, w) in [
        (300.0, 450.0, 40.0),
        (5000.0, 1850.0, 50.5),
        (1150.0, 1150.0, 45.25),
        (0.0, 0.0, 0.0),
        (-5.0, 0.0, 0.0),
        (f64::NAN, 0.0, 0.0),
        (f64::INFINITY, 0.0, 0.0),
    ] {
        let mut plant = Plant::new(&quiet(0.01, [80.0, 0.0, 0.0, 0.0, 0.0]));
        run(&mut plant, belt(cmd), 1);
        let r = plant.readings();
        assert_eq!(r.belt_conveyor_rpm, rpm, "command {cmd}");
        assert_close!(r.power_w.belt_conveyor, w, 1e-12);
        assert_eq!(r.belt_conveyor_running, rpm > 0.0);
    }
}

#[test]
fn a_belt_that_cannot_be_stopped_keeps_its_last_speed_but_takes_new_ones() {
    let scenario = Scenario {
        faults: Faults {
            belt_conveyor_cannot_stop: true,
        },
        ..quiet(0.01, [80.0, 10.0, 50.0, 50.0, 50.0])
    };
    let mut plant = Plant::new(&scenario);
    // Never run: off stays off.
    run(&mut plant, belt(0.0), 10);
    assert!(!plant.readings().belt_conveyor_running);
    run(&mut plant, belt(1000.0), 10);
    run(&mut plant, belt(0.0), 10);
    let r = plant.readings();
    assert!(r.belt_conveyor_running);
    assert_eq!(r.belt_conveyor_rpm, 1000.0);
    run(&mut plant, belt(1500.0), 10);
    run(&mut plant, Commands::default(), 10);
    assert_eq!(plant.readings().belt_conveyor_rpm, 1500.0);
}

#[test]
fn vibration_conveyor_flow_power_and_air() {
    let mut plant = Plant::new(&quiet(0.01, [0.0, 0.0, 50.0, 0.0, 0.0]));
    let on = Commands {
        vibration_conveyor_on: true,
        ..Commands::default()
    };
    run(&mut plant, on, 1000);
    let m = plant.meters();
    assert_close!(plant.inventory().mini_hopper_2_l, 4.0, 1e-12);
    assert_close!(plant.inventory().buffer_2_l, 8.71 - 4.0, 1e-12);
    assert_close!(m.electrical_j.vibration_conveyor, 269.0, 1e-12);
    // 0.5 Nm³/h for 10 s; 0.11 kWh/Nm³ = 396 kJ/Nm³.
    assert_close!(m.air_nm3.vibration_conveyor, 0.5 * 10.0 / 3600.0, 1e-12);
    assert_close!(
        m.air_j.vibration_conveyor,
        0.5 * 10.0 / 3600.0 * 396_000.0,
        1e-12
    );
    assert_close!(m.total_j(true), 269.0 + 550.0, 1e-12);
    assert_close!(m.total_j(false), 269.0, 1e-12);
    // Buffer 2 runs dry: the conveyor moves only what is there.
    run(&mut plant, on, 2000);
    assert_eq!(plant.inventory().buffer_2_l, 0.0);
    assert_close!(plant.inventory().mini_hopper_2_l, 8.71, 1e-12);
}

fn pump_1(on: bool) -> Commands {
    Commands {
        vacuum_pump_1_on: on,
        ..Commands::default()
    }
}

#[test]
fn vacuum_pump_1_phases_and_discharge() {
    // Mini hopper 1 half full (4.55 L), buffer 2 empty.
    let mut plant = Plant::new(&quiet(0.01, [0.0, 50.0, 0.0, 0.0, 0.0]));
    // Evacuation: nothing moves in the first 0.56 s, but power is drawn.
    run(&mut plant, pump_1(true), 56);
    assert_eq!(plant.inventory().vacuum_pump_1_l, 0.0);
    assert_close!(
        plant.meters().electrical_j.vacuum_pump_1,
        305.0 * 0.56,
        1e-12
    );
    // At 1.0 s on: τ = 0.433 s of conveying, V = k0·τ + k2·τ³/3 with k0 = 0.265 L/s,
    // k2 = 1.5·0.53/4.008² L/s³ = 0.049 489 L/s³ → 0.116 084 L.
    run(&mut plant, pump_1(true), 44);
    let v = plant.inventory().vacuum_pump_1_l;
    assert_close!(v, 0.116_084, 1e-5);
    assert_close!(
        v,
        0.265 * 0.433 + 1.5 * 0.53 / (4.008f64 * 4.008) * 0.433f64.powi(3) / 3.0,
        1e-9
    );
    assert_close!(plant.inventory().mini_hopper_1_l, 4.55 - v, 1e-12);
    // Full after 4.575 s: capacity 0.53·(4.575 − 0.567) = 2.124 24 L.
    run(&mut plant, pump_1(true), 358); // 4.58 s on
    assert_close!(plant.inventory().vacuum_pump_1_l, 2.124_24, 1e-12);
    assert!(plant.pumps().0.full);
    // Still on until 6 s: no more flow, energy still spent.
    run(&mut plant, pump_1(true), 142);
    assert_close!(plant.inventory().vacuum_pump_1_l, 2.124_24, 1e-12);
    assert_close!(plant.inventory().mini_hopper_1_l, 4.55 - 2.124_24, 1e-12);
    let m = plant.meters();
    assert_close!(m.electrical_j.vacuum_pump_1, 305.0 * 6.0, 1e-12);
    assert_close!(m.air_nm3.vacuum_pump_1, 6.0 / 3600.0, 1e-12);
    assert_close!(m.air_j.vacuum_pump_1, 6.0 / 3600.0 * 396_000.0, 1e-12);
    assert!(plant.readings().vacuum_pump_1_running);
    // Off: the flap discharges the container into buffer 2; no further energy.
    run(&mut plant, pump_1(false), 1);
    let inv = plant.inventory();
    assert_eq!(inv.vacuum_pump_1_l, 0.0);
    assert_close!(inv.buffer_2_l, 2.124_24, 1e-12);
    assert_close!(plant.meters().electrical_j.vacuum_pump_1, 1830.0, 1e-12);
    assert!(!plant.readings().vacuum_pump_1_running);
    assert_eq!(plant.readings().power_w.vacuum_pump_1, 0.0);
}

#[test]
fn vacuum_pump_energy_per_full_cycle() {
    // Steps of 25 ms align with both full times (4.575 s = 183 steps, 9.5 s = 380 steps).
    // (pump, steps on, capacity L, electrical J = P·T, air J = 1 Nm³/h · T · 396 kJ/Nm³)
    let cases = [
        (
            1,
            183,
            0.53 * 4.008,
            305.0 * 4.575,
            4.575 / 3600.0 * 396_000.0,
        ),
        (2, 380, 0.373 * 8.521, 456.0 * 9.5, 9.5 / 3600.0 * 396_000.0),
    ];
    for (pump, steps, cap, e, air) in cases {
        let mut plant = Plant::new(&quiet(0.025, [0.0, 90.0, 0.0, 90.0, 0.0]));
        let on = Commands {
            vacuum_pump_1_on: pump == 1,
            vacuum_pump_2_on: pump == 2,
            ..Commands::default()
        };
        run(&mut plant, on, steps);
        run(&mut plant, Commands::default(), 1);
        let inv = plant.inventory();
        let m = plant.meters();
        let (delivered, el, a) = if pump == 1 {
            (
                inv.buffer_2_l,
                m.electrical_j.vacuum_pump_1,
                m.air_j.vacuum_pump_1,
            )
        } else {
            (
                inv.buffer_3_l,
                m.electrical_j.vacuum_pump_2,
                m.air_j.vacuum_pump_2,
            )
        };
        assert_close!(delivered, cap, 1e-12);
        assert_close!(el, e, 1e-12);
        assert_close!(a, air, 1e-12);
    }
    // The published averages: 2.124 24 L over 4.008 s conveying = 0.53 L/s.
    assert_close!(0.53 * 4.008, 2.124_24, 1e-12);
    assert_close!(0.373 * 8.521, 3.178_333, 1e-6);
}

#[test]
fn vacuum_pump_is_limited_by_its_source() {
    // Mini hopper 1 holds 0.5 L only: the pump takes it all and is not full.
    let pct = 0.5 / 9.1 * 100.0;
    let mut plant = Plant::new(&quiet(0.01, [0.0, pct, 0.0, 0.0, 0.0]));
    run(&mut plant, pump_1(true), 600);
    assert_close!(plant.inventory().vacuum_pump_1_l, 0.5, 1e-12);
    assert!(plant.inventory().mini_hopper_1_l.abs() < 1e-12);
    assert!(!plant.pumps().0.full);
}

#[test]
fn discharge_into_a_nearly_full_buffer_spills_the_excess() {
    // Buffer 2 at 90 % (15.678 L) receives 2.124 24 L: 0.382 24 L spill.
    let mut plant = Plant::new(&quiet(0.025, [0.0, 90.0, 90.0, 0.0, 0.0]));
    run(&mut plant, pump_1(true), 183);
    run(&mut plant, pump_1(false), 1);
    assert_close!(plant.inventory().buffer_2_l, 17.42, 1e-12);
    assert_close!(plant.meters().spilled_l.buffer_2, 0.382_24, 1e-9);
    assert!(plant.readings().buffer_2_full);
}

#[test]
fn mini_hopper_overflow_spills_and_switches() {
    // Mini hopper 1 at 90 % (8.19 L) + 3.0833 L from the belt at 1850 rpm for 10 s.
    let mut plant = Plant::new(&quiet(0.01, [80.0, 90.0, 0.0, 0.0, 0.0]));
    assert!(!plant.readings().mini_hopper_1_overflow);
    run(&mut plant, belt(1850.0), 1000);
    assert_close!(plant.inventory().mini_hopper_1_l, 9.1, 1e-12);
    assert_close!(
        plant.meters().spilled_l.mini_hopper_1,
        8.19 + 1850.0 * 0.01 / 60.0 * 10.0 - 9.1,
        1e-9
    );
    let r = plant.readings();
    assert!(r.mini_hopper_1_overflow);
    assert_close!(r.mini_hopper_1_level_pct, 100.0, 1e-12);
}

#[test]
fn switch_thresholds() {
    // (buffer level %, empty, full) — switches at 20 % and 80 %.
    for (pct, empty, full) in [
        (0.0, true, false),
        (19.9, true, false),
        (20.1, false, false),
        (79.9, false, false),
        (80.1, false, true),
        (100.0, false, true),
    ] {
        let plant = Plant::new(&quiet(0.01, [pct, 0.0, pct, 0.0, pct]));
        let r = plant.readings();
        assert_eq!(
            (r.buffer_1_empty, r.buffer_1_full),
            (empty, full),
            "{pct} %"
        );
        assert_eq!(
            (r.buffer_2_empty, r.buffer_2_full),
            (empty, full),
            "{pct} %"
        );
        assert_eq!(
            (r.buffer_3_empty, r.buffer_3_full),
            (empty, full),
            "{pct} %"
        );
        assert_close!(r.buffer_1_level_pct, pct, 1e-12);
        // Weight: 17.42 L · pct · 0.6 kg/L.
        assert_close!(r.buffer_3_weight_kg, 17.42 * pct / 100.0 * 0.6, 1e-12);
        assert_close!(r.buffer_3_level_pct, pct, 1e-12);
    }
    // (mini hopper level %, overflow) — overflow switch at 95 %.
    for (pct, overflow) in [(50.0, false), (94.9, false), (95.1, true)] {
        let plant = Plant::new(&quiet(0.01, [0.0, pct, 0.0, pct, 0.0]));
        let r = plant.readings();
        assert_eq!(r.mini_hopper_1_overflow, overflow, "{pct} %");
        assert_eq!(r.mini_hopper_2_overflow, overflow, "{pct} %");
        assert_close!(r.mini_hopper_2_level_pct, pct, 1e-12);
    }
}

#[test]
fn rotary_feeder_follows_the_demand() {
    // (demand L/s, buffer 3 %, rpm, power W, delivered L and shortfall L in 10 s)
    let q_max = 1450.0 * 0.01249 / 60.0; // 0.301 82 L/s
    let rpm_01 = 0.1 * 60.0 / 0.01249; // 480.38 rpm
    let cases = [
        (
            0.1,
            50.0,
            rpm_01,
            114.8 + 255.2 * (rpm_01 - 450.0) / 1000.0,
            1.0,
            0.0,
        ),
        // Below the minimum speed: intermittent at 450 rpm, power × duty cycle.
        (
            0.05,
            50.0,
            450.0,
            114.8 * 0.05 / (450.0 * 0.01249 / 60.0),
            0.5,
            0.0,
        ),
        // Above the maximum: delivers its maximum, the rest falls short.
        (0.4, 50.0, 1450.0, 370.0, 10.0 * q_max, 10.0 * (0.4 - q_max)),
        // Empty buffer 3: it turns (and draws power) but delivers nothing.
        (
            0.1,
            0.0,
            rpm_01,
            114.8 + 255.2 * (rpm_01 - 450.0) / 1000.0,
            0.0,
            1.0,
        ),
    ];
    for (demand, b3, rpm, w, delivered, short) in cases {
        let mut s = quiet(0.01, [0.0, 0.0, 0.0, 0.0, b3]);
        s.demand = Demand::Constant(demand);
        let mut plant = Plant::new(&s);
        run(&mut plant, Commands::default(), 1000);
        let r = plant.readings();
        let m = plant.meters();
        assert_close!(r.rotary_feeder_rpm, rpm, 1e-12);
        assert_close!(r.power_w.rotary_feeder, w, 1e-12);
        assert_close!(m.electrical_j.rotary_feeder, 10.0 * w, 1e-12);
        assert_close!(m.delivered_l, delivered, 1e-12);
        assert_close!(m.shortfall_l, short, 1e-12);
    }
    assert_close!(114.8 + 255.2 * (rpm_01 - 450.0) / 1000.0, 122.554, 1e-5);
}

#[test]
fn supply_tops_buffer_1_up_to_its_full_switch() {
    let mut s = quiet(0.01, [50.0, 0.0, 0.0, 0.0, 0.0]);
    s.params.supply_l_per_s = 1.0;
    let mut plant = Plant::new(&s);
    run(&mut plant, Commands::default(), 300);
    assert_close!(plant.inventory().buffer_1_l, 8.71 + 3.0, 1e-12);
    run(&mut plant, Commands::default(), 1000);
    // 80 % of 17.42 L = 13.936 L, never more: supplied 5.226 L.
    assert_close!(plant.inventory().buffer_1_l, 13.936, 1e-12);
    assert_close!(plant.meters().supplied_l, 13.936 - 8.71, 1e-12);
    // The belt draws, the supply replaces exactly what it took.
    run(&mut plant, belt(1850.0), 1000);
    assert_close!(plant.inventory().buffer_1_l, 13.936, 1e-12);
    assert_close!(plant.meters().supplied_l, 5.226 + 3.083_333_333_333, 1e-9);
}
