//! The cost of the live snapshot for the shipped io_map: one publish (what the scan adds
//! at its end), one read (what a reader thread pays, off the scan), and a whole scan over
//! the in-memory register bank without and with a snapshot attached.
//!
//! Run: `cargo bench -p runtime --bench snapshot`

use core::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use runtime::control::{InterlockId, Rule};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, ScanConfig, Scanner};
use runtime::snapshot::{InterlockLive, Publish, Snapshot, SnapshotView};
use runtime::timing;
use runtime::transport::MemoryBank;

fn shipped_map() -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    match IoMap::load(&path, required_signals(false)) {
        Ok(m) => m,
        Err(e) => panic!("{e}"),
    }
}

fn publish_and_read(c: &mut Criterion) {
    let map = shipped_map();
    let snapshot = Snapshot::new(&map);
    let mut view = SnapshotView::new(&snapshot);
    let interlocks: [InterlockLive; InterlockId::COUNT] =
        core::array::from_fn(|i| view.interlocks[i]);
    eprintln!(
        "shipped map: {} signals, {} device(s), {} interlocks",
        snapshot.signals(),
        snapshot.devices(),
        InterlockId::COUNT
    );
    let mut k = 0u64;
    c.bench_function("snapshot/publish", |b| {
        b.iter(|| {
            k += 1;
            view.scan.scans = k;
            snapshot.publish(black_box(&Publish {
                tags: &view.tags,
                devices: &view.devices,
                interlocks: &interlocks,
                controller: view.controller,
                scan: view.scan,
            }))
        })
    });
    let mut out = SnapshotView::new(&snapshot);
    c.bench_function("snapshot/read_into", |b| {
        b.iter(|| black_box(snapshot.read_into(&mut out)))
    });
}

fn scan_with_and_without(c: &mut Criterion) {
    let map = shipped_map();
    for attached in [false, true] {
        let mut bank = MemoryBank::for_map(&map);
        let config = ScanConfig {
            clock: Clock::Realtime { speed: 1.0 },
            ..ScanConfig::default()
        };
        let mut scanner = match Scanner::new(&map, Rule::new(Default::default()), config) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
        if attached && let Err(e) = scanner.attach_snapshot(Arc::new(Snapshot::new(&map))) {
            panic!("{e}");
        }
        let name = if attached {
            "scanner_scan/memory_bank+snapshot"
        } else {
            "scanner_scan/memory_bank"
        };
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
    }
}

criterion_group!(benches, publish_and_read, scan_with_and_without);
criterion_main!(benches);
