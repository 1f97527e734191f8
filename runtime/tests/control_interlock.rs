//! Each interlock trips, is counted per interlock, and leaves the rest alone; non-good inputs
//! put exactly the actuators depending on them in the safe state.

use runtime::control::{
    Commands, InterlockConfig, InterlockId, Interlocks, PlantConstants, ProcessInputs, PumpKind,
    Signal,
};

/// Every switch off, the levels at 50 %, all good.
fn calm() -> ProcessInputs {
    ProcessInputs {
        mini_hopper_1_level_pct: Signal::good(50.0),
        mini_hopper_2_level_pct: Signal::good(50.0),
        buffer_1_level_pct: Signal::good(Some(50.0)),
        buffer_2_level_pct: Signal::good(Some(50.0)),
        buffer_3_weight_kg: Signal::good(3.0), // 5 L of 17.42 L
        ..ProcessInputs::good_default()
    }
}

const ALL_ON: Commands = Commands {
    belt_conveyor_rpm: 1850.0,
    vacuum_pump_1_on: true,
    vibration_conveyor_on: true,
    vacuum_pump_2_on: true,
};

fn interlocks() -> Interlocks {
    Interlocks::new(InterlockConfig::default(), PlantConstants::default(), 0.01)
}

/// Which actuators are on: (belt, pump 1, vibration, pump 2).
fn on(c: &Commands) -> (bool, bool, bool, bool) {
    (
        c.belt_conveyor_rpm > 0.0,
        c.vacuum_pump_1_on,
        c.vibration_conveyor_on,
        c.vacuum_pump_2_on,
    )
}

#[test]
fn each_interlock_forces_its_actuator_off_and_counts_one_trip() {
    type Edit = fn(&mut ProcessInputs);
    type OnState = (bool, bool, bool, bool);
    type Case = (&'static str, Edit, OnState, InterlockId);
    let cases: [Case; 13] = [
        (
            "mh1 overflow",
            |i| i.mini_hopper_1_overflow = Signal::good(true),
            (false, true, true, true),
            InterlockId::MiniHopper1Limit,
        ),
        (
            "mh1 at 90 %",
            |i| i.mini_hopper_1_level_pct = Signal::good(90.0),
            (false, true, true, true),
            InterlockId::MiniHopper1Limit,
        ),
        (
            "mh2 overflow",
            |i| i.mini_hopper_2_overflow = Signal::good(true),
            (true, true, false, true),
            InterlockId::MiniHopper2Limit,
        ),
        (
            "mh2 at 95 %",
            |i| i.mini_hopper_2_level_pct = Signal::good(95.0),
            (true, true, false, true),
            InterlockId::MiniHopper2Limit,
        ),
        (
            "buffer 2 full",
            |i| i.buffer_2_full = Signal::good(true),
            (true, false, true, true),
            InterlockId::Buffer2Full,
        ),
        (
            "buffer 3 full",
            |i| i.buffer_3_full = Signal::good(true),
            (true, true, true, false),
            InterlockId::Buffer3Full,
        ),
        // 10.45 kg / 0.6 kg/L = 17.417 L: 0.003 L of room, less than the 0.05 L margin, so
        // even a pump that would hold nothing yet must not start (full switch not on).
        (
            "buffer 3 no room",
            |i| i.buffer_3_weight_kg = Signal::good(10.45),
            (true, true, true, false),
            InterlockId::VacuumPump2DischargeWouldNotFit,
        ),
        (
            "mh1 level bad",
            |i| i.mini_hopper_1_level_pct = Signal::bad(50.0),
            (false, true, true, true),
            InterlockId::BeltConveyorInputNotGood,
        ),
        (
            "mh2 overflow bad",
            |i| i.mini_hopper_2_overflow = Signal::bad(false),
            (true, true, false, true),
            InterlockId::VibrationConveyorInputNotGood,
        ),
        (
            "buffer 2 full bad",
            |i| i.buffer_2_full = Signal::bad(false),
            (true, false, true, true),
            InterlockId::VacuumPump1InputNotGood,
        ),
        (
            "buffer 3 full bad",
            |i| i.buffer_3_full = Signal::bad(false),
            (true, true, true, false),
            InterlockId::VacuumPump2InputNotGood,
        ),
        (
            "weight bad",
            |i| i.buffer_3_weight_kg = Signal::bad(3.0),
            (true, true, true, false),
            InterlockId::VacuumPump2InputNotGood,
        ),
        (
            "device watchdog tripped",
            |i| i.watchdog_tripped = Signal::good(true),
            (false, false, false, false),
            InterlockId::DeviceWatchdogTripped,
        ),
    ];
    for (what, edit, expected, id) in cases {
        let mut il = interlocks();
        // Release the feeders' start-up latch with one calm scan.
        assert_eq!(
            on(&il.apply(&calm(), &ALL_ON, [None, None])),
            (true, true, true, true)
        );
        let mut inputs = calm();
        edit(&mut inputs);
        // Three scans in the tripped state: one trip event, not three.
        for _ in 0..3 {
            assert_eq!(
                on(&il.apply(&inputs, &ALL_ON, [None, None])),
                expected,
                "{what}"
            );
        }
        for other in InterlockId::ALL {
            let n = il.trips().get(other);
            assert_eq!(n, u64::from(other == id), "{what}: {} = {n}", other.name());
        }
        // Back to calm, then tripped again: a second event.
        il.apply(&calm(), &ALL_ON, [None, None]);
        il.apply(&calm(), &ALL_ON, [None, None]);
        il.apply(&inputs, &ALL_ON, [None, None]);
        assert_eq!(il.trips().get(id), 2, "{what}: second engagement");
        assert_eq!(il.trips().total(), 2, "{what}");
    }
}

#[test]
fn commands_that_are_already_off_trip_nothing() {
    let mut il = interlocks();
    let mut inputs = calm();
    inputs.buffer_2_full = Signal::good(true);
    inputs.mini_hopper_1_overflow = Signal::good(true);
    let c = il.apply(&inputs, &Commands::OFF, [None, None]);
    assert_eq!(c, Commands::OFF);
    assert_eq!(il.trips().total(), 0);
}

#[test]
fn a_feeder_stays_off_until_its_hopper_is_below_the_release_level() {
    // (mini hopper 1 level %, belt on?) in sequence: limit 90 %, release 85 %.
    let steps = [
        (50.0, true),
        (89.9, true),
        (90.0, false),
        (87.0, false),
        (85.0, false),
        (84.9, true),
        (89.0, true),
    ];
    let mut il = interlocks();
    for (level, belt) in steps {
        let mut inputs = calm();
        inputs.mini_hopper_1_level_pct = Signal::good(level);
        let c = il.apply(&inputs, &ALL_ON, [None, None]);
        assert_eq!(c.belt_conveyor_rpm > 0.0, belt, "level {level}");
        if belt {
            assert_eq!(c.belt_conveyor_rpm, 1850.0);
        }
    }
    assert_eq!(il.trips()[InterlockId::MiniHopper1Limit], 1);
}

#[test]
fn a_running_pump_is_stopped_before_its_content_would_not_fit() {
    // Dosing buffer 3 holds 14.02 L (8.412 kg): room 3.4 L, less the 0.05 L margin = 3.35 L.
    // Pump 2's content bound after t s on: 1.3 × 0.373 L/s × (t − 0.979 s) (cap 3.5 L).
    // It exceeds 3.35 L for t > 0.979 + 3.35 / 0.4849 = 7.8875 s; the interlock looks one
    // 10 ms scan ahead, so the first scan refused is the one at 7.88 s.
    let mut il = interlocks();
    let mut inputs = calm();
    inputs.buffer_3_weight_kg = Signal::good(14.02 * 0.6);
    let want = Commands {
        vacuum_pump_2_on: true,
        ..Commands::OFF
    };
    let mut stopped_at = None;
    for k in 0..1000u32 {
        let t = f64::from(k) * 0.01;
        let c = il.apply(&inputs, &want, [None, Some(t)]);
        if !c.vacuum_pump_2_on {
            stopped_at = Some(k);
            break;
        }
    }
    assert_eq!(stopped_at, Some(788));
    assert_eq!(il.trips()[InterlockId::VacuumPump2DischargeWouldNotFit], 1);

    // Pump 1 into buffer 2 below its full switch: its 2.2 L bound always fits the 3.484 L
    // above the switch, so it runs its whole useful on-time.
    let mut il = interlocks();
    let want = Commands {
        vacuum_pump_1_on: true,
        ..Commands::OFF
    };
    for k in 0..=458u32 {
        let t = f64::from(k) * 0.01;
        assert!(
            il.apply(&calm(), &want, [Some(t), None]).vacuum_pump_1_on,
            "{t}"
        );
    }
    assert_eq!(il.trips().total(), 0);
}

#[test]
fn what_would_not_fit_depends_on_the_pump_kind() {
    use InterlockId::{Buffer2Full, Buffer3Full, VacuumPump2DischargeWouldNotFit as Fit2};
    use PumpKind::{Container, Direct};
    // 10 ms scans, margin 0.05 L, dosing buffer 3 of 17.42 L at 0.6 kg/L. Pump 2: 1.3 ×
    // 0.373 L/s = 0.4849 L/s at most after 0.979 s of evacuation; pump 1: 1.3 × 0.53 L/s =
    // 0.689 L/s after 0.567 s; buffer 2 has 3.484 L of room while its full switch is off.
    // A container pump must find room for its whole content one scan ahead (cap 3.5 L /
    // 2.2 L), a direct one only for what the next scan conveys (0.004849 L / 0.00689 L).
    // (kind, pump, litres in the destination (pump 2: from the weight), full switch, on-time
    // so far (None: off, about to start), the interlock that forces it off)
    type Case = (PumpKind, usize, f64, bool, Option<f64>, Option<InterlockId>);
    let cases: [Case; 16] = [
        // Room 3.4 L, 3.35 L usable: the container's bound 0.4849 × (7.87 + 0.01 − 0.979)
        // = 3.3463 L fits, at 7.88 s 3.3511 L does not; the direct pump's next scan fits.
        (Container, 2, 14.02, false, Some(7.87), None),
        (Container, 2, 14.02, false, Some(7.88), Some(Fit2)),
        (Direct, 2, 14.02, false, Some(7.88), None),
        (Direct, 2, 14.02, false, Some(14.0), None),
        // Room 0.06 L, 0.01 L usable: a container pump 2 s on holds 0.4849 × 1.031 = 0.4999 L;
        // a direct one adds 0.004849 L per scan; either may start (evacuation: nothing yet).
        (Container, 2, 17.36, false, Some(2.0), Some(Fit2)),
        (Direct, 2, 17.36, false, Some(2.0), None),
        (Container, 2, 17.36, false, None, None),
        (Direct, 2, 17.36, false, None, None),
        // Room 0.04 L: less than the margin, nothing may be added, even during evacuation.
        (Direct, 2, 17.38, false, Some(0.5), Some(Fit2)),
        (Direct, 2, 17.38, false, None, Some(Fit2)),
        // The full switch stops either kind.
        (Container, 2, 10.0, true, Some(3.0), Some(Buffer3Full)),
        (Direct, 2, 10.0, true, Some(3.0), Some(Buffer3Full)),
        // Pump 1: its container's 2.2 L cap always fits buffer 2's 3.434 L usable room, and
        // so does a direct pump's next scan; the full switch stops either.
        (Container, 1, 0.0, false, Some(10.0), None),
        (Direct, 1, 0.0, false, Some(10.0), None),
        (Container, 1, 0.0, true, Some(1.0), Some(Buffer2Full)),
        (Direct, 1, 0.0, true, Some(1.0), Some(Buffer2Full)),
    ];
    for (kind, pump, litres, full, on_s, want) in cases {
        let mut plant = PlantConstants::default();
        plant.vacuum_pump_1.kind = kind;
        plant.vacuum_pump_2.kind = kind;
        let mut il = Interlocks::new(InterlockConfig::default(), plant, 0.01);
        let mut inputs = calm();
        let wanted = if pump == 1 {
            inputs.buffer_2_full = Signal::good(full);
            Commands {
                vacuum_pump_1_on: true,
                ..Commands::OFF
            }
        } else {
            inputs.buffer_3_weight_kg = Signal::good(litres * 0.6);
            inputs.buffer_3_full = Signal::good(full);
            Commands {
                vacuum_pump_2_on: true,
                ..Commands::OFF
            }
        };
        let on_times = if pump == 1 {
            [on_s, None]
        } else {
            [None, on_s]
        };
        let c = il.apply(&inputs, &wanted, on_times);
        let case = format!("{kind:?} pump {pump}, {litres} L, full {full}, on {on_s:?}");
        let running = if pump == 1 {
            c.vacuum_pump_1_on
        } else {
            c.vacuum_pump_2_on
        };
        assert_eq!(running, want.is_none(), "{case}");
        let tripped: Vec<_> = InterlockId::ALL
            .into_iter()
            .filter(|&id| il.trips()[id] > 0)
            .collect();
        assert_eq!(tripped, want.into_iter().collect::<Vec<_>>(), "{case}");
    }
}

#[test]
fn a_direct_pump_waits_for_its_restart_room_after_its_full_switch() {
    // Both pumps wanted on, off (about to start). Full switch level 13.936 L of 17.42 L; the
    // restart room is two nominal loads: free below it when the buffer holds at most
    // 13.936 − 2 × 3.1783 = 7.579 L (pump 2, from the weight at 0.6 kg/L) or
    // 13.936 − 2 × 2.1242 = 9.688 L = 55.61 % (pump 1, from buffer 2's level when mapped);
    // either buffer's empty switch says so too.
    // Steps of one run: (buffer 2 full, buffer 2 empty, buffer 2 level %, buffer 3 full,
    // buffer 3 empty, buffer 3 litres, pump 1 and 2 started: container kind, direct kind)
    type Step = (
        bool,
        bool,
        Option<f64>,
        bool,
        bool,
        f64,
        (bool, bool),
        (bool, bool),
    );
    let (t, f) = (true, false);
    let steps: [Step; 8] = [
        (f, f, None, f, f, 10.0, (t, t), (t, t)),
        // The full switches come on: no start, either kind.
        (t, f, None, t, f, 14.0, (f, f), (f, f)),
        // Off again, 13.5 L in buffer 3, buffer 2 between its switches: the direct pumps wait.
        (f, f, None, f, f, 13.5, (t, t), (f, f)),
        // 7.7 L: not yet room for pump 2's restart; buffer 2's level says 9.76 L (56.0 %):
        // not for pump 1's (one nominal load, what they waited for before, would fit both).
        (f, f, Some(56.0), f, f, 7.7, (t, t), (f, f)),
        // 7.5 L and 9.67 L (55.5 %): both fit.
        (f, f, Some(55.5), f, f, 7.5, (t, t), (t, t)),
        // Full again, then off with buffer 2 at its empty switch (level unmapped): pump 1 may
        // start; pump 2 waits (13 L in buffer 3) until buffer 3's empty switch comes on (the
        // weight, 8 L, not yet saying so).
        (t, f, None, t, f, 14.0, (f, f), (f, f)),
        (f, t, None, f, f, 13.0, (t, t), (t, f)),
        (f, f, None, f, t, 8.0, (t, t), (t, t)),
    ];
    for kind in [PumpKind::Container, PumpKind::Direct] {
        let mut plant = PlantConstants::default();
        plant.vacuum_pump_1.kind = kind;
        plant.vacuum_pump_2.kind = kind;
        let mut il = Interlocks::new(InterlockConfig::default(), plant, 0.01);
        let want = Commands {
            vacuum_pump_1_on: true,
            vacuum_pump_2_on: true,
            ..Commands::OFF
        };
        for (i, &(f2, e2, l2, f3, e3, l3, container, direct)) in steps.iter().enumerate() {
            let mut inputs = calm();
            inputs.buffer_2_full = Signal::good(f2);
            inputs.buffer_2_empty = Signal::good(e2);
            inputs.buffer_2_level_pct = Signal::good(l2);
            inputs.buffer_3_full = Signal::good(f3);
            inputs.buffer_3_empty = Signal::good(e3);
            inputs.buffer_3_weight_kg = Signal::good(l3 * 0.6);
            let c = il.apply(&inputs, &want, [None, None]);
            let expected = if kind == PumpKind::Direct {
                direct
            } else {
                container
            };
            assert_eq!(
                (c.vacuum_pump_1_on, c.vacuum_pump_2_on),
                expected,
                "{kind:?} step {i}"
            );
        }
        let waits = il.trips()[InterlockId::VacuumPump1WaitsForRoom]
            + il.trips()[InterlockId::VacuumPump2WaitsForRoom];
        assert_eq!(waits, if kind == PumpKind::Direct { 2 + 1 } else { 0 });
    }
}

#[test]
fn a_direct_pumps_restart_room_is_two_loads_at_most_the_band() {
    // (pump 1's average flow L/s, restart room L): 2 × flow × (4.575 − 0.567) s, capped at
    // the band between the switches, 17.42 L × 60 % = 10.452 L.
    let cases = [(0.53, 4.248_48), (1.0, 8.016), (1.5, 10.452), (3.0, 10.452)];
    for (flow, want) in cases {
        let mut plant = PlantConstants::default();
        plant.vacuum_pump_1.kind = PumpKind::Direct;
        plant.vacuum_pump_1.average_flow_l_per_s = flow;
        let got = plant.direct_restart_room_l(&plant.vacuum_pump_1);
        assert!(
            (got - want).abs() < 1e-9,
            "flow {flow}: {got} L, want {want} L"
        );
    }
}

#[test]
fn comm_lost_inputs_put_every_output_in_the_safe_state() {
    let mut il = interlocks();
    let mut inputs = calm();
    for s in [
        &mut inputs.buffer_2_full,
        &mut inputs.buffer_3_full,
        &mut inputs.mini_hopper_1_overflow,
        &mut inputs.mini_hopper_2_overflow,
    ] {
        s.good = false;
    }
    for s in [
        &mut inputs.mini_hopper_1_level_pct,
        &mut inputs.mini_hopper_2_level_pct,
        &mut inputs.buffer_3_weight_kg,
    ] {
        s.good = false;
    }
    let c = il.apply(&inputs, &ALL_ON, [Some(1.0), Some(1.0)]);
    assert_eq!(c, Commands::OFF);
    let t = il.trips();
    assert_eq!(
        (
            t[InterlockId::BeltConveyorInputNotGood],
            t[InterlockId::VibrationConveyorInputNotGood],
            t[InterlockId::VacuumPump1InputNotGood],
            t[InterlockId::VacuumPump2InputNotGood],
            t.total()
        ),
        (1, 1, 1, 1, 4)
    );
    // A non-finite level that claims to be good is not good either.
    let mut il = interlocks();
    let mut inputs = calm();
    inputs.mini_hopper_2_level_pct = Signal::good(f64::NAN);
    assert!(
        !il.apply(&inputs, &ALL_ON, [None, None])
            .vibration_conveyor_on
    );
}
