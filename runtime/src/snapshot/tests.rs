//! The snapshot's own tests: exact round trips, the seqlock's checks, and a writer and a
//! reader thread racing.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use super::*;
use crate::process::required_signals;

fn shipped_map() -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    IoMap::load(&path, required_signals(false)).unwrap_or_else(|e| panic!("io_map.toml: {e}"))
}

/// The view's values bit for bit (NaN included), as `(name, bits)` pairs.
fn bits(v: &SnapshotView) -> Vec<(String, u64)> {
    let mut out = vec![("sequence".to_owned(), v.sequence)];
    for (i, t) in v.tags.iter().enumerate() {
        out.push((format!("tag {i} value"), t.value.to_bits()));
        out.push((format!("tag {i} raw"), u64::from(t.raw)));
        out.push((
            format!("tag {i} quality"),
            u64::from(quality_code(t.quality)),
        ));
        out.push((format!("tag {i} time"), t.time_ns));
    }
    for (i, d) in v.devices.iter().enumerate() {
        out.push((format!("device {i} link"), u64::from(d.link.code())));
        out.push((format!("device {i} reconnects"), d.reconnects));
        out.push((format!("device {i} failed"), d.failed_requests));
    }
    for (i, l) in v.interlocks.iter().enumerate() {
        out.push((format!("interlock {i} active"), u64::from(l.active)));
        out.push((format!("interlock {i} trips"), l.trips));
    }
    let c = &v.controller;
    let a = &c.action;
    for (name, x) in [
        ("pump 1 priming", a.vacuum_pump_1_priming_s),
        ("pump 2 priming", a.vacuum_pump_2_priming_s),
        ("belt rpm", a.belt_conveyor_rpm),
        ("sigma", c.exploration_sigma),
        ("plant time", c.plant_time_s),
        ("energy", c.energy_kj),
        ("energy per litre", c.episode_energy_per_litre_j),
        ("exec", v.scan.exec_last_us),
        ("p50", v.scan.lateness_p50_us),
        ("p99", v.scan.lateness_p99_us),
        ("max", v.scan.lateness_max_us),
    ] {
        out.push((name.to_owned(), x.to_bits()));
    }
    for (name, x) in [
        ("vibration", u64::from(a.vibration_conveyor_on)),
        ("episode", c.episode),
        ("scans", v.scan.scans),
        ("overruns", v.scan.overruns),
        ("missed", v.scan.missed_cycles),
        ("comm lost", v.scan.comm_lost_cycles),
    ] {
        out.push((name.to_owned(), x));
    }
    out
}

/// [`bits`] without the names.
fn cells(v: &SnapshotView) -> Vec<u64> {
    bits(v).into_iter().map(|(_, b)| b).collect()
}

/// A publish of `view`'s contents.
fn publish_view(s: &Snapshot, v: &SnapshotView) {
    let interlocks: [InterlockLive; InterlockId::COUNT] = core::array::from_fn(|i| v.interlocks[i]);
    s.publish(&Publish {
        tags: &v.tags,
        devices: &v.devices,
        interlocks: &interlocks,
        controller: v.controller,
        scan: v.scan,
    });
}

#[test]
fn every_value_round_trips_exactly() {
    let map = shipped_map();
    let s = Snapshot::new(&map);
    assert_eq!(s.signals(), map.signals().len());
    assert_eq!(s.devices(), map.devices().len());
    let mut want = SnapshotView::new(&s);
    // Every quality, the non-finite values, signed zero, bools, the extremes of raw and time.
    let table = [
        (1.0, 1, Quality::Good, 1),
        (0.0, 0, Quality::Stale, 2),
        (f64::NAN, 0x7fc0_0000, Quality::Bad, 3),
        (f64::INFINITY, u32::MAX, Quality::CommLost, u64::MAX),
        (f64::NEG_INFINITY, 0x8000_0000, Quality::Good, 0),
        (-0.0, 0, Quality::Good, 5),
        (f64::MIN_POSITIVE, 17, Quality::Stale, 6),
        (-1.5e300, 65535, Quality::Bad, 7),
    ];
    for (i, tag) in want.tags.iter_mut().enumerate() {
        let (value, raw, quality, time_ns) = table[i % table.len()];
        *tag = Tag {
            value,
            raw,
            quality,
            time_ns,
        };
    }
    for d in &mut want.devices {
        *d = DeviceLive {
            link: LinkState::Lost,
            reconnects: u64::MAX,
            failed_requests: 3,
        };
    }
    for (i, l) in want.interlocks.iter_mut().enumerate() {
        *l = InterlockLive {
            active: i.is_multiple_of(2),
            trips: i as u64 * 1000 + 1,
        };
    }
    want.controller = ControllerLive {
        action: Action {
            vacuum_pump_1_priming_s: 9.5,
            vacuum_pump_2_priming_s: -0.0,
            belt_conveyor_rpm: 1499.999,
            vibration_conveyor_on: true,
        },
        exploration_sigma: f64::NAN,
        episode: 41,
        plant_time_s: 615.01,
        energy_kj: f64::INFINITY,
        episode_energy_per_litre_j: f64::NAN,
    };
    want.scan = ScanLive {
        scans: 61_501,
        overruns: 2,
        missed_cycles: u64::MAX,
        comm_lost_cycles: 44,
        exec_last_us: 312.25,
        lateness_p50_us: 11.0,
        lateness_p99_us: f64::NEG_INFINITY,
        lateness_max_us: 1e-300,
    };
    assert!(
        !s.read_into(&mut SnapshotView::new(&s)),
        "nothing published yet"
    );
    assert_eq!(s.sequence(), 0);
    publish_view(&s, &want);
    want.sequence = 2;
    let mut got = SnapshotView::new(&s);
    assert!(s.read_into(&mut got));
    assert_eq!(bits(&got), bits(&want));
    // Each link state too.
    for (k, link) in [LinkState::Unknown, LinkState::Up, LinkState::Lost]
        .into_iter()
        .enumerate()
    {
        want.devices[0].link = link;
        publish_view(&s, &want);
        want.sequence = 4 + 2 * k as u64;
        assert!(s.read_into(&mut got));
        assert_eq!(got.devices[0].link, link);
        assert_eq!(bits(&got), bits(&want));
    }
}

#[test]
fn a_publish_in_progress_fails_every_try_and_a_foreign_view_is_resized() {
    let map = shipped_map();
    let s = Snapshot::new(&map);
    let v = SnapshotView::new(&s);
    publish_view(&s, &v);
    assert_eq!(s.sequence(), 2);
    // A writer stopped between its two increments: the sequence is odd.
    s.seq.fetch_add(1, Ordering::Relaxed);
    let mut got = SnapshotView::new(&s);
    assert!(!s.read_into(&mut got));
    s.seq.fetch_add(1, Ordering::Release);
    assert!(s.read_into(&mut got));
    assert_eq!(got.sequence, 4);
    // A view of no signal and no device (made for another snapshot) is resized.
    let mut other = got.clone();
    other.tags.clear();
    other.devices.clear();
    other.interlocks.clear();
    assert!(s.read_into(&mut other));
    assert_eq!(bits(&other), bits(&got));
}

#[test]
fn a_reader_racing_the_writer_sees_whole_scans_only() {
    // The writer publishes scans 1..=SCANS, every cell derived from the scan number, with a
    // pause between publishes (a scan's publish is a small part of its cycle); the reader
    // reads all along and checks that every successful read is one scan's, whole, and that
    // most reads succeed.
    const SCANS: u64 = 5_000;
    let map = shipped_map();
    let s = Arc::new(Snapshot::new(&map));
    let done = Arc::new(AtomicBool::new(false));
    let writer = {
        let (s, done) = (Arc::clone(&s), Arc::clone(&done));
        std::thread::spawn(move || {
            let mut v = SnapshotView::new(&s);
            for k in 1..=SCANS {
                fill(&mut v, k);
                publish_view(&s, &v);
                std::thread::sleep(WRITER_PAUSE);
            }
            done.store(true, Ordering::Release);
        })
    };
    let (mut view, mut want) = (SnapshotView::new(&s), SnapshotView::new(&s));
    // Until the first publish every read fails: not counted.
    while s.sequence() == 0 {
        core::hint::spin_loop();
    }
    let (mut reads, mut ok, mut last) = (0u64, 0u64, 0u64);
    let mut distinct = 0u64;
    while !done.load(Ordering::Acquire) {
        // A reader polls (a server samples at its own rate), it does not spin on the lock.
        std::thread::sleep(READER_PAUSE);
        reads += 1;
        if !s.read_into(&mut view) {
            continue;
        }
        ok += 1;
        let k = view.scan.scans;
        assert_eq!(view.sequence, 2 * k, "sequence of scan {k}");
        fill(&mut want, k);
        want.sequence = view.sequence;
        let (got_bits, want_bits) = (cells(&view), cells(&want));
        if let Some(i) = (0..got_bits.len()).find(|&i| got_bits[i] != want_bits[i]) {
            panic!(
                "a read mixing scans: {} is {:#x}, scan {k} wrote {:#x}",
                bits(&view)[i].0,
                got_bits[i],
                want_bits[i]
            );
        }
        assert!(k >= last, "scan {k} read after scan {last}");
        distinct += u64::from(k > last);
        last = k;
    }
    writer.join().expect("the writer thread");
    assert!(reads >= 1000, "{reads} reads");
    eprintln!("{ok} of {reads} reads succeeded, {distinct} scans followed");
    assert!(
        ok * 100 >= reads * 90,
        "only {ok} of {reads} reads succeeded"
    );
    assert!(distinct >= 100, "the reader followed {distinct} scans");
}

/// The writer's pause between publishes (a real scan's is its whole cycle, 10 ms). A
/// sleep, not a spin: on a loaded machine a spinning writer is preempted in mid-publish.
const WRITER_PAUSE: std::time::Duration = std::time::Duration::from_micros(50);

/// The reader's pause between reads.
const READER_PAUSE: std::time::Duration = std::time::Duration::from_micros(20);

/// Every cell of `v` derived from scan `k`.
fn fill(v: &mut SnapshotView, k: u64) {
    let x = k as f64;
    for (i, t) in v.tags.iter_mut().enumerate() {
        *t = Tag {
            value: x + i as f64,
            raw: k as u32 ^ i as u32,
            quality: quality_of((k % 4) as u8),
            time_ns: k * 1000 + i as u64,
        };
    }
    for (i, d) in v.devices.iter_mut().enumerate() {
        *d = DeviceLive {
            link: LinkState::from_code((k % 3) as u8),
            reconnects: k + i as u64,
            failed_requests: 2 * k,
        };
    }
    for (i, l) in v.interlocks.iter_mut().enumerate() {
        *l = InterlockLive {
            active: (k + i as u64).is_multiple_of(2),
            trips: k * 7 + i as u64,
        };
    }
    v.controller = ControllerLive {
        action: Action {
            vacuum_pump_1_priming_s: x,
            vacuum_pump_2_priming_s: x + 0.5,
            belt_conveyor_rpm: -x,
            vibration_conveyor_on: !k.is_multiple_of(2),
        },
        exploration_sigma: x / 3.0,
        episode: k / 10,
        plant_time_s: x * 0.01,
        energy_kj: x * 1.5,
        episode_energy_per_litre_j: x * 2.5,
    };
    v.scan = ScanLive {
        scans: k,
        overruns: k / 2,
        missed_cycles: k / 3,
        comm_lost_cycles: k / 5,
        exec_last_us: x * 0.25,
        lateness_p50_us: x * 0.5,
        lateness_p99_us: x * 0.75,
        lateness_max_us: x,
    };
}
