//! One scan's logic time: the control program (controller decision every K scans, pump
//! sequences, interlocks) alone, and a whole scan over the in-memory register bank
//! (read, decode, control program, encode, write) with the default io_map, without and with
//! a live snapshot attached ([`runtime::snapshot`]).
//!
//! Run: `cargo bench -p runtime --bench scan_logic`

use core::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use runtime::control::{ControlConfig, ControlProgram, PaperBaseline, ProcessInputs, Rule, Signal};
use runtime::episode::{Counter, MeterCounters};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, ScanConfig, Scanner};
use runtime::snapshot::Snapshot;
use runtime::timing;
use runtime::transport::MemoryBank;

fn inputs(k: u32) -> ProcessInputs {
    // Levels sweep so that hysteresis, pump starts and interlocks all take their branches.
    let phase = f64::from(k % 2000) / 2000.0;
    let counter = |raw: u32| Counter::counts(raw, 0.1);
    ProcessInputs {
        buffer_2_empty: Signal::good(phase < 0.1),
        buffer_2_full: Signal::good(phase > 0.8),
        buffer_3_empty: Signal::good(phase < 0.2),
        buffer_3_full: Signal::good(phase > 0.9),
        mini_hopper_1_level_pct: Signal::good(100.0 * phase),
        mini_hopper_2_level_pct: Signal::good(100.0 * (1.0 - phase)),
        buffer_1_level_pct: Signal::good(Some(50.0)),
        buffer_2_level_pct: Signal::good(Some(100.0 * phase)),
        buffer_3_weight_kg: Signal::good(10.0 * phase),
        meters: Signal::good(MeterCounters {
            energy_total: Some(counter(k.wrapping_mul(97))),
            ..MeterCounters::default()
        }),
        ..ProcessInputs::good_default()
    }
}

fn control_program(c: &mut Criterion) {
    let config = ControlConfig::default();
    let table: Vec<ProcessInputs> = (0..4000).map(inputs).collect();
    let mut rule = ControlProgram::new(Rule::new(Default::default()), &config, 0.01);
    let mut k = 0usize;
    c.bench_function("control_program_scan/rule", |b| {
        b.iter(|| {
            let i = &table[k % table.len()];
            let out = rule.scan(k as f64 * 0.01, black_box(i));
            k += 1;
            black_box(out)
        })
    });
    let mut base = ControlProgram::new(PaperBaseline::new(Default::default()), &config, 0.01);
    let mut k = 0usize;
    c.bench_function("control_program_scan/paper-baseline", |b| {
        b.iter(|| {
            let i = &table[k % table.len()];
            let out = base.scan(k as f64 * 0.01, black_box(i));
            k += 1;
            black_box(out)
        })
    });
}

fn whole_scan_in_memory(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    let map = match IoMap::load(&path, required_signals(false)) {
        Ok(m) => m,
        Err(e) => panic!("{e}"),
    };
    // Without and with a live snapshot attached (published at the end of every scan).
    for (name, snapshot) in [
        ("scanner_scan/memory_bank", false),
        ("scanner_scan/memory_bank+snapshot", true),
    ] {
        let mut bank = MemoryBank::for_map(&map);
        let config = ScanConfig {
            clock: Clock::Realtime { speed: 1.0 },
            ..ScanConfig::default()
        };
        let mut scanner = match Scanner::new(&map, Rule::new(Default::default()), config) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
        if snapshot && let Err(e) = scanner.attach_snapshot(Arc::new(Snapshot::new(&map))) {
            panic!("{e}");
        }
        let mut k = 0u16;
        c.bench_function(name, |b| {
            b.iter(|| {
                // Move a level so the decode and logic see changing values.
                let ir = bank.input_registers_mut();
                ir[0] = k % 10_000;
                ir[1] = 10_000 - k % 10_000;
                k = k.wrapping_add(7);
                black_box(scanner.scan(&mut bank, timing::now_ns()))
            })
        });
        let s = scanner.stats();
        let pct = |h: &runtime::stats::Histogram| h.summary_us();
        eprintln!(
            "{name} phases over {} scans (µs): read {:?}\n  logic {:?}\n  write {:?}",
            s.exec.count(),
            pct(&s.read),
            pct(&s.logic),
            pct(&s.write)
        );
    }
}

criterion_group!(benches, control_program, whole_scan_in_memory);
criterion_main!(benches);
