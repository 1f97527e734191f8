//! Conservation of material (paper eq. 25–30 summed over the plant): initial + supplied =
//! stored + in pumps + delivered + spilled, under random commands, drift and a demand
//! schedule, to 1e-9 relative over 10⁶ steps; and the same for the direct pump model
//! (constant-rate pumps straight into the buffer below).

use plant_sim::params::Params;
use plant_sim::plant::{Commands, Plant, PumpModel};
use plant_sim::scenario::{Demand, DemandPoint, Noise, Scenario};
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{Rng, SeedableRng};

/// Random commands, each held for 1..=`max_hold` steps, so that pumps run full cycles, hoppers
/// overflow, buffers run dry and the demand falls short.
fn random_run(scenario: &Scenario, steps: u64, max_hold: u64, seed: u64) -> Plant {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut plant = Plant::new(scenario);
    let mut hold = 0u64;
    for _ in 0..steps {
        if hold == 0 {
            let r = rng.next_u64();
            let rpm = match r % 4 {
                0 => 0.0,
                1 => 300.0, // below the range: clamped to 450
                _ => ((r >> 8) % 2000) as f64,
            };
            plant.set_commands(Commands {
                belt_conveyor_rpm: rpm,
                vacuum_pump_1_on: (r >> 20) & 1 == 1,
                vibration_conveyor_on: (r >> 21) & 1 == 1,
                vacuum_pump_2_on: (r >> 22) & 1 == 1,
            });
            hold = 1 + ((r >> 32) % max_hold);
        }
        hold -= 1;
        plant.step();
    }
    plant
}

fn imbalance(plant: &Plant) -> (f64, f64) {
    let m = plant.meters();
    let inv = plant.inventory();
    let input = plant.initial_l() + m.supplied_l;
    let output = inv.stored_l + inv.in_pumps_l + m.delivered_l + m.spilled_total_l();
    ((input - output).abs() / input, input)
}

#[test]
fn conservation_over_a_million_random_steps() {
    let scenario = Scenario {
        demand: Demand::Schedule(vec![
            DemandPoint {
                from_s: 0.0,
                l_per_s: 0.1,
            },
            DemandPoint {
                from_s: 3000.0,
                l_per_s: 0.35, // above the rotary feeder's maximum: shortfall
            },
            DemandPoint {
                from_s: 4000.0,
                l_per_s: 0.05, // below its minimum speed: intermittent
            },
        ]),
        noise: Noise {
            level_pct_sd: 1.0,
            weight_kg_sd: 0.05,
        },
        ..Scenario::drift_at(5000.0)
    };
    let plant = random_run(&scenario, 1_000_000, 1000, 42);
    let (rel, input) = imbalance(&plant);
    assert!(rel < 1e-9, "relative imbalance {rel:e} of {input} L");
    // The run exercised every loss path, so the balance is not trivially satisfied.
    let m = plant.meters();
    assert!(m.spilled_l.mini_hopper_1 > 1.0, "{:?}", m.spilled_l);
    assert!(m.spilled_l.mini_hopper_2 > 1.0, "{:?}", m.spilled_l);
    assert!(m.shortfall_l > 1.0, "shortfall {}", m.shortfall_l);
    assert!(m.delivered_l > 100.0, "delivered {}", m.delivered_l);
    assert!(m.supplied_l > 100.0, "supplied {}", m.supplied_l);
    assert_eq!(plant.time_s(), 10_000.0);
}

#[test]
fn conservation_with_coarse_steps_and_overfull_buffers() {
    // 0.5 s steps, buffers 2 and 3 starting nearly full so pump discharges spill.
    let mut scenario = Scenario::nominal();
    scenario.params = Params {
        step_s: 0.5,
        ..Params::default()
    };
    scenario.initial.buffer_2_pct = 95.0;
    scenario.initial.buffer_3_pct = 95.0;
    scenario.demand = Demand::Constant(0.0);
    let plant = random_run(&scenario, 200_000, 12, 7);
    let (rel, _) = imbalance(&plant);
    assert!(rel < 1e-9, "relative imbalance {rel:e}");
    let s = plant.meters().spilled_l;
    assert!(s.buffer_2 > 0.0 && s.buffer_3 > 0.0, "{s:?}");
}

#[test]
fn conservation_with_direct_pumps_under_drift_and_overfull_buffers() {
    // Fine steps with drift and a shortfall-making schedule, then coarse steps with buffers
    // 2 and 3 nearly full, so the direct pumps' inflow spills.
    let fine = Scenario {
        pump_model: PumpModel::Direct,
        demand: Demand::Schedule(vec![
            DemandPoint {
                from_s: 0.0,
                l_per_s: 0.1,
            },
            DemandPoint {
                from_s: 1500.0,
                l_per_s: 0.35,
            },
        ]),
        ..Scenario::drift_at(2000.0)
    };
    let plant = random_run(&fine, 300_000, 1000, 43);
    let (rel, input) = imbalance(&plant);
    assert!(rel < 1e-9, "relative imbalance {rel:e} of {input} L");
    let m = plant.meters();
    assert!(m.delivered_l > 50.0 && m.shortfall_l > 1.0, "{m:?}");
    assert_eq!(plant.inventory().in_pumps_l, 0.0);

    let mut coarse = Scenario {
        pump_model: PumpModel::Direct,
        ..Scenario::nominal()
    };
    coarse.params.step_s = 0.5;
    coarse.initial.buffer_2_pct = 95.0;
    coarse.initial.buffer_3_pct = 95.0;
    coarse.demand = Demand::Constant(0.0);
    let plant = random_run(&coarse, 200_000, 12, 8);
    let (rel, _) = imbalance(&plant);
    assert!(rel < 1e-9, "relative imbalance {rel:e}");
    let s = plant.meters().spilled_l;
    assert!(s.buffer_2 > 0.0 && s.buffer_3 > 0.0, "{s:?}");
}
