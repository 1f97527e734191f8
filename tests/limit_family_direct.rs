//! The direct pumps' energy limit is still a bound, measured: on the random direct-pump plants
//! of the family generator (`ecoscan::train::family`), `rule`, `paper-baseline` and
//! `paper-baseline` with a sweep of fixed priming times — from cycles shorter than the
//! nominal full time to far longer than the plant's best cycle (the priming range widened to
//! allow them) — never measure below the limit of the litres they delivered, over the last
//! episodes or over any single episode. The sweep matters: the limit's best cycle is a long
//! one (tens of seconds, ended by the plant around the pump), and a long fixed cycle is what
//! comes closest to it.
//!
//! What is compared is what `ecoscan train` reports: the episode's metered energy plus the
//! stock correction of [`ecoscan::eval::Ledger`], against the limit of the episode's litres.
//! The family's schedules change the demand inside these runs (up and down), so cycles run
//! across demand changes. Tolerance: as `tests/limit_fixed_programs.rs` (the bound is exact
//! up to the `energy_total` counter's 0.1 J resolution per episode end and float rounding).

mod common;

use ecoscan::train::sim::run_episodes;
use ecoscan::train::{TrainConfig, family, load_map, scan_config};
use plant_sim::plant::PumpModel;
use runtime::control::{ControllerKind, PaperBaseline, PaperBaselineConfig, PumpKind};

/// Episodes per run (15 s each): the family's schedule changes at about episodes 20–40 and
/// 55–75 of them.
const EPISODES: u32 = 100;
/// The last episodes, as `ecoscan train`'s window.
const WINDOW: usize = 50;
/// Fixed priming times of the sweep (s), pump 1 and pump 2: below the nominal full times,
/// the priming range's top (15 s), about the nominal plant's best cycles (42 s and 65 s) and
/// far beyond them.
const SWEEP: [[f64; 2]; 6] = [
    [2.0, 3.0],
    [4.6, 9.5],
    [15.0, 15.0],
    [42.0, 65.0],
    [300.0, 300.0],
    [3000.0, 3000.0],
];
/// Plants of the family drawn (the direct ones among them are run).
const PLANTS: u32 = 20;

#[test]
fn no_fixed_program_measures_below_a_direct_plants_limit() {
    let config = TrainConfig::default();
    let map = load_map(&common::io_map_path()).expect("map");
    let cfg = scan_config(&config, &map);
    let mut plant = config.plant(map.plant());
    // As `train` does: the plant file says the simulated plant's kind.
    plant.vacuum_pump_1.kind = PumpKind::Direct;
    plant.vacuum_pump_2.kind = PumpKind::Direct;
    // Room for the sweep's longest primings.
    let mut wide = plant;
    wide.vacuum_pump_1.max_on_s = 3000.0;
    wide.vacuum_pump_2.max_on_s = 3000.0;

    let mut table = Vec::new();
    let mut plants = 0;
    let mut closest = f64::INFINITY;
    for id in 0..PLANTS {
        let mut s = family::plant(id, EPISODES, config.scan.episode_s);
        if s.pump_model != PumpModel::Direct {
            continue;
        }
        plants += 1;
        s.params.step_s = config.scan.device_step_s;
        let mut runs: Vec<(String, Box<dyn runtime::control::Controller + Send>, _)> = vec![
            (
                "rule".to_owned(),
                ControllerKind::Rule.build(&plant, s.seed).expect("rule"),
                plant,
            ),
            (
                "paper-baseline".to_owned(),
                ControllerKind::PaperBaseline
                    .build(&plant, s.seed)
                    .expect("paper-baseline"),
                plant,
            ),
        ];
        for [p1, p2] in SWEEP {
            let c = PaperBaselineConfig {
                vacuum_pump_1_priming_s: p1,
                vacuum_pump_2_priming_s: p2,
                ..PaperBaselineConfig::from_plant(&wide)
            };
            runs.push((
                format!("fixed {p1} s / {p2} s"),
                Box::new(PaperBaseline::new(c)),
                wide,
            ));
        }
        for (name, controller, constants) in runs {
            let mut cfg = cfg.clone();
            cfg.control.plant = constants;
            let rows =
                run_episodes(&map, &s, controller, &cfg, EPISODES, |_, _| true).expect("run");
            assert_eq!(rows.episodes.len(), EPISODES as usize, "plant {id}, {name}");
            let (ratio, worst) =
                common::assert_not_below_limit(&format!("plant {id}, {name}"), &rows, WINDOW);
            closest = closest.min(ratio);
            table.push(format!(
                "plant {id:>2} {name:<22} window {ratio:.5}  worst episode {worst:.5}"
            ));
        }
    }
    println!("{}", table.join("\n"));
    println!("closest window: {closest:.5}");
    assert!(plants >= 4, "only {plants} direct plants among {PLANTS}");
}
