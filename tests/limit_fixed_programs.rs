//! The energy limit is a bound on every scenario the simulator accepts: the fixed programs
//! (`rule`, `paper-baseline`) run on the co-simulated plant with demand schedules, parameter
//! changes (also in the middle of an episode, also of the powers), measurement noise, both
//! pump models and air not counted, and neither measures below the limit of the litres it
//! delivered — not over the last 50 episodes, not over any single episode.
//!
//! What is compared is what `ecoscan train` reports: the episode's metered energy plus the
//! stock correction of [`ecoscan::eval::Ledger`], against the limit of the episode's litres
//! at the plant and demand in force as they were delivered.
//!
//! Tolerance: the bound is exact (`ecoscan::eval::ledger` has the argument) up to the
//! runtime's counter resolution: an episode's energy is a difference of two readings of the
//! `energy_total` counter (0.1 J a count), so it may read up to 0.1 J low, plus float rounding
//! of sums of ~10⁴ terms (relative 1e-9 is far above it). Before the cycles in progress were
//! valued at cost and the stock revalued at changes, `rule` measured 0.9995 × the limit over
//! the last 50 of 450 episodes of a 0.06 → 0.13 → 0.09 L/s schedule.

mod common;

use ecoscan::train::sim::run_episodes;
use ecoscan::train::{TrainConfig, load_map, scan_config};
use plant_sim::plant::PumpModel;
use plant_sim::scenario::Scenario;
use runtime::control::ControllerKind;

/// Episodes per run (15 s each).
const EPISODES: u32 = 80;
/// The last episodes, as `ecoscan train`'s window.
const WINDOW: usize = 50;

fn scenario(toml: &str) -> Scenario {
    Scenario::from_toml_str(toml, "test").expect("valid scenario")
}

/// (name, scenario) — each one a kind of thing a scenario file may do.
fn scenarios() -> Vec<(&'static str, Scenario)> {
    let sched = "[demand]\nschedule = [{ from_s = 0.0, l_per_s = 0.06 }, { from_s = 400.0, l_per_s = 0.13 }, { from_s = 800.0, l_per_s = 0.09 }]\n";
    vec![
        ("nominal", Scenario::nominal()),
        ("schedule 0.06 -> 0.13 -> 0.09", scenario(sched)),
        (
            "schedule from zero, points inside episodes",
            scenario(
                "[demand]\nschedule = [{ from_s = 22.3, l_per_s = 0.15 }, { from_s = 607.3, l_per_s = 0.05 }, { from_s = 911.1, l_per_s = 0.12 }]\n",
            ),
        ),
        (
            "schedule with the rotary feeder's J/L depending on its speed",
            scenario(&format!(
                "{sched}[params]\nrotary_feeder_min_power_w = 60.0\nrotary_feeder_max_power_w = 420.0\n"
            )),
        ),
        (
            "drift inside an episode, powers changed too",
            scenario(
                "[[change]]\nat_s = 607.3\n[change.params]\nvacuum_pump_1_flow_factor = 1.3\nvacuum_pump_2_flow_factor = 0.7\ndemand_factor = 1.2\nvacuum_pump_2_power_w = 600.0\nbelt_conveyor_max_power_w = 70.0\nvibration_conveyor_power_w = 20.0\n",
            ),
        ),
        (
            "1 % level noise and scale noise",
            scenario("seed = 5\n[noise]\nlevel_pct_sd = 1.0\nweight_kg_sd = 0.05\n"),
        ),
        (
            "direct pumps with a schedule",
            scenario(&format!("pump_model = \"direct\"\n{sched}")),
        ),
        (
            "air not counted, low demand, flat pump curves",
            scenario(
                "count_air = false\n[demand]\nl_per_s = 0.05\n[params]\nvacuum_pump_flow_start_ratio = 1.0\n",
            ),
        ),
        (
            "slow pumps, half-empty start",
            scenario(
                "[params]\nvacuum_pump_1_flow_factor = 0.7\nvacuum_pump_2_evacuation_s = 1.5\n[initial]\nbuffer_2_pct = 25.0\nbuffer_3_pct = 30.0\nmini_hopper_1_pct = 10.0\n",
            ),
        ),
    ]
}

#[test]
fn no_fixed_program_measures_below_the_limit() {
    let config = TrainConfig::default();
    let map_path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml");
    let map = load_map(&map_path).expect("map");
    let cfg = scan_config(&config, &map);
    let plant = config.plant(map.plant());
    let mut table = Vec::new();
    for (name, mut s) in scenarios() {
        s.params.step_s = config.scan.device_step_s;
        if s.pump_model == PumpModel::Direct {
            assert_eq!(name, "direct pumps with a schedule");
        }
        for kind in [ControllerKind::Rule, ControllerKind::PaperBaseline] {
            let c = kind.build(&plant, s.seed).expect("controller");
            let rows = run_episodes(&map, &s, c, &cfg, EPISODES, |_, _| true).expect("run");
            assert_eq!(rows.episodes.len(), EPISODES as usize, "{name}");
            let (ratio, worst) =
                common::assert_not_below_limit(&format!("{name}, {}", kind.name()), &rows, WINDOW);
            table.push(format!(
                "{name:<60} {:<15} window {ratio:.5}  worst episode {worst:.5}",
                kind.name()
            ));
        }
    }
    println!("{}", table.join("\n"));
}
