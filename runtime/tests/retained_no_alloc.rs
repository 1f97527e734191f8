//! The control program with the retained learner allocates nothing in its scans: decisions,
//! the per-decision and the cycle-level learning, the pump-cycle measurement, and the
//! hand-over of a snapshot to the retain writer at episode ends.
//!
//! Proven with a counting global allocator, armed per thread (the writer thread, which does
//! allocate and write the file, is not counted). This test binary's allocator is the only
//! `unsafe` here: it forwards to the system allocator unchanged.

use runtime::control::learned::{Learned, LearnedConfig, SignalRanges};
use runtime::control::retained::RetainedLearner;
use runtime::control::{ControlConfig, ControlProgram, Controller, PlantConstants};
use runtime::control::{ProcessInputs, Signal};
use runtime::episode::{Counter, EpisodeRecord, MeterCounters};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// Inputs of a plant at `t` s: levels that move, meters that count up (so rewards and pump
/// cycles are real numbers).
fn inputs(t: f64) -> ProcessInputs {
    let wave = |period: f64, lo: f64, hi: f64| lo + (hi - lo) * (0.5 + 0.5 * (t / period).sin());
    let counter = |per_s: f64| Counter::counts((t * per_s) as u32, 0.1);
    ProcessInputs {
        buffer_2_full: Signal::good(wave(40.0, 0.0, 1.0) > 0.7),
        buffer_3_full: Signal::good(wave(55.0, 0.0, 1.0) > 0.8),
        mini_hopper_1_level_pct: Signal::good(wave(7.0, 20.0, 80.0)),
        mini_hopper_2_level_pct: Signal::good(wave(11.0, 20.0, 80.0)),
        buffer_1_level_pct: Signal::good(Some(50.0)),
        buffer_2_level_pct: Signal::good(Some(wave(13.0, 30.0, 70.0))),
        buffer_3_weight_kg: Signal::good(wave(17.0, 2.0, 6.0)),
        meters: Signal::good(MeterCounters {
            energy_vacuum_pump_1: Some(counter(3050.0)),
            energy_vacuum_pump_2: Some(counter(4560.0)),
            energy_belt_conveyor: Some(counter(500.0)),
            energy_total: Some(counter(9000.0)),
            ..MeterCounters::default()
        }),
        ..ProcessInputs::good_default()
    }
}

#[test]
fn scans_with_the_retained_learner_allocate_nothing() {
    let dir = std::env::temp_dir().join(format!("ecoscan-retained-alloc-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("learner.retain");
    let plant = PlantConstants::default();
    let learned = Learned::new(
        LearnedConfig {
            ranges: SignalRanges::of(&plant),
            ..LearnedConfig::default()
        },
        3,
    )
    .expect("valid");
    let (retained, loaded) = RetainedLearner::open(learned, &file, 2).expect("open");
    assert_eq!(loaded, None);
    let mut program = ControlProgram::new(retained, &ControlConfig::default(), 0.1);
    let record = EpisodeRecord::default();
    // 300 plant seconds at 100 ms: 600 decisions, 20 episodes, 10 snapshot hand-overs.
    let n = allocations(|| {
        for k in 0..3000u32 {
            let t = f64::from(k) * 0.1;
            program.scan(t, &inputs(t));
            if k % 150 == 149 {
                program.controller_mut().episode_end(&record);
            }
        }
    });
    assert_eq!(n, 0, "allocations in 3000 scans");
    let c = program.controller().learned().counters();
    assert!(c.updates > 500, "{c:?}");
    assert!(c.cycle_updates > 5, "{c:?}");
    let counts = program.controller_mut().finish().expect("final save");
    assert_eq!(counts.episodes, 20);
    assert!(counts.background_saves + counts.skipped >= 9, "{counts:?}");
    let r = runtime::retain::load(&file)
        .expect("readable")
        .expect("written");
    assert_eq!(r.episodes, 20);
    let _ = std::fs::remove_dir_all(&dir);
}
