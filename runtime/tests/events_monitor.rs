//! The scan's events ([`runtime::events`]): a lost and restored link, the device's
//! watchdog and the safe state are told once each, with the failed request named by
//! function, address range and signals; a full queue drops and counts events; and scans
//! with the monitor attached allocate nothing, events and drops included.
//!
//! On the in-memory register bank of the default map with the virtual clock. This test
//! binary's counting allocator is its only `unsafe`: it forwards to the system allocator.

use std::sync::Arc;
use std::time::Duration;

use runtime::control::Rule;
use runtime::control::RuleConfig;
use runtime::events::{
    self, Describer, Event, EventReceiver, LinkState, LiveStatus, Monitor, Phase, Received,
    Severity,
};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, ScanConfig, Scanner};
use runtime::snapshot::{Snapshot, SnapshotView};
use runtime::transport::{MemoryBank, TransportError};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

fn map() -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    IoMap::load(&path, required_signals(true)).unwrap_or_else(|e| panic!("io_map.toml: {e}"))
}

fn scanner(map: &IoMap) -> Scanner<Rule> {
    let config = ScanConfig {
        clock: Clock::Virtual,
        ..ScanConfig::default()
    };
    Scanner::new(map, Rule::new(RuleConfig::default()), config).unwrap_or_else(|e| panic!("{e}"))
}

fn drain(rx: &EventReceiver) -> Vec<Event> {
    let mut out = Vec::new();
    while let Received::Event(e) = rx.next(Duration::ZERO) {
        out.push(e);
    }
    out
}

fn watchdog_address(map: &IoMap) -> usize {
    let id = map
        .signal("watchdog_tripped")
        .expect("the default map has the watchdog bit");
    usize::from(map[id].address)
}

#[test]
fn every_change_of_state_is_one_event_naming_its_request() {
    let map = map();
    let mut bank = MemoryBank::for_map(&map);
    let mut s = scanner(&map);
    let (tx, rx) = events::channel(64);
    let live = Arc::new(LiveStatus::default());
    s.attach_monitor(Monitor::new(tx, Arc::clone(&live)));
    let describer = Describer::new(map.clone(), s.image().plan().clone());
    let watchdog = watchdog_address(&map);

    for _ in 0..10 {
        s.scan(&mut bank, 0);
    }
    bank.set_connected(false);
    for _ in 0..3 {
        s.scan(&mut bank, 0);
    }
    assert_eq!(live.read().link(), LinkState::Lost);
    bank.set_connected(true);
    for _ in 0..5 {
        s.scan(&mut bank, 0);
    }
    bank.discrete_inputs_mut()[watchdog] = true;
    s.scan(&mut bank, 0);
    s.scan(&mut bank, 0);
    bank.discrete_inputs_mut()[watchdog] = false;
    s.scan(&mut bank, 0);
    s.write_safe_state(&mut bank, 0).expect("the bank confirms");
    let status = live.read();
    assert_eq!((status.scans, status.link()), (21, LinkState::Up));
    assert_eq!(status.events_dropped, 0);

    // The interlocks' first trips come in between; the rest is one event per change.
    let all = drain(&rx);
    let changes: Vec<Event> = all
        .iter()
        .copied()
        .filter(|e| {
            !matches!(
                e,
                Event::InterlockFirstTrip { .. }
                    | Event::ActuatorUncommanded { .. }
                    | Event::ActuatorCommanded { .. }
            )
        })
        .collect();
    // The only device lost: no actuator commanded for its 3 lost scans, each told once.
    let uncommanded: Vec<(u64, u64)> = all
        .iter()
        .filter_map(|e| match *e {
            Event::ActuatorUncommanded { scan, .. } => Some((scan, 0)),
            Event::ActuatorCommanded {
                scan,
                uncommanded_scans,
                ..
            } => Some((scan, uncommanded_scans)),
            _ => None,
        })
        .collect();
    assert_eq!(
        uncommanded,
        [
            (10, 0),
            (10, 0),
            (10, 0),
            (10, 0),
            (13, 3),
            (13, 3),
            (13, 3),
            (13, 3)
        ]
    );
    assert_eq!(changes.len(), 6, "{changes:#?}");
    assert_eq!(
        changes[0],
        Event::Connected {
            scan: 0,
            device: runtime::io_map::DeviceId::FIRST
        }
    );
    let Event::LinkLost {
        scan: 10,
        request: Some(request),
        connect: None,
        ..
    } = changes[1]
    else {
        panic!("{:?}", changes[1]);
    };
    assert_eq!(request.phase, Phase::Step);
    assert!(matches!(request.error, TransportError::Disconnected { .. }));
    let (severity, text) = describer.describe(&changes[1]);
    assert_eq!(severity, Severity::Error);
    assert!(text.contains("link lost at scan 10"), "{text}");
    assert!(
        text.contains("not connected — request FC 16 WriteMultipleRegisters holding_register"),
        "{text}"
    );
    assert!(text.ends_with("[step]"), "{text}");
    assert!(
        matches!(
            changes[2],
            Event::LinkRestored {
                scan: 13,
                lost_scans: 3,
                ..
            }
        ),
        "{:?}",
        changes[2]
    );
    assert_eq!(changes[3], Event::WatchdogTripped { scan: 18 });
    assert_eq!(changes[4], Event::WatchdogCleared { scan: 20 });
    let Event::SafeState { state, request } = changes[5] else {
        panic!("{:?}", changes[5]);
    };
    assert!(state.is_confirmed() && request.is_none());
    let tripped: Vec<_> = all
        .iter()
        .filter_map(|e| match e {
            Event::InterlockFirstTrip { interlock, .. } => Some(*interlock),
            _ => None,
        })
        .collect();
    let mut unique = tripped.clone();
    unique.dedup();
    assert_eq!(tripped, unique, "each interlock's first trip only");
    assert!(
        tripped.contains(&runtime::control::InterlockId::DeviceWatchdogTripped),
        "{tripped:?}"
    );
    for e in &all {
        assert!(!describer.describe(e).1.is_empty());
    }
}

#[test]
fn a_full_queue_drops_and_counts_and_scans_allocate_nothing() {
    let map = map();
    let mut bank = MemoryBank::for_map(&map);
    let mut s = scanner(&map);
    // Room for two events: the rest of the 2 × 50 link changes below are dropped.
    let (tx, rx) = events::channel(2);
    let live = Arc::new(LiveStatus::default());
    s.attach_monitor(Monitor::new(tx, Arc::clone(&live)));
    // A live snapshot too, published by every scan and read after each (neither allocates).
    let snapshot = Arc::new(Snapshot::new(&map));
    s.attach_snapshot(Arc::clone(&snapshot))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut view = SnapshotView::new(&snapshot);
    let mut reads = 0u32;
    let watchdog = watchdog_address(&map);
    let n = allocations(|| {
        for k in 0..3000u32 {
            if k % 60 == 30 {
                bank.set_connected(false);
            }
            if k % 60 == 35 {
                bank.set_connected(true);
            }
            bank.discrete_inputs_mut()[watchdog] = k % 100 == 50;
            s.scan(&mut bank, u64::from(k));
            reads += u32::from(snapshot.read_into(&mut view));
        }
    });
    assert_eq!(n, 0, "allocations in 3000 scans with events and a snapshot");
    assert_eq!(reads, 3000);
    assert_eq!(view.scan.scans, 3000);
    assert_eq!(view.scan.comm_lost_cycles, 50 * 5);
    let report = s.report(&bank, Default::default());
    assert!(report.events_dropped > 100, "{}", report.events_dropped);
    assert_eq!(live.read().events_dropped, report.events_dropped);
    assert_eq!(drain(&rx).len(), 2);
    assert_eq!(report.comm_lost_cycles, 50 * 5);
    assert_eq!(report.failures.not_connected, report.failed_requests);
}

#[test]
fn a_read_refused_across_a_gap_hints_at_max_gap() {
    let text = r#"
[device]
host = "127.0.0.1"
port = 5020
unit_id = 1
timeout_ms = 100

[[signal]]
name = "level_a"
table = "input_register"
address = 0
type = "u16"

[[signal]]
name = "level_b"
table = "input_register"
address = 3
type = "u16"
"#;
    let map = IoMap::parse("gap.toml", text, &[]).unwrap_or_else(|e| panic!("{e}"));
    let plan = runtime::plan::Plan::new(&map, &[]).unwrap_or_else(|e| panic!("{e}"));
    let describer = Describer::new(map, plan);
    let refused = |code| Event::RequestsFailing {
        scan: 0,
        request: runtime::events::RequestFailure {
            phase: Phase::Read,
            index: 0,
            error: TransportError::Exception {
                function: runtime::transport::FunctionCode::ReadInputRegisters,
                code,
            },
        },
    };
    use runtime::transport::ExceptionCode;
    let (severity, text) = describer.describe(&refused(ExceptionCode::IllegalDataAddress));
    assert_eq!(severity, Severity::Warning);
    assert_eq!(
        text,
        "request failed at scan 0 (the device answers): ReadInputRegisters: device exception \
         0x02 IllegalDataAddress — request FC 4 ReadInputRegisters input_register 0..=3 \
         [level_a, level_b] (the read bridges unmapped addresses: set [device] max_gap = 0 \
         for a device that refuses them)"
    );
    let (_, text) = describer.describe(&refused(ExceptionCode::ServerDeviceBusy));
    assert!(!text.contains("max_gap"), "{text}");
}

#[test]
fn the_verdict_names_each_way_a_run_fails() {
    use runtime::events::RunProblem;
    let map = map();
    let stop = std::sync::atomic::AtomicBool::new(false);
    let run = |bank: &mut MemoryBank| {
        let config = ScanConfig {
            clock: Clock::Virtual,
            duration_s: Some(1.0),
            ..ScanConfig::default()
        };
        let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config)
            .unwrap_or_else(|e| panic!("{e}"));
        s.run(bank, &stop)
    };
    // A device that answers everything: no problem.
    let mut bank = MemoryBank::for_map(&map);
    let good = run(&mut bank);
    assert!(good.good_scans > 0, "{}", good.good_scans);
    assert_eq!(good.problems(), []);

    // Holding registers end before the step register: the step write is refused on every
    // scan (and the scans are good otherwise).
    let (c, d, i) = (
        bank.coils().len(),
        bank.discrete_inputs().len(),
        bank.input_registers().len(),
    );
    let step = map
        .signal("step")
        .expect("the default map has a step register");
    let mut short = MemoryBank::new(c, d, i, usize::from(map[step].address));
    let refused = run(&mut short);
    assert!(refused.good_scans > 0);
    let problems = refused.problems();
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(matches!(
        problems[0],
        RunProblem::RequestFailedEveryScan { scans: 100, .. }
    ));
    assert_eq!(
        problems[0].to_string(),
        "a request failed on every scan (100 of 100; failed requests: 100 exception 0x02 \
         IllegalDataAddress)"
    );

    // No link at all: no good scan, every request failed, the safe state not confirmed.
    // Failed requests: 5 per scan, and the safe state's two writes twice (tried again after
    // a reconnect attempt): 500 + 4.
    bank.set_connected(false);
    let lost = run(&mut bank);
    let text: Vec<String> = lost.problems().iter().map(ToString::to_string).collect();
    assert_eq!(
        text,
        [
            "no scan was good (0 of 100; 100 lost communication)",
            "a request failed on every scan (100 of 100; failed requests: 504 not connected)",
            "safe state NOT confirmed — the device's watchdog must act \
             (WriteMultipleCoils: not connected)",
        ]
    );
}
