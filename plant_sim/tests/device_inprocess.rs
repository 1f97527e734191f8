//! The device's request API in process (what the co-simulation transport calls): encoding,
//! lockstep stepping, the watchdog, refused writes. The test drives plant time itself
//! (lockstep), so nothing here waits on the wall clock.

use plant_sim::device::{ClockMode, Device, DeviceConfig, Exception};
use plant_sim::layout::{
    Table, coil, discrete_input as di, holding_register as hr, input_register as ir, status,
    table_len,
};
use plant_sim::scenario::Scenario;

fn lockstep(scenario: &Scenario) -> Device {
    Device::new(scenario, DeviceConfig::for_clock(ClockMode::Lockstep))
}

fn with_watchdog(ms: u32) -> Device {
    Device::new(
        &Scenario::nominal(),
        DeviceConfig {
            clock: ClockMode::Lockstep,
            watchdog_ms: Some(ms),
        },
    )
}

/// Every table, read whole.
#[derive(Debug, Clone, PartialEq)]
struct Dump {
    coils: Vec<bool>,
    discrete_inputs: Vec<bool>,
    input_registers: Vec<u16>,
    holding_registers: Vec<u16>,
}

fn dump(d: &Device) -> Dump {
    let mut coils = vec![false; usize::from(table_len(Table::Coil))];
    let mut discrete_inputs = vec![false; usize::from(table_len(Table::DiscreteInput))];
    let mut input_registers = vec![0; usize::from(table_len(Table::InputRegister))];
    let mut holding_registers = vec![0; usize::from(table_len(Table::HoldingRegister))];
    d.read_coils(0, &mut coils).unwrap();
    d.read_discrete_inputs(0, &mut discrete_inputs).unwrap();
    d.read_input_registers(0, &mut input_registers).unwrap();
    d.read_holding_registers(0, &mut holding_registers).unwrap();
    Dump {
        coils,
        discrete_inputs,
        input_registers,
        holding_registers,
    }
}

fn u32_at(regs: &[u16], address: u16) -> u32 {
    let a = usize::from(address);
    (u32::from(regs[a]) << 16) | u32::from(regs[a + 1])
}

#[test]
fn step_register_advances_exactly_n_steps_after_applying_lower_registers() {
    let mut d = lockstep(&Scenario::nominal());
    let step_s = d.plant().step_s();
    assert_eq!(step_s, 0.010, "nominal integration step");
    // setpoint 1200 rpm, heartbeat 1, step 250, in one FC 16.
    d.write_multiple_registers(0, &[1200, 1, 250]).unwrap();
    assert_eq!(d.plant().steps(), 250);
    assert_eq!(d.steps(), 250);
    let regs = dump(&d).input_registers;
    assert_eq!(u32_at(&regs, ir::PLANT_TIME), 2_500, "250 x 10 ms");
    assert_eq!(
        regs[usize::from(ir::BELT_CONVEYOR_SPEED)],
        1200,
        "setpoint applied before stepping"
    );
    assert_eq!(dump(&d).holding_registers, vec![1200, 1, 0], "STEP reads 0");
    // Table of further step writes: (N, plant time ms after).
    for (n, ms) in [(0u16, 2_500u32), (1, 2_510), (7, 2_580), (1000, 12_580)] {
        d.write_single_register(hr::STEP, n).unwrap();
        assert_eq!(
            u32_at(&dump(&d).input_registers, ir::PLANT_TIME),
            ms,
            "after {n}"
        );
    }
    assert_eq!(d.plant().steps(), 1258);
}

#[test]
fn input_registers_use_the_documented_scales() {
    let mut d = lockstep(&Scenario::nominal());
    d.write_multiple_coils(0, &[true, true, true]).unwrap();
    d.write_multiple_registers(0, &[1500, 1, 700]).unwrap();
    let r = d.plant().readings();
    let m = d.plant().meters().clone();
    let count_air = Scenario::nominal().count_air;
    let regs = dump(&d).input_registers;
    let u16_cases = [
        (ir::MINI_HOPPER_1_LEVEL, r.mini_hopper_1_level_pct * 100.0),
        (ir::MINI_HOPPER_2_LEVEL, r.mini_hopper_2_level_pct * 100.0),
        (ir::BUFFER_1_LEVEL, r.buffer_1_level_pct * 100.0),
        (ir::BUFFER_2_LEVEL, r.buffer_2_level_pct * 100.0),
        (ir::BUFFER_3_WEIGHT, r.buffer_3_weight_kg * 1000.0),
        (ir::BELT_CONVEYOR_SPEED, r.belt_conveyor_rpm),
        (ir::ROTARY_FEEDER_SPEED, r.rotary_feeder_rpm),
        (ir::BELT_CONVEYOR_POWER, r.power_w.belt_conveyor * 10.0),
        (
            ir::VIBRATION_CONVEYOR_POWER,
            r.power_w.vibration_conveyor * 10.0,
        ),
        (ir::VACUUM_PUMP_1_POWER, r.power_w.vacuum_pump_1 * 10.0),
        (ir::VACUUM_PUMP_2_POWER, r.power_w.vacuum_pump_2 * 10.0),
        (ir::ROTARY_FEEDER_POWER, r.power_w.rotary_feeder * 10.0),
        (ir::HEARTBEAT_AGE, 7_000.0),
        (ir::BUFFER_3_LEVEL, r.buffer_3_level_pct * 100.0),
    ];
    for (address, expected) in u16_cases {
        let got = f64::from(regs[usize::from(address)]);
        assert!(
            (got - expected).abs() <= 0.5,
            "IR {address}: {got} vs {expected}"
        );
    }
    // Some of these must be non-zero or the table proves little.
    assert!(regs[usize::from(ir::BELT_CONVEYOR_POWER)] > 0);
    assert!(regs[usize::from(ir::VACUUM_PUMP_1_POWER)] > 0 || !r.vacuum_pump_1_running);
    let u32_cases = [
        (ir::PLANT_TIME, 7_000.0),
        (
            ir::ENERGY_BELT_CONVEYOR,
            m.electrical_j.belt_conveyor * 10.0,
        ),
        (
            ir::ENERGY_VIBRATION_CONVEYOR,
            m.electrical_j.vibration_conveyor * 10.0,
        ),
        (
            ir::ENERGY_VACUUM_PUMP_1,
            m.electrical_j.vacuum_pump_1 * 10.0,
        ),
        (
            ir::ENERGY_VACUUM_PUMP_2,
            m.electrical_j.vacuum_pump_2 * 10.0,
        ),
        (
            ir::ENERGY_ROTARY_FEEDER,
            m.electrical_j.rotary_feeder * 10.0,
        ),
        (
            ir::AIR_ENERGY_VIBRATION_CONVEYOR,
            m.air_j.vibration_conveyor * 10.0,
        ),
        (ir::AIR_ENERGY_VACUUM_PUMP_1, m.air_j.vacuum_pump_1 * 10.0),
        (ir::AIR_ENERGY_VACUUM_PUMP_2, m.air_j.vacuum_pump_2 * 10.0),
        (ir::ENERGY_TOTAL, m.total_j(count_air) * 10.0),
        (ir::VOLUME_DELIVERED, m.delivered_l * 1000.0),
        (ir::VOLUME_SPILLED, m.spilled_total_l() * 1000.0),
        (ir::VOLUME_SHORTFALL, m.shortfall_l * 1000.0),
        (ir::VOLUME_SUPPLIED, m.supplied_l * 1000.0),
    ];
    for (address, expected) in u32_cases {
        let got = f64::from(u32_at(&regs, address));
        assert!(
            (got - expected).abs() <= 0.5,
            "IR {address}: {got} vs {expected}"
        );
    }
    assert!(u32_at(&regs, ir::ENERGY_BELT_CONVEYOR) > 0);
    assert!(u32_at(&regs, ir::VOLUME_DELIVERED) > 0);
    let expected_status = status::LOCKSTEP | if count_air { status::AIR_COUNTED } else { 0 };
    assert_eq!(regs[usize::from(ir::STATUS)], expected_status);

    let bits = dump(&d).discrete_inputs;
    let bit_cases = [
        (di::BUFFER_1_EMPTY, r.buffer_1_empty),
        (di::BUFFER_1_FULL, r.buffer_1_full),
        (di::BUFFER_2_EMPTY, r.buffer_2_empty),
        (di::BUFFER_2_FULL, r.buffer_2_full),
        (di::BUFFER_3_EMPTY, r.buffer_3_empty),
        (di::BUFFER_3_FULL, r.buffer_3_full),
        (di::MINI_HOPPER_1_OVERFLOW, r.mini_hopper_1_overflow),
        (di::MINI_HOPPER_2_OVERFLOW, r.mini_hopper_2_overflow),
        (di::WATCHDOG_TRIPPED, false),
        (di::BELT_CONVEYOR_RUNNING, true),
        (di::VACUUM_PUMP_1_RUNNING, r.vacuum_pump_1_running),
        (di::VIBRATION_CONVEYOR_RUNNING, true),
        (di::VACUUM_PUMP_2_RUNNING, r.vacuum_pump_2_running),
    ];
    for (address, expected) in bit_cases {
        assert_eq!(bits[usize::from(address)], expected, "DI {address}");
    }
}

#[test]
fn two_lockstep_runs_with_the_same_seed_are_identical() {
    let mut noisy = Scenario::nominal();
    noisy.noise.level_pct_sd = 0.5;
    noisy.noise.weight_kg_sd = 0.01;
    let run = |scenario: &Scenario| -> Vec<Dump> {
        let mut d = lockstep(scenario);
        let mut dumps = Vec::new();
        for k in 0u16..200 {
            let pump_1 = k % 40 < 12;
            let pump_2 = k % 60 < 25;
            d.write_multiple_coils(0, &[pump_1, k % 3 != 0, pump_2])
                .unwrap();
            d.write_multiple_registers(0, &[900 + 5 * k, k, 5]).unwrap();
            dumps.push(dump(&d));
        }
        dumps
    };
    let a = run(&noisy);
    let b = run(&noisy);
    assert_eq!(a, b, "same seed, same commands: same registers");
    let mut other_seed = noisy.clone();
    other_seed.seed = noisy.seed.wrapping_add(1);
    assert_ne!(run(&other_seed), a, "the noise depends on the seed");
}

#[test]
fn watchdog_trips_after_its_time_and_recovers_on_a_new_heartbeat() {
    let mut d = with_watchdog(500);
    d.write_multiple_coils(0, &[true, true, false]).unwrap();
    d.write_multiple_registers(0, &[1000, 1]).unwrap();
    // (steps of 10 ms since the heartbeat, tripped afterwards)
    let mut since = 0;
    for (to, tripped) in [(1, false), (49, false), (50, true), (80, true)] {
        d.advance(to - since);
        since = to;
        let dump = dump(&d);
        assert_eq!(d.watchdog_tripped(), tripped, "after {to} steps");
        assert_eq!(
            dump.discrete_inputs[usize::from(di::WATCHDOG_TRIPPED)],
            tripped
        );
        let word = dump.input_registers[usize::from(ir::STATUS)];
        assert_eq!(
            word & status::WATCHDOG_TRIPPED != 0,
            tripped,
            "status after {to}"
        );
        assert_eq!(
            dump.input_registers[usize::from(ir::HEARTBEAT_AGE)],
            (to * 10) as u16,
            "heartbeat age ms"
        );
        let c = d.plant().commands();
        if tripped {
            assert_eq!(c, plant_sim::plant::Commands::default(), "all off");
            assert_eq!(dump.coils, vec![false; 3], "coils show the fail-safe state");
            assert_eq!(dump.holding_registers[0], 0, "setpoint reset");
            assert!(!dump.discrete_inputs[usize::from(di::BELT_CONVEYOR_RUNNING)] || to == 50);
        } else {
            assert!(c.vacuum_pump_1_on && c.vibration_conveyor_on && !c.vacuum_pump_2_on);
            assert_eq!(c.belt_conveyor_rpm, 1000.0);
        }
    }
    assert_eq!(d.watchdog_trips(), 1);
    let r = d.plant().readings();
    assert_eq!(r.belt_conveyor_rpm, 0.0, "belt stopped while tripped");
    assert!(!r.vibration_conveyor_running);

    // Outputs written while tripped are stored, not applied.
    d.write_multiple_coils(0, &[false, true, true]).unwrap();
    d.write_single_register(hr::BELT_CONVEYOR_SPEED_SETPOINT, 800)
        .unwrap();
    assert_eq!(d.plant().commands(), plant_sim::plant::Commands::default());
    // The same heartbeat value again is no heartbeat.
    d.write_single_register(hr::HEARTBEAT, 1).unwrap();
    assert!(d.watchdog_tripped());
    // A new value releases the trip and applies what is commanded now.
    d.write_single_register(hr::HEARTBEAT, 2).unwrap();
    assert!(!d.watchdog_tripped());
    let c = d.plant().commands();
    assert!(!c.vacuum_pump_1_on && c.vibration_conveyor_on && c.vacuum_pump_2_on);
    assert_eq!(c.belt_conveyor_rpm, 800.0);
    let dump = dump(&d);
    assert!(!dump.discrete_inputs[usize::from(di::WATCHDOG_TRIPPED)]);
    assert_eq!(dump.input_registers[usize::from(ir::HEARTBEAT_AGE)], 0);
    d.advance(1);
    assert!(d.plant().readings().vibration_conveyor_running);
    // And it trips again after another 500 ms without a change.
    d.advance(48);
    assert!(!d.watchdog_tripped());
    d.advance(1);
    assert!(d.watchdog_tripped());
    assert_eq!(d.watchdog_trips(), 2);
}

#[test]
fn watchdog_is_off_by_default_in_lockstep() {
    let mut d = lockstep(&Scenario::nominal());
    d.write_single_coil(coil::VIBRATION_CONVEYOR_ON, true)
        .unwrap();
    d.advance(10_000); // 100 s without a heartbeat
    assert!(!d.watchdog_tripped());
    assert!(d.plant().commands().vibration_conveyor_on);
    assert_eq!(
        DeviceConfig::for_clock(ClockMode::Realtime).watchdog_ms,
        Some(500)
    );
}

#[test]
fn refused_requests_change_nothing() {
    let mut realtime = Device::new(
        &Scenario::nominal(),
        DeviceConfig::for_clock(ClockMode::Realtime),
    );
    let before = dump(&realtime);
    let cases: [(&str, Result<(), Exception>); 10] = [
        (
            "STEP in realtime (FC 6)",
            realtime.write_single_register(hr::STEP, 3),
        ),
        (
            "STEP in realtime (FC 16, with setpoint and heartbeat)",
            realtime.write_multiple_registers(0, &[1000, 9, 3]),
        ),
        (
            "holding registers past the end",
            realtime.write_multiple_registers(1, &[7, 7, 7]),
        ),
        (
            "coils past the end",
            realtime.write_multiple_coils(1, &[true, true, true]),
        ),
        ("coil 3", realtime.write_single_coil(3, true)),
        ("zero coils", realtime.write_multiple_coils(0, &[])),
        (
            "124 registers",
            realtime.write_multiple_registers(0, &[1; 124]),
        ),
        (
            "input registers are read-only",
            realtime.write_registers(Table::InputRegister, 0, &[1]),
        ),
        (
            "discrete inputs are read-only",
            realtime.write_bits(Table::DiscreteInput, 0, &[true]),
        ),
        (
            "registers into a bit table",
            realtime.write_registers(Table::Coil, 0, &[1]),
        ),
    ];
    let expected = [
        Exception::IllegalDataValue,
        Exception::IllegalDataValue,
        Exception::IllegalDataAddress,
        Exception::IllegalDataAddress,
        Exception::IllegalDataAddress,
        Exception::IllegalDataValue,
        Exception::IllegalDataValue,
        Exception::IllegalDataAddress,
        Exception::IllegalDataAddress,
        Exception::IllegalFunction,
    ];
    for ((what, got), want) in cases.into_iter().zip(expected) {
        assert_eq!(got, Err(want), "{what}");
    }
    assert_eq!(dump(&realtime), before, "nothing applied");
    assert_eq!(realtime.plant().steps(), 0);
    assert_eq!(
        realtime.plant().commands(),
        plant_sim::plant::Commands::default()
    );
    assert_eq!(Exception::IllegalDataAddress.code(), 2);
}

#[test]
fn reads_check_quantity_then_address() {
    let d = lockstep(&Scenario::nominal());
    let mut bits = vec![false; 2001];
    let mut regs = vec![0u16; 126];
    let cases = [
        ("coils 0..3", d.read_coils(0, &mut bits[..3]), Ok(())),
        (
            "coils 0 qty",
            d.read_coils(0, &mut bits[..0]),
            Err(Exception::IllegalDataValue),
        ),
        (
            "coils 2001",
            d.read_coils(0, &mut bits),
            Err(Exception::IllegalDataValue),
        ),
        (
            "coils 2000",
            d.read_coils(0, &mut bits[..2000]),
            Err(Exception::IllegalDataAddress),
        ),
        (
            "coil 3",
            d.read_coils(3, &mut bits[..1]),
            Err(Exception::IllegalDataAddress),
        ),
        (
            "DI 0..13",
            d.read_discrete_inputs(0, &mut bits[..13]),
            Ok(()),
        ),
        (
            "DI 12..14",
            d.read_discrete_inputs(12, &mut bits[..2]),
            Err(Exception::IllegalDataAddress),
        ),
        (
            "DI at 65535",
            d.read_discrete_inputs(u16::MAX, &mut bits[..1]),
            Err(Exception::IllegalDataAddress),
        ),
        (
            "IR 0..49",
            d.read_input_registers(0, &mut regs[..49]),
            Ok(()),
        ),
        (
            "IR 126",
            d.read_input_registers(0, &mut regs),
            Err(Exception::IllegalDataValue),
        ),
        (
            "IR 48..50",
            d.read_input_registers(48, &mut regs[..2]),
            Err(Exception::IllegalDataAddress),
        ),
        (
            "HR 0..3",
            d.read_holding_registers(0, &mut regs[..3]),
            Ok(()),
        ),
        (
            "HR 3",
            d.read_holding_registers(3, &mut regs[..1]),
            Err(Exception::IllegalDataAddress),
        ),
        (
            "HR at 65535 qty 2",
            d.read_holding_registers(u16::MAX, &mut regs[..2]),
            Err(Exception::IllegalDataAddress),
        ),
        (
            "IR as bits",
            d.read_bits(Table::InputRegister, 0, &mut bits[..1]),
            Err(Exception::IllegalFunction),
        ),
    ];
    for (what, got, want) in cases {
        assert_eq!(got, want, "{what}");
    }
}

mod random_requests {
    use super::*;
    use proptest::prelude::*;

    #[derive(Debug, Clone)]
    enum Call {
        ReadCoils(u16, usize),
        ReadInputRegisters(u16, usize),
        WriteCoils(u16, Vec<bool>),
        WriteRegisters(u16, Vec<u16>),
    }

    fn call() -> impl Strategy<Value = Call> {
        let address = prop_oneof![0u16..50, any::<u16>()];
        prop_oneof![
            (address.clone(), 0usize..2100).prop_map(|(a, n)| Call::ReadCoils(a, n)),
            (address.clone(), 0usize..130).prop_map(|(a, n)| Call::ReadInputRegisters(a, n)),
            (
                address.clone(),
                prop::collection::vec(any::<bool>(), 0..2000)
            )
                .prop_map(|(a, v)| Call::WriteCoils(a, v)),
            (address, prop::collection::vec(0u16..3000, 0..130))
                .prop_map(|(a, v)| Call::WriteRegisters(a, v)),
        ]
    }

    /// The spec's rule, written independently of the device: quantity 1..=max, then the
    /// whole range inside the table (no u16 overflow), then STEP not in realtime.
    fn expected(address: u16, n: usize, max: usize, table_len: u16) -> Result<(), Exception> {
        if n == 0 || n > max {
            return Err(Exception::IllegalDataValue);
        }
        if usize::from(address) + n > usize::from(table_len) {
            return Err(Exception::IllegalDataAddress);
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]
        /// Any request: the documented outcome, never a panic, and a refused one changes
        /// nothing.
        #[test]
        fn outcomes_follow_the_spec_and_refusals_change_nothing(
            calls in prop::collection::vec(call(), 1..20),
            realtime in any::<bool>(),
        ) {
            let clock = if realtime { ClockMode::Realtime } else { ClockMode::Lockstep };
            let mut d = Device::new(&Scenario::nominal(), DeviceConfig { clock, watchdog_ms: None });
            let mut bits = vec![false; 2100];
            let mut regs = vec![0u16; 130];
            for call in calls {
                let before = dump(&d);
                let steps_before = d.plant().steps();
                let (got, want, writes) = match &call {
                    Call::ReadCoils(a, n) => (
                        d.read_coils(*a, &mut bits[..*n]),
                        expected(*a, *n, 2000, table_len(Table::Coil)),
                        false,
                    ),
                    Call::ReadInputRegisters(a, n) => (
                        d.read_input_registers(*a, &mut regs[..*n]),
                        expected(*a, *n, 125, table_len(Table::InputRegister)),
                        false,
                    ),
                    Call::WriteCoils(a, v) => (
                        d.write_multiple_coils(*a, v),
                        expected(*a, v.len(), 1968, table_len(Table::Coil)),
                        true,
                    ),
                    Call::WriteRegisters(a, v) => {
                        let mut want = expected(*a, v.len(), 123, table_len(Table::HoldingRegister));
                        let covers_step = usize::from(*a) <= usize::from(hr::STEP)
                            && usize::from(hr::STEP) < usize::from(*a) + v.len();
                        if want.is_ok() && covers_step && realtime {
                            want = Err(Exception::IllegalDataValue);
                        }
                        (d.write_multiple_registers(*a, v), want, true)
                    }
                };
                prop_assert_eq!(got, want, "{:?}", call);
                if got.is_err() || !writes {
                    prop_assert_eq!(dump(&d), before.clone(), "{:?} changed the bank", call);
                    prop_assert_eq!(d.plant().steps(), steps_before);
                }
            }
        }
    }
}
