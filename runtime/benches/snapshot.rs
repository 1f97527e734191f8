//! The cost of the live snapshot for the shipped io_map: one publish (what the scan adds
//! at its end) and one read (what a reader thread pays, off the scan). A whole scan with a
//! snapshot attached is in the `scan_logic` bench.
//!
//! Run: `cargo bench -p runtime --bench snapshot`

use core::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use runtime::control::InterlockId;
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::snapshot::{InterlockLive, Publish, Snapshot, SnapshotView};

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

criterion_group!(benches, publish_and_read);
criterion_main!(benches);
