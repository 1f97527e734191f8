//! The training time README's Benchmarks state (target < 10 s): `ecoscan train`'s 450
//! episodes × 10 seeds × 3 controllers (no pictures, no retain files) on this machine, and
//! one learner seed alone.
//!
//! `cargo bench --bench train`

use core::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use ecoscan::train::{TrainConfig, TrainOptions, TrainScenario, load_map, run_jobs};

fn options(seeds: u32) -> TrainOptions {
    TrainOptions {
        episodes: 450,
        seeds,
        config: TrainConfig::default(),
        scenario: TrainScenario::nominal(),
        threads: 0,
        retain_dir: None,
        retain_every: 50,
        resume: false,
        progress: false,
        kill_after: None,
    }
}

fn train(c: &mut Criterion) {
    let map = load_map(&Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml"))
        .expect("the repository's io_map.toml is valid");
    let mut g = c.benchmark_group("train");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.bench_function("450_episodes_x_10_seeds_x_3_controllers", |b| {
        let o = options(10);
        b.iter(|| black_box(run_jobs(&map, &o).expect("runs")))
    });
    g.bench_function("450_episodes_x_1_seed_x_3_controllers", |b| {
        let o = options(1);
        b.iter(|| black_box(run_jobs(&map, &o).expect("runs")))
    });
    g.finish();
}

criterion_group!(benches, train);
criterion_main!(benches);
