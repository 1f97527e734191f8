//! Sensor values that are not numbers or out of range (NaN, ±infinity, a signalling NaN,
//! f32::MAX, values below `min` or above `max`) reach the control program, the learner and
//! the outputs only as bad-quality tags, never as numbers. Driven through the in-memory
//! transport ([`MemoryBank`]) with a map whose levels and weight are `f32` with min/max.
//!
//! For each value and each analogue signal: the tag is Bad, `Image::value` is None, the
//! control program's signal is not good and carries no non-finite number, the decision
//! period is reported not good, and the actuator whose interlock depends on the signal is
//! off (mini hopper 1 level → belt conveyor, mini hopper 2 level → vibration conveyor,
//! dosing buffer 3 weight → vacuum pump 2); the next good value is Good again.

use runtime::control::{Action, Commands, ControlConfig, Controller, PeriodOutcome, ProcessInputs};
use runtime::image::Quality;
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, ScanConfig, Scanner};
use runtime::transport::MemoryBank;

const BITS_IN: [&str; 9] = [
    "buffer_1_empty",
    "buffer_1_full",
    "buffer_2_empty",
    "buffer_2_full",
    "buffer_3_empty",
    "buffer_3_full",
    "mini_hopper_1_overflow",
    "mini_hopper_2_overflow",
    "watchdog_tripped",
];
/// (name, min, max, a good value): f32, big word order, input registers 0, 2, 4, 6, 8.
const ANALOG: [(&str, f64, f64, f32); 5] = [
    ("mini_hopper_1_level", 0.0, 100.0, 40.0),
    ("mini_hopper_2_level", 0.0, 100.0, 40.0),
    ("buffer_1_level", 0.0, 100.0, 50.0),
    ("buffer_2_level", 0.0, 100.0, 50.0),
    ("buffer_3_weight", 0.0, 11.0, 2.0),
];
const COUNTERS: [&str; 13] = [
    "energy_belt_conveyor",
    "energy_vibration_conveyor",
    "energy_vacuum_pump_1",
    "energy_vacuum_pump_2",
    "energy_rotary_feeder",
    "air_energy_vibration_conveyor",
    "air_energy_vacuum_pump_1",
    "air_energy_vacuum_pump_2",
    "energy_total",
    "volume_delivered",
    "volume_spilled",
    "volume_shortfall",
    "volume_supplied",
];

fn map_text() -> String {
    let mut t =
        String::from("[device]\nhost = \"127.0.0.1\"\nport = 5020\nunit_id = 1\ntimeout_ms = 10\n");
    for (i, name) in [
        "vacuum_pump_1_on",
        "vibration_conveyor_on",
        "vacuum_pump_2_on",
    ]
    .iter()
    .enumerate()
    {
        t += &format!(
            "\n[[signal]]\nname = \"{name}\"\ntable = \"coil\"\naddress = {i}\ntype = \"bool\"\n"
        );
    }
    for (i, name) in BITS_IN.iter().enumerate() {
        t += &format!(
            "\n[[signal]]\nname = \"{name}\"\ntable = \"discrete_input\"\naddress = {i}\ntype = \"bool\"\n"
        );
    }
    for (i, (name, min, max, _)) in ANALOG.iter().enumerate() {
        t += &format!(
            "\n[[signal]]\nname = \"{name}\"\ntable = \"input_register\"\naddress = {}\n\
             type = \"f32\"\nword_order = \"big\"\nmin = {min:?}\nmax = {max:?}\n",
            2 * i
        );
    }
    for (i, name) in COUNTERS.iter().enumerate() {
        t += &format!(
            "\n[[signal]]\nname = \"{name}\"\ntable = \"input_register\"\naddress = {}\n\
             type = \"u32\"\nscale = 0.001\n",
            10 + 2 * i
        );
    }
    t += "\n[[signal]]\nname = \"belt_conveyor_speed_setpoint\"\ntable = \"holding_register\"\naddress = 0\ntype = \"u16\"\n";
    t += "\n[[signal]]\nname = \"heartbeat\"\ntable = \"holding_register\"\naddress = 1\ntype = \"u16\"\n";
    t
}

/// Wants everything on; records what each decision saw.
#[derive(Default)]
struct Recorder {
    seen: Vec<(ProcessInputs, Option<bool>)>,
}

impl Controller for Recorder {
    fn name(&self) -> &'static str {
        "recorder"
    }
    fn decide(
        &mut self,
        inputs: &ProcessInputs,
        _: f64,
        previous: Option<&PeriodOutcome>,
    ) -> Action {
        self.seen.push((*inputs, previous.map(|p| p.inputs_good)));
        Action {
            vacuum_pump_1_priming_s: 5.0,
            vacuum_pump_2_priming_s: 5.0,
            belt_conveyor_rpm: 1000.0,
            vibration_conveyor_on: true,
        }
    }
}

fn analog(inputs: &ProcessInputs, name: &str) -> runtime::control::Signal<f64> {
    // An optional level is mapped here: it reads `Some`; `None` would be a decoding error,
    // shown as NaN so that any comparison with a reading fails.
    let mapped = |s: runtime::control::Signal<Option<f64>>| runtime::control::Signal {
        value: s.value.unwrap_or(f64::NAN),
        good: s.good,
    };
    match name {
        "mini_hopper_1_level" => inputs.mini_hopper_1_level_pct,
        "mini_hopper_2_level" => inputs.mini_hopper_2_level_pct,
        "buffer_1_level" => mapped(inputs.buffer_1_level_pct),
        "buffer_2_level" => mapped(inputs.buffer_2_level_pct),
        _ => inputs.buffer_3_weight_kg,
    }
}

fn set_f32(bank: &mut MemoryBank, index: usize, bits: u32) {
    let regs = bank.input_registers_mut();
    regs[2 * index] = (bits >> 16) as u16;
    regs[2 * index + 1] = bits as u16;
}

/// The actuator an analogue signal's interlock guards, as (is it on?).
fn guarded_on(name: &str, c: &Commands) -> Option<bool> {
    match name {
        "mini_hopper_1_level" => Some(c.belt_conveyor_rpm > 0.0),
        "mini_hopper_2_level" => Some(c.vibration_conveyor_on),
        "buffer_3_weight" => Some(c.vacuum_pump_2_on),
        _ => None,
    }
}

#[test]
fn non_finite_and_out_of_range_values_are_bad_tags_never_numbers() {
    let map = IoMap::parse(
        "faults_sensor_values.toml",
        &map_text(),
        required_signals(false),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut bank = MemoryBank::for_map(&map);
    for (i, (_, _, _, good)) in ANALOG.iter().enumerate() {
        set_f32(&mut bank, i, good.to_bits());
    }
    let config = ScanConfig {
        clock: Clock::Realtime { speed: 1.0 },
        control: ControlConfig {
            decision_period_s: 0.010, // a decision (and a closed period) every scan
            ..ControlConfig::default()
        },
        ..ScanConfig::default()
    };
    let mut scanner = Scanner::new(&map, Recorder::default(), config).expect("scanner");
    let mut now = 0u64;
    let mut scan = |scanner: &mut Scanner<Recorder>, bank: &mut MemoryBank| {
        now += 10_000_000;
        scanner.scan(bank, now)
    };
    for _ in 0..3 {
        let o = scan(&mut scanner, &mut bank);
        assert!(o.inputs_good, "{o:?}");
    }

    // (raw f32 bits, what it is) — each is Bad for every analogue signal.
    let bad: [(u32, &str); 9] = [
        (f32::NAN.to_bits(), "NaN"),
        (0x7FA0_0000, "signalling NaN"),
        (0xFFC0_0001, "negative NaN with payload"),
        (f32::INFINITY.to_bits(), "+inf"),
        (f32::NEG_INFINITY.to_bits(), "-inf"),
        (f32::MAX.to_bits(), "f32::MAX"),
        (1.0e6f32.to_bits(), "above max"),
        ((-0.5f32).to_bits(), "below min"),
        ((-f32::MIN_POSITIVE).to_bits(), "just below 0"),
    ];
    let mut checked = 0;
    for (index, (name, _, _, good)) in ANALOG.iter().enumerate() {
        let id = map.signal(name).expect("in map");
        for (bits, what) in bad {
            set_f32(&mut bank, index, bits);
            let o = scan(&mut scanner, &mut bank);
            let case = format!("{name} = {what} ({bits:#010x})");
            assert_eq!(scanner.image().quality(id), Quality::Bad, "{case}");
            assert_eq!(scanner.image().value(id), None, "{case}");
            assert!(!o.inputs_good, "{case}");
            let (inputs, _) = *scanner.program().controller().seen.last().expect("decided");
            let signal = analog(&inputs, name);
            assert!(!signal.good && signal.get().is_none(), "{case}: {signal:?}");
            assert!(
                signal.value.is_finite(),
                "{case}: a non-finite number reached control"
            );
            if let Some(on) = guarded_on(name, &o.commands) {
                assert!(!on, "{case}: its actuator stayed on: {:?}", o.commands);
            }
            checked += 1;

            // The next good value is Good at once, and the period with the bad value was
            // reported to the controller as not good.
            set_f32(&mut bank, index, good.to_bits());
            let o = scan(&mut scanner, &mut bank);
            assert!(o.inputs_good, "{case}: not good again");
            // The conveyors follow the action again at once (so "off" above was the tag's doing).
            assert!(
                o.commands.belt_conveyor_rpm > 0.0 && o.commands.vibration_conveyor_on,
                "{case}: {:?}",
                o.commands
            );
            assert_eq!(scanner.image().value(id), Some(f64::from(*good)), "{case}");
            let (_, previous_good) = *scanner.program().controller().seen.last().unwrap();
            assert_eq!(
                previous_good,
                Some(false),
                "{case}: the bad period was learned from"
            );
        }
    }
    assert_eq!(checked, 45);
    assert_eq!(scanner.image().counters().bad_values, 45);
}
