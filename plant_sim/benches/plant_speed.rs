//! Plant-seconds per wall-second of [`Plant::step`] under a simple level-switch policy, at
//! 0.5 s and 10 ms steps (target: ≥ 4×10⁶ plant-s per wall-s at 0.5 s; README, "Measured figures").
//!
//! Run: `cargo bench -p plant_sim --bench plant_speed`. Criterion's throughput line
//! ("elem/s") is plant-seconds per wall-second: one element = one plant-second.
//!
//! Measured on the project's 2-core development machine (shared with other builds), one
//! simulated hour per iteration, policy and readings included in every step:
//! 0.5 s steps ≈ 11.4×10⁶ plant-s per wall-s (≈ 44 ns per step); 10 ms steps ≈ 2.0×10⁵
//! plant-s per wall-s (≈ 50 ns per step).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use plant_sim::params::Params;
use plant_sim::plant::{Commands, Plant};
use plant_sim::scenario::Scenario;

/// Plant time simulated per benchmark iteration (s).
const PLANT_S: u64 = 3600;

/// Start/stop on the switches: conveyors refill their mini hoppers below 60 %, each vacuum
/// pump runs a full cycle (to its published full time) when its target buffer is not full.
struct LevelSwitchPolicy {
    pump_1_on_s: f64,
    pump_2_on_s: f64,
}

impl LevelSwitchPolicy {
    fn commands(&mut self, plant: &Plant) -> Commands {
        let r = plant.readings();
        let p = plant.params();
        let dt = plant.step_s();
        let cycle = |on_s: &mut f64, enabled: bool, full_after_s: f64| {
            if *on_s > 0.0 || enabled {
                *on_s += dt;
            }
            if *on_s > full_after_s + 1e-9 {
                *on_s = 0.0;
            }
            *on_s > 0.0
        };
        let pump_1 = cycle(
            &mut self.pump_1_on_s,
            !r.buffer_2_full && r.mini_hopper_1_level_pct > 20.0,
            p.vacuum_pump_1_full_after_s,
        );
        let pump_2 = cycle(
            &mut self.pump_2_on_s,
            !r.buffer_3_full && r.mini_hopper_2_level_pct > 20.0,
            p.vacuum_pump_2_full_after_s,
        );
        Commands {
            belt_conveyor_rpm: if r.mini_hopper_1_level_pct < 60.0 {
                1150.0
            } else {
                0.0
            },
            vacuum_pump_1_on: pump_1,
            vibration_conveyor_on: r.mini_hopper_2_level_pct < 60.0 && !r.buffer_2_empty,
            vacuum_pump_2_on: pump_2,
        }
    }
}

fn run(scenario: &Scenario) -> f64 {
    let mut plant = Plant::new(scenario);
    let mut policy = LevelSwitchPolicy {
        pump_1_on_s: 0.0,
        pump_2_on_s: 0.0,
    };
    let steps = (PLANT_S as f64 / plant.step_s()).round() as u64;
    for _ in 0..steps {
        let c = policy.commands(&plant);
        plant.set_commands(c);
        plant.step();
    }
    plant.meters().delivered_l
}

fn plant_speed(c: &mut Criterion) {
    let mut group = c.benchmark_group("plant_speed");
    group.throughput(Throughput::Elements(PLANT_S));
    for step_s in [0.5, 0.010] {
        let scenario = Scenario {
            params: Params {
                step_s,
                ..Params::default()
            },
            ..Scenario::nominal()
        };
        group.bench_function(
            format!("step_{}ms_level_switch_policy", step_s * 1e3),
            |b| b.iter(|| black_box(run(black_box(&scenario)))),
        );
    }
    group.finish();
}

criterion_group!(benches, plant_speed);
criterion_main!(benches);
