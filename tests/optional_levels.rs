//! The continuous levels of buffer 1 and buffer 2 are optional: a map without them runs
//! `rule` and the default learner (their pump cycles measured from the mini hoppers), while
//! a controller setting that reads one (the learner's `module-flow` reward reads buffer 2's)
//! is refused before the first scan, naming the signal.

use ecoscan::cosim::InProcess;
use ecoscan::train::{TrainConfig, scan_config};
use plant_sim::device::{ClockMode, Device, DeviceConfig};
use plant_sim::scenario::Scenario;
use runtime::control::learned::{Learned, LearnedConfig, RewardChoice, SignalRanges};
use runtime::control::{Controller, ControllerKind, PlantConstants};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{ScanError, Scanner};

/// The repository's map, without the `[[signal]]` tables named in `drop`.
fn map_without(drop: &[&str]) -> IoMap {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/io_map.toml");
    let text = std::fs::read_to_string(path).expect("io_map.toml");
    let mut parts = text.split("[[signal]]");
    let mut out = parts.next().expect("head").to_owned();
    for part in parts {
        let named = |n: &&str| part.contains(&format!("name = \"{n}\""));
        if !drop.iter().any(named) {
            out.push_str("[[signal]]");
            out.push_str(part);
        }
    }
    IoMap::parse("without-levels.toml", &out, required_signals(true)).expect("map")
}

fn module_flow_learner() -> Learned {
    let mut config = LearnedConfig {
        ranges: SignalRanges::of(&PlantConstants::default()),
        ..LearnedConfig::default()
    };
    config.reward.kind = RewardChoice::ModuleFlow;
    Learned::new(config, 1).expect("learner")
}

#[test]
fn a_setting_that_reads_an_unmapped_level_is_refused_naming_it() {
    let config = TrainConfig::default();
    let map = map_without(&["buffer_1_level", "buffer_2_level"]);
    let cfg = scan_config(&config, &map);
    match Scanner::new(&map, module_flow_learner(), cfg.clone()) {
        Err(e @ ScanError::ControllerNeeds { .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("\"buffer_2_level\"") && text.contains("learner"),
                "{text}"
            );
        }
        other => panic!("expected ControllerNeeds, got {:?}", other.map(|_| ())),
    }
    // With buffer 2's level mapped the same setting is accepted (buffer 1's is not needed).
    let map = map_without(&["buffer_1_level"]);
    let cfg = scan_config(&config, &map);
    assert!(Scanner::new(&map, module_flow_learner(), cfg).is_ok());
}

#[test]
fn rule_and_the_default_learner_run_without_the_buffer_levels() {
    let config = TrainConfig::default();
    let map = map_without(&["buffer_1_level", "buffer_2_level"]);
    let cfg = scan_config(&config, &map);
    for kind in [ControllerKind::Rule, ControllerKind::Learner] {
        let mut scenario = Scenario::nominal();
        scenario.params.step_s = config.scan.device_step_s;
        let device = Device::new(&scenario, DeviceConfig::for_clock(ClockMode::Lockstep));
        let mut transport = InProcess::new(device);
        let controller: Box<dyn Controller + Send> = kind
            .build(&PlantConstants::default(), 2)
            .expect("controller");
        let mut scanner = Scanner::new(&map, controller, cfg.clone()).expect("scanner");
        let mut good = 0u32;
        // 10 plant minutes at 100 ms.
        for _ in 0..6_000 {
            let o = scanner.scan(&mut transport, runtime::timing::now_ns());
            good += u32::from(o.inputs_good);
        }
        assert_eq!(good, 6_000, "{kind}: every scan's inputs good");
        let plant = transport.device().plant();
        for (k, t) in scanner.program().pump_cycle_totals().iter().enumerate() {
            let truth = plant.meters().pumped_l[k];
            let case = format!("{kind} pump {}: {t:?}, truth {truth} L", k + 1);
            assert!(t.cycles >= 10, "{case}");
            assert_eq!(t.not_good, 0, "{case}");
            // Every cycle but at most the one still running is in the totals: within 2 %
            // of the pumps' truth, less at most one cycle's bound (the container's 3.5 L).
            assert!(t.volume_l <= 1.02 * truth, "{case}");
            assert!(truth - t.volume_l <= 3.5 + 0.02 * truth, "{case}");
        }
        assert_eq!(plant.meters().spilled_total_l(), 0.0, "{kind}: no spill");
    }
}
