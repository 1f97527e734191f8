//! `ecoscan train` end to end through the library: learning happens, runs are deterministic,
//! the baselines are where the physics says.

mod common;

use common::train_options;
use ecoscan::train::{JobResult, TrainScenario, load_map, run_jobs, summarize};

fn map() -> runtime::io_map::IoMap {
    load_map(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml"))
        .expect("the repository's io_map.toml is valid")
}

/// Inventory-corrected energy per litre (J/L) of one job over episodes `from..=to`.
fn j_per_l(job: &JobResult, from: u32, to: u32) -> f64 {
    let w = job
        .lines
        .iter()
        .filter(|l| (from..=to).contains(&l.episode));
    let (e, v) = w.fold((0.0, 0.0), |(e, v), l| {
        (e + l.energy_corrected_kj, v + l.volume_l)
    });
    1000.0 * e / v
}

/// Seed 0, 120 episodes (30 plant minutes): the learner's energy per litre over its last 20
/// episodes is at least 15 % below its first 20 (measured: 1.56 → 1.13 × the limit),
/// with no spill and no shortfall.
#[test]
fn the_learner_gets_cheaper_than_its_first_episodes() {
    let results = run_jobs(&map(), &train_options(120, 1)).expect("runs");
    let learner = results
        .iter()
        .find(|j| j.controller == "learner")
        .expect("a learner job");
    let first = j_per_l(learner, 1, 20);
    let last = j_per_l(learner, 101, 120);
    assert!(
        last <= 0.85 * first,
        "first 20 episodes {first:.1} J/L, last 20 {last:.1} J/L"
    );
    let spill: f64 = learner.lines.iter().map(|l| l.spill_l).sum();
    let short: f64 = learner.lines.iter().map(|l| l.shortfall_l).sum();
    assert_eq!((spill, short), (0.0, 0.0));
}

/// The same seeds give the same numbers, bit for bit, whatever the thread schedule.
#[test]
fn same_seeds_same_results() {
    let map = map();
    let mut o = train_options(30, 3);
    let a = run_jobs(&map, &o).expect("runs");
    o.threads = 1;
    let b = run_jobs(&map, &o).expect("runs");
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.controller, x.seed), (y.controller, y.seed));
        assert_eq!(x.lines, y.lines, "{} seed {}", x.controller, x.seed);
    }
    let sa = serde_json::to_string(&summarize(&a, &o, 3, map.plant())).expect("json");
    let sb = serde_json::to_string(&summarize(&b, &o, 3, map.plant())).expect("json");
    assert_eq!(sa, sb);
}

/// The baselines on the nominal plant, inventory-corrected, after their start-up: both within
/// 1 % of the energy limit (the physics helper's own measurement puts a full-cycle rule
/// within 2 %), so the largest saving any controller can show against `paper-baseline` is
/// small; the summary says so.
#[test]
fn baselines_sit_at_the_limit_on_the_nominal_plant() {
    let o = train_options(100, 1);
    let results = run_jobs(&map(), &o).expect("runs");
    let s = summarize(&results, &o, 1, map().plant());
    assert!(
        (s.paper_baseline_vs_limit - 1.0).abs() < 0.01,
        "{}",
        s.paper_baseline_vs_limit
    );
    assert!((s.rule_vs_limit - 1.0).abs() < 0.01, "{}", s.rule_vs_limit);
    assert!(s.possible_reduction_vs_paper_baseline_pct.abs() < 1.0);
    assert!(
        (s.energy_limit_j_per_l - 4179.6).abs() < 0.1,
        "{}",
        s.energy_limit_j_per_l
    );
    // What the baselines prime the pumps for, from the pump-cycle columns: the full useful
    // on-time of each (4.575 s runs to the 4.6 s scan at 100 ms scans; 9.5 s exactly).
    for (name, c) in [("paper-baseline", &s.paper_baseline), ("rule", &s.rule)] {
        for (pump, got, want) in [
            (1, c.vacuum_pump_1_mean_on_s.mean, 4.6),
            (2, c.vacuum_pump_2_mean_on_s.mean, 9.5),
        ] {
            assert!((got - want).abs() < 1e-6, "{name} pump {pump}: {got} s");
        }
    }
    let base = results
        .iter()
        .find(|j| j.controller == "paper-baseline")
        .expect("a baseline job");
    let cycles: u64 = base.lines.iter().map(|l| l.pump_cycles[0]).sum();
    // 100 episodes × 1.5 L at 2.124 L per full cycle of pump 1, give or take the stock.
    assert!((60..=80).contains(&cycles), "pump 1 cycles {cycles}");
}

/// The full nominal run (450 episodes × 10 seeds), checked against the targets README states:
/// mean over seeds ≤ 1.05 × the energy limit, within 3 % of `rule`, zero spill and shortfall,
/// settled by episode 250. About 5 s in release:
/// `cargo test --release --test train_learning -- --ignored`
#[test]
#[ignore]
fn full_run_meets_the_nominal_targets() {
    let o = train_options(450, 10);
    let results = run_jobs(&map(), &o).expect("runs");
    let s = summarize(&results, &o, 10, map().plant());
    assert!(s.energy_vs_limit <= 1.05, "{}", s.energy_vs_limit);
    assert!(
        s.energy_reduction_vs_rule_pct >= -3.0,
        "{}",
        s.energy_reduction_vs_rule_pct
    );
    assert_eq!(s.learned.spill_l.mean, 0.0);
    assert_eq!(s.learned.shortfall_l.mean, 0.0);
    assert!(
        s.settled_episode.is_some_and(|e| e <= 250),
        "{:?}",
        s.settled_episode
    );
}

/// The full drift run (450 nominal episodes, then pump 1 conveys 30 % faster, pump 2
/// 30 % slower and the demand rises 20 %, for 150 more; 10 seeds): the learner re-settles to
/// ≤ 1.05 × the drifted plant's limit within 100 episodes of the change and ends below both
/// fixed programs, with zero spill and shortfall. About 5 s in release:
/// `cargo test --release --test train_learning -- --ignored`
#[test]
#[ignore]
fn full_drift_run_meets_the_drift_target() {
    let mut o = train_options(450, 10);
    o.scenario = TrainScenario::drift(450, o.config.scan.episode_s);
    o.episodes = 600;
    let results = run_jobs(&map(), &o).expect("runs");
    let s = summarize(&results, &o, 10, map().plant());
    assert!(
        s.resettled_episodes_after_change.is_some_and(|e| e <= 100),
        "{:?}",
        s.resettled_episodes_after_change
    );
    assert!(s.energy_vs_limit <= 1.05, "{}", s.energy_vs_limit);
    assert!(s.energy_vs_limit < s.paper_baseline_vs_limit.min(s.rule_vs_limit));
    assert_eq!(s.learned.spill_l.mean, 0.0);
    assert_eq!(s.learned.shortfall_l.mean, 0.0);
}
