//! Energy metered per module against per drive, on the simulator in process at the training
//! cycle (100 ms scans): the same plant, seed and controller run twice, once with the
//! repository's `io_map.toml` (a meter per drive) and once with
//! `tests/data/per_module_meters.toml` (a meter per module: each pump's share estimated,
//! [`runtime::metering::ModuleSplit`]). The controllers here do not read the energy meters,
//! so both runs switch the pumps at the same scans and each cycle has a per-drive truth.
//!
//! Errors of the per-module estimate, per cycle (relative to the per-drive cycle energy),
//! stated as tolerances in [`cycle_energy_matches_per_drive_truth`]'s table; `Σ e` per
//! episode in [`episode_energy_matches_per_drive_truth`].

mod common;

use std::path::Path;

use ecoscan::cosim::InProcess;
use ecoscan::train::{TrainConfig, load_map, scan_config};
use plant_sim::device::{ClockMode, Device, DeviceConfig};
use plant_sim::scenario::Scenario;
use runtime::control::{
    Controller, PaperBaseline, PaperBaselineConfig, PumpCycle, Rule, RuleConfig,
};
use runtime::episode::EpisodeRecord;
use runtime::metering::{EnergyMetering, Metering};
use runtime::scan::Scanner;

const PER_MODULE: &str = "tests/data/per_module_meters.toml";

/// A run of `scans` 100 ms scans on `scenario` with `map`: every completed pump cycle, the
/// episodes, and the scanner's metering.
struct Run {
    cycles: [Vec<PumpCycle>; 2],
    episodes: Vec<EpisodeRecord>,
    metering: Metering,
    blind: [u32; 2],
}

fn run<C: Controller>(map: &str, scenario: &Scenario, controller: C, scans: u32) -> Run {
    let config = TrainConfig::default();
    let map = load_map(&Path::new(env!("CARGO_MANIFEST_DIR")).join(map)).expect("map");
    let cfg = scan_config(&config, &map);
    let mut scenario = scenario.clone();
    scenario.params.step_s = config.scan.device_step_s;
    let device = Device::new(&scenario, DeviceConfig::for_clock(ClockMode::Lockstep));
    let mut transport = InProcess::new(device);
    let mut scanner = Scanner::new(&map, controller, cfg).expect("scanner");
    let mut cycles: [Vec<PumpCycle>; 2] = [Vec::new(), Vec::new()];
    let mut episodes = Vec::new();
    let mut last_decision = 0;
    for _ in 0..scans {
        let out = scanner.scan(&mut transport, runtime::timing::now_ns());
        episodes.extend(out.episode);
        let program = scanner.program();
        if program.decisions() != last_decision {
            last_decision = program.decisions();
            if let Some(o) = program.last_outcome() {
                for (k, c) in o.pump_cycles.iter().enumerate() {
                    cycles[k].extend(c.iter().copied());
                }
            }
        }
    }
    let report = scanner.report(&transport, Default::default());
    Run {
        cycles,
        episodes,
        metering: report.metering,
        blind: report.split_blind_intervals,
    }
}

/// Mean and max of `|estimate − truth| / truth` over the cycles both runs measured good
/// (after `from_s`), and how many.
fn cycle_errors(truth: &[PumpCycle], estimate: &[PumpCycle], from_s: f64) -> (f64, f64, usize) {
    assert_eq!(truth.len(), estimate.len(), "the runs cycled alike");
    let errors: Vec<f64> = truth
        .iter()
        .zip(estimate)
        .filter(|(t, e)| t.at_s > from_s && t.good && e.good && t.energy_kj > 0.0)
        .map(|(t, e)| {
            assert!((t.at_s - e.at_s).abs() < 1e-9 && (t.on_s - e.on_s).abs() < 1e-9);
            (e.energy_kj - t.energy_kj).abs() / t.energy_kj
        })
        .collect();
    let n = errors.len();
    let mean = errors.iter().sum::<f64>() / n.max(1) as f64;
    let max = errors.iter().copied().fold(0.0, f64::max);
    (mean, max, n)
}

fn scenarios() -> [(&'static str, Scenario); 2] {
    [
        ("nominal", Scenario::nominal()),
        // Pump flows ±30 % and the demand (so the rotary feeder's power) 20 % up at 300 s.
        ("drift at 300 s", Scenario::drift_at(300.0)),
    ]
}

#[test]
fn cycle_energy_matches_per_drive_truth() {
    // (controller, scenario, pump) -> tolerances of the per-cycle error: mean, max.
    // Measured: see the assertion messages (printed with --nocapture).
    // Pump 2's max is the cycle across the drift's step of the demand (the rotary feeder's
    // power rises mid-cycle, after its baseline was learned): 3.1 % measured.
    let tolerance = [(0.0005, 0.001), (0.001, 0.04)];
    for (name, scenario) in scenarios() {
        for controller in ["paper-baseline", "rule"] {
            let go = |map| match controller {
                "rule" => run(map, &scenario, Rule::new(RuleConfig::default()), 12_000),
                _ => run(
                    map,
                    &scenario,
                    PaperBaseline::new(PaperBaselineConfig::default()),
                    12_000,
                ),
            };
            let (drive, module) = (go("io_map.toml"), go(PER_MODULE));
            assert_eq!(drive.metering.energy, EnergyMetering::PerDrive);
            assert_eq!(module.metering.energy, EnergyMetering::PerModule);
            for (k, &(tol_mean, tol_max)) in tolerance.iter().enumerate() {
                // The first 20 s: the co-metered drives' power is being learned.
                let (mean, max, n) = cycle_errors(&drive.cycles[k], &module.cycles[k], 20.0);
                println!(
                    "{name}, {controller}, pump {}: {n} cycles, error mean {:.3} %, max {:.3} %, blind intervals {}",
                    k + 1,
                    100.0 * mean,
                    100.0 * max,
                    module.blind[k]
                );
                assert!(n >= 20, "{name}, {controller}, pump {}: {n} cycles", k + 1);
                assert!(
                    mean <= tol_mean && max <= tol_max,
                    "{name}, {controller}, pump {}: error mean {mean}, max {max}",
                    k + 1
                );
            }
        }
    }
}

#[test]
fn episode_energy_matches_per_drive_truth() {
    // Σ e per episode (eq. 35's energy term, rotary feeder's share subtracted by the
    // learned baseline) and the device's total, per module against per drive.
    for (name, scenario) in scenarios() {
        let go = |map| {
            run(
                map,
                &scenario,
                PaperBaseline::new(PaperBaselineConfig::default()),
                12_000,
            )
        };
        let (drive, module) = (go("io_map.toml"), go(PER_MODULE));
        assert_eq!(drive.episodes.len(), module.episodes.len());
        let (mut worst, mut sum, mut compared): (f64, f64, usize) = (0.0, 0.0, 0);
        // After the first three episodes (measured: the pumps run before their co-metered
        // drive's power in each state is known, so those episodes are not good per module),
        // an episode good per drive is good per module too.
        for (d, m) in drive.episodes.iter().zip(&module.episodes).skip(3) {
            if !d.good {
                continue;
            }
            assert!(
                m.good,
                "{name}: episode {} not good per module (blind {:?})",
                d.index, module.blind
            );
            compared += 1;
            // The device's total (evaluation) does not depend on the metering.
            assert_eq!(d.energy_total_kj, m.energy_total_kj);
            let error = (m.energy_kj - d.energy_kj).abs() / d.energy_kj;
            worst = worst.max(error);
            sum += error;
        }
        let mean = sum / compared.max(1) as f64;
        println!(
            "{name}: Σe per episode over {compared} episodes, error mean {:.3} %, max {:.3} %",
            100.0 * mean,
            100.0 * worst
        );
        assert!(compared >= 60, "{name}: {compared} episodes compared");
        // The max is the episode of the drift's demand step (the rotary feeder's baseline
        // catching up): 2.5 % measured.
        assert!(
            mean < 0.001 && worst < 0.03,
            "{name}: Σe per episode off by {mean} on average, {worst} at most"
        );
    }
}

/// `ecoscan train` on the per-module map learns what it learns on the per-drive map: nominal
/// plant, seeds 0 to 3, 300 episodes. The baselines read no energy meter: their figures are
/// the same to the bit. The learner's reward and cycle credit use the estimated pump shares:
/// its energy per litre over the last 50 episodes (× the limit, mean over the seeds) within
/// 1 % of the per-drive map's, no spill, no shortfall. (The full experiment, 10 seeds with
/// drift: README, "Energy metering".)
#[test]
fn training_per_module_matches_per_drive() {
    use ecoscan::train::{ControllerSummary, run_jobs, summarize};
    let o = common::train_options(300, 4);
    let summary = |map: &str| {
        let map = load_map(&Path::new(env!("CARGO_MANIFEST_DIR")).join(map)).expect("map");
        let results = run_jobs(&map, &o).expect("runs");
        summarize(&results, &o, o.seeds, map.plant())
    };
    let (drive, module) = (summary("io_map.toml"), summary(PER_MODULE));
    println!(
        "learner × limit: per drive {:.4}, per module {:.4}; rule {:.4}; paper-baseline {:.4}",
        drive.energy_vs_limit,
        module.energy_vs_limit,
        drive.rule_vs_limit,
        drive.paper_baseline_vs_limit
    );
    // The device's total (evaluation) is the same to the bit; the supply energy per module is
    // the estimate's.
    for (d, m) in [
        (&drive.paper_baseline, &module.paper_baseline),
        (&drive.rule, &module.rule),
    ] {
        assert_eq!(d.energy_j_per_l, m.energy_j_per_l);
        let supply = |s: &ControllerSummary| s.supply_energy_kj_per_episode.mean;
        assert!((supply(m) - supply(d)).abs() < 1e-4 * supply(d));
    }
    let off = (module.energy_vs_limit - drive.energy_vs_limit).abs() / drive.energy_vs_limit;
    assert!(
        off < 0.01,
        "learner: per module {} vs per drive {}",
        module.energy_vs_limit,
        drive.energy_vs_limit
    );
    assert_eq!(module.learned.spill_l.mean, 0.0);
    assert_eq!(module.learned.shortfall_l.mean, 0.0);
}

fn map_check(file: &Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["map", "check"])
        .arg(file)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("ecoscan runs")
}

/// `tests/data/per_module_meters.toml` is `io_map.toml` without the per-drive energy counters,
/// and `map check` says how each map meters; a map with an incomplete set is refused, naming
/// what is missing and how to complete it.
#[test]
fn map_check_names_the_metering_and_refuses_an_incomplete_set() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let full = std::fs::read_to_string(root.join("io_map.toml")).expect("io_map.toml");
    let per_module = std::fs::read_to_string(root.join(PER_MODULE)).expect("per-module map");
    let signals = |text: &str| -> Vec<String> {
        text.lines()
            .filter_map(|l| l.strip_prefix("name = \""))
            .map(|n| n.trim_end_matches('"').to_owned())
            .collect()
    };
    let per_drive = runtime::metering::PER_DRIVE;
    let want: Vec<String> = signals(&full)
        .into_iter()
        .filter(|n| !per_drive.contains(&n.as_str()))
        .collect();
    assert_eq!(signals(&per_module), want);
    for (file, line) in [
        (
            "io_map.toml",
            "metering: energy metered per drive; instrument air metered and counted (unless a device `status` word says it does not count air)",
        ),
        (
            PER_MODULE,
            "metering: energy metered per module (pump shares estimated from each module's meter); instrument air metered and counted (unless a device `status` word says it does not count air)",
        ),
    ] {
        let out = map_check(&root.join(file));
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{file}: {stdout}");
        assert!(
            stdout.lines().any(|l| l == line),
            "{file}: {line:?} not in\n{stdout}"
        );
    }
    // One signal's `[[signal]]` block left out of `text`.
    let without = |text: &str, name: &str| {
        let at = text.find(&format!("name = \"{name}\"")).expect(name);
        let start = text[..at].rfind("[[signal]]").expect("block start");
        let end = text[at..].find("[[signal]]").map_or(text.len(), |e| at + e);
        format!("{}{}", &text[..start], &text[end..])
    };
    let dir = std::env::temp_dir().join(format!("ecoscan-metering-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let module_1_gone = without(&per_module, "energy_module_1");
    let cases = [
        (
            "one_module_missing.toml",
            module_1_gone,
            "one_module_missing.toml: energy metering incomplete: missing energy_belt_conveyor, energy_vibration_conveyor, energy_vacuum_pump_1, energy_vacuum_pump_2, energy_rotary_feeder, energy_module_1; map every per-drive counter (missing: energy_belt_conveyor, energy_vibration_conveyor, energy_vacuum_pump_1, energy_vacuum_pump_2, energy_rotary_feeder) or every per-module counter (missing: energy_module_1)",
        ),
        (
            "mixed.toml",
            without(&full, "energy_vacuum_pump_2"),
            "mixed.toml: energy metering incomplete: missing energy_vacuum_pump_2; the per-module counters are complete but some per-drive ones are mapped: map the rest per drive (energy_vacuum_pump_2) or remove the per-drive ones",
        ),
        (
            "air.toml",
            without(&per_module, "air_energy_vacuum_pump_1"),
            "air.toml: instrument air metering incomplete: missing air_energy_vacuum_pump_1; map the rest (air_energy_vacuum_pump_1) to meter air, or none of them to leave it uncounted",
        ),
    ];
    for (name, text, want) in cases {
        let file = dir.join(name);
        std::fs::write(&file, text).expect("write");
        let out = map_check(&file);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name} accepted");
        assert!(stderr.contains(want), "{name}: {want:?} not in\n{stderr}");
    }
    // No air counters at all: accepted, air not counted.
    let file = dir.join("no_air.toml");
    let no_air = runtime::metering::AIR
        .iter()
        .fold(per_module.clone(), |t, n| without(&t, n));
    std::fs::write(&file, no_air).expect("write");
    let out = map_check(&file);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("; instrument air not counted (no air counters)"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).expect("remove the temp dir");
}
