//! The scan over several devices: the shipped map split in two, module 1 of the testbed
//! (belt conveyor, mini hopper 1, buffer 1) on its own device and the rest of the plant on
//! another, each behind its own in-memory bank ([`MemoryBank`], whose link can be cut).
//! Losing module 1 marks only its inputs not good: the belt conveyor, whose interlock reads
//! mini hopper 1, is forced off (`belt_conveyor_input_not_good`), while the vibration
//! conveyor, which depends on the other device only, keeps running; the lost scans are
//! counted for module 1 alone, and after the link is back the belt runs again. The safe
//! state at the end goes to both devices, each confirming it. The events follow each
//! device's link on its own, and the belt, whose setpoint sits on module 1, is counted not
//! commanded for exactly the lost scans (an event at the loss and one at the restart).

use std::sync::Arc;
use std::time::Duration;

use runtime::control::{Action, Actuator, Controller, InterlockId, PeriodOutcome, ProcessInputs};
use runtime::events::{self, Event, LinkState, LiveStatus, Monitor, Received, RunProblem};
use runtime::image::Quality;
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, SafeState, ScanConfig, Scanner};
use runtime::snapshot::{Snapshot, SnapshotView};
use runtime::timing::RtReport;
use runtime::transport::{MemoryBank, Transport};

/// Module 1's signals (paper section 5.1: belt conveyor, mini hopper 1, buffer 1).
const MODULE_1: [&str; 10] = [
    "buffer_1_empty",
    "buffer_1_full",
    "mini_hopper_1_overflow",
    "belt_conveyor_running",
    "mini_hopper_1_level",
    "buffer_1_level",
    "belt_conveyor_speed",
    "belt_conveyor_power",
    "energy_belt_conveyor",
    "belt_conveyor_speed_setpoint",
];

/// The shipped map with module 1 on device `module_1` and everything else on `plant`.
fn two_device_map() -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let devices = "[[device]]\nname = \"module_1\"\nhost = \"127.0.0.1\"\nport = 5021\nunit_id = 1\ntimeout_ms = 5\n\n[[device]]\nname = \"plant\"\n";
    let mut text = text.replacen("[device]\n", devices, 1).replace(
        "[[signal]]\nname = ",
        "[[signal]]\ndevice = \"plant\"\nname = ",
    );
    for name in MODULE_1 {
        let from = format!("device = \"plant\"\nname = \"{name}\"\n");
        assert!(text.contains(&from), "{name} not in the shipped map");
        text = text.replacen(
            &from,
            &format!("device = \"module_1\"\nname = \"{name}\"\n"),
            1,
        );
    }
    IoMap::parse("two.toml", &text, required_signals(false)).unwrap_or_else(|e| panic!("{e}"))
}

/// Asks for the belt at 1500 rpm and the vibration conveyor on, every decision.
struct AllOn;

impl Controller for AllOn {
    fn name(&self) -> &'static str {
        "all-on"
    }
    fn decide(&mut self, _: &ProcessInputs, _: f64, _: Option<&PeriodOutcome>) -> Action {
        Action {
            belt_conveyor_rpm: 1500.0,
            vibration_conveyor_on: true,
            ..Action::OFF
        }
    }
}

#[test]
fn losing_one_device_stops_only_the_actuators_that_depend_on_it() {
    let map = two_device_map();
    let module_1 = map.device_named("module_1").expect("module_1");
    let level_1 = map.signal("mini_hopper_1_level").expect("mapped");
    let level_2 = map.signal("mini_hopper_2_level").expect("mapped");
    assert_eq!(map[level_1].device, module_1);
    let mut banks = [MemoryBank::for_map(&map), MemoryBank::for_map(&map)];
    let config = ScanConfig {
        clock: Clock::Realtime { speed: 1.0 },
        ..ScanConfig::default()
    };
    let mut scanner = Scanner::new(&map, AllOn, config).expect("scanner");
    let (tx, rx) = events::channel(256);
    let live = Arc::new(LiveStatus::default());
    scanner.attach_monitor(Monitor::new(tx, Arc::clone(&live)));
    let snapshot = Arc::new(Snapshot::new(&map));
    scanner
        .attach_snapshot(Arc::clone(&snapshot))
        .expect("a snapshot of this map");
    let mut view = SnapshotView::new(&snapshot);
    let plant = map.device_named("plant").expect("plant");
    let mut k = 0u64;
    // (phase, scans, module 1 connected, belt rpm written, vibration conveyor on): the
    // discrepancy time (2 s = 200 scans) is never reached with the belt's feedback off.
    let phases: [(&str, u64, bool, f64, bool); 3] = [
        ("both devices", 50, true, 1500.0, true),
        ("module 1 lost", 40, false, 0.0, true),
        ("module 1 back", 50, true, 1500.0, true),
    ];
    for (phase, scans, connected, belt_rpm, vibration_on) in phases {
        banks[0].set_connected(connected);
        let mut last = None;
        for _ in 0..scans {
            k += 1;
            let [b0, b1] = &mut banks;
            let mut transports: [&mut MemoryBank; 2] = [b0, b1];
            last = Some(scanner.scan_devices(&mut transports, k * 10_000_000));
        }
        let o = last.expect("scanned");
        assert_eq!(o.commands.belt_conveyor_rpm, belt_rpm, "{phase}: {o:?}");
        assert_eq!(
            o.commands.vibration_conveyor_on, vibration_on,
            "{phase}: {o:?}"
        );
        assert_eq!(o.comm_lost, !connected, "{phase}");
        let status = live.read();
        let module_1_link = if connected {
            LinkState::Up
        } else {
            LinkState::Lost
        };
        assert_eq!(
            (status.devices, &status.links[..2]),
            (2, &[module_1_link, LinkState::Up][..]),
            "{phase}"
        );
        // The snapshot has each device's link and the image's tags.
        assert!(snapshot.read_into(&mut view), "{phase}");
        let links: Vec<LinkState> = view.devices.iter().map(|d| d.link).collect();
        assert_eq!(links, [module_1_link, LinkState::Up], "{phase}");
        assert_eq!(view.tags, scanner.image().tags(), "{phase}");
        // Only module 1's inputs follow its link; the other device's stay good.
        let q1 = scanner.image().quality(level_1);
        assert_eq!(q1.is_good(), connected, "{phase}: {q1:?}");
        assert_eq!(scanner.image().quality(level_2), Quality::Good, "{phase}");
        // What the belt's device holds: the setpoint written while it was reachable.
        let setpoint = map.signal("belt_conveyor_speed_setpoint").expect("mapped");
        let at = usize::from(map[setpoint].address);
        if connected {
            assert_eq!(banks[0].holding_registers()[at], 1500, "{phase}");
        }
        assert_eq!(
            banks[1].holding_registers()[at],
            0,
            "{phase}: written to the wrong device"
        );
    }
    {
        let [b0, b1] = &mut banks;
        let mut transports: [&mut MemoryBank; 2] = [b0, b1];
        scanner
            .write_safe_state_devices(&mut transports, k * 10_000_000)
            .expect("both devices confirm the safe state");
    }
    let [b0, b1] = &mut banks;
    let transports: [&mut MemoryBank; 2] = [b0, b1];
    let report = scanner.report_devices(&transports, RtReport::default());
    // (device, lost scans, safe state): only module 1's 40 lost scans.
    let devices: Vec<(&str, u64, SafeState)> = report
        .devices
        .iter()
        .map(|d| (d.name.as_str(), d.comm_lost_scans, d.safe_state))
        .collect();
    assert_eq!(
        devices,
        [
            ("module_1", 40, SafeState::Confirmed),
            ("plant", 0, SafeState::Confirmed)
        ]
    );
    assert_eq!(report.cycles, 140);
    assert_eq!(report.comm_lost_cycles, 40);
    assert_eq!(report.safe_state, SafeState::Confirmed);
    // The belt's interlock tripped once, on the loss; the vibration conveyor's never did.
    assert_eq!(
        report
            .interlock_trips
            .get(InterlockId::BeltConveyorInputNotGood),
        1,
        "{:?}",
        report.interlock_trips
    );
    assert_eq!(
        report
            .interlock_trips
            .get(InterlockId::VibrationConveyorInputNotGood),
        0
    );
    assert!(transports[0].is_connected());
    // (device, good scans): module 1 answered 100 of the 140 scans.
    let good: Vec<u64> = report.devices.iter().map(|d| d.good_scans).collect();
    assert_eq!(good, [100, 140]);
    // The belt was not commanded for the 40 lost scans; the others always were.
    let uncommanded: Vec<u64> = Actuator::ALL
        .map(|a| report.uncommanded_scans.get(a))
        .to_vec();
    assert_eq!(uncommanded, [40, 0, 0, 0], "{:?}", report.uncommanded_scans);
    assert!(report.problems().is_empty(), "{:?}", report.problems());
    // A device that never answered a whole scan fails the run by its name.
    let mut never = report.clone();
    never.devices[0].good_scans = 0;
    assert!(
        never.problems().iter().any(|p| matches!(
            p,
            RunProblem::DeviceNoGoodScan { device, scans: 140, comm_lost: 40 } if device == "module_1"
        )),
        "{:?}",
        never.problems()
    );

    // The events: each device's link on its own, the belt's command lost and back.
    drop(scanner.detach_monitor());
    let mut all = Vec::new();
    while let Received::Event(e) = rx.next(Duration::ZERO) {
        all.push(e);
    }
    let links: Vec<Event> = all
        .iter()
        .copied()
        .filter(|e| {
            matches!(
                e,
                Event::Connected { .. }
                    | Event::LinkLost { .. }
                    | Event::LinkRestored { .. }
                    | Event::ActuatorUncommanded { .. }
                    | Event::ActuatorCommanded { .. }
            )
        })
        .collect();
    assert_eq!(links.len(), 6, "{links:#?}");
    assert_eq!(
        links[0],
        Event::Connected {
            scan: 0,
            device: module_1
        }
    );
    assert_eq!(
        links[1],
        Event::Connected {
            scan: 0,
            device: plant
        }
    );
    assert!(
        matches!(links[2], Event::LinkLost { scan: 50, device, .. } if device == module_1),
        "{:?}",
        links[2]
    );
    assert_eq!(
        links[3],
        Event::ActuatorUncommanded {
            scan: 50,
            actuator: Actuator::BeltConveyor,
            device: module_1
        }
    );
    assert!(
        matches!(
            links[4],
            Event::LinkRestored { scan: 90, device, lost_scans: 40, .. } if device == module_1
        ),
        "{:?}",
        links[4]
    );
    assert_eq!(
        links[5],
        Event::ActuatorCommanded {
            scan: 90,
            actuator: Actuator::BeltConveyor,
            uncommanded_scans: 40
        }
    );
}

#[test]
fn a_snapshot_of_another_map_is_refused() {
    use runtime::scan::SnapshotMismatch;

    let two = two_device_map();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    let one = IoMap::load(&path, required_signals(false)).unwrap_or_else(|e| panic!("{e}"));
    let mut scanner = Scanner::new(&two, AllOn, ScanConfig::default()).expect("scanner");
    let signals = two.signals().len();
    assert_eq!(
        one.signals().len(),
        signals,
        "the same signals, one device fewer"
    );
    assert_eq!(
        scanner.attach_snapshot(Arc::new(Snapshot::new(&one))),
        Err(SnapshotMismatch {
            snapshot_signals: signals,
            snapshot_devices: 1,
            signals,
            devices: 2,
        })
    );
    assert!(scanner.detach_snapshot().is_none(), "not attached");
    assert_eq!(
        scanner.attach_snapshot(Arc::new(Snapshot::new(&two))),
        Ok(())
    );
    assert!(scanner.detach_snapshot().is_some());
}
