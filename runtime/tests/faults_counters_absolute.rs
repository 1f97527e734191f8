//! Counters that cannot lie, the float meter: an `f32` counter declared an absolute reading
//! (`counter = "absolute"`) is admitted as a counter; its increase is the float subtraction
//! of two readings (no wrapping), a reading below the one before is refused as a reset or a
//! wrong reading (Bad tag, the scan not good, one message saying it fell), `max_rate`
//! applies, and its resolution at full scale (`max`) is stated against one count. Driven
//! through the in-memory bank ([`MemoryBank`]) with the repository's `io_map.toml`, whose
//! `energy_vacuum_pump_1` (a meter the control program uses: a refused reading makes its
//! scan not good) is here an f32 meter in J.

use runtime::control::{Action, Controller, PeriodOutcome, ProcessInputs};
use runtime::image::Quality;
use runtime::io_map::IoMap;
use runtime::process::{Counter, required_signals};
use runtime::scan::{Clock, ScanConfig, Scanner};
use runtime::timing::RtReport;
use runtime::transport::MemoryBank;

#[path = "support/shipped_map.rs"]
mod shipped_map;
use shipped_map::{default_map_text, with_signal};

/// `energy_vacuum_pump_1` as an f32 meter in J (scale 1), full scale `max`, with `extra` keys.
fn absolute(max: &str, extra: &str) -> String {
    absolute_scaled(1.0, max, extra)
}

/// As [`absolute`], with `scale`.
fn absolute_scaled(scale: f64, max: &str, extra: &str) -> String {
    with_signal("energy_vacuum_pump_1", |b| {
        b.replace("type = \"u32\"", "type = \"f32\"")
            .replace("scale = 0.1", &format!("scale = {scale:?}"))
            .replace(
                "max_rate = 10000.0\n",
                &format!("max_rate = 10000.0\ncounter = \"absolute\"\n{max}{extra}"),
            )
    })
}

/// The 1-based line of the first line `l` with `pred(l)` after `energy_vacuum_pump_1`'s name.
fn line_of(text: &str, pred: impl Fn(&str) -> bool) -> usize {
    text.lines()
        .enumerate()
        .skip_while(|(_, l)| *l != "name = \"energy_vacuum_pump_1\"")
        .find(|(_, l)| pred(l))
        .expect("the key")
        .0
        + 1
}

#[test]
fn an_absolute_float_counter_is_admitted_and_its_mistakes_are_named() {
    let ok = absolute("max = 1000000.0\n", "");
    let map =
        IoMap::parse("abs.toml", &ok, required_signals(false)).unwrap_or_else(|e| panic!("{e}"));
    assert!(map[map.signal("energy_vacuum_pump_1").expect("mapped")].is_absolute_counter());

    // (text, key whose line is reported, message after the key).
    let cases: [(String, &str, &str); 4] = [
        (
            absolute("", ""),
            "counter",
            "an absolute f32 counter needs max (its full scale), against which its resolution is stated",
        ),
        (
            ok.replace("counter = \"absolute\"", "counter = \"float\""),
            "counter",
            "unknown counter form \"float\" (expected \"wrapping\" or \"absolute\")",
        ),
        (
            ok.replace("counter = \"absolute\"", "counter = \"wrapping\""),
            "counter",
            "counter = \"wrapping\" does not apply to type f32 (\"wrapping\": u16, i16, u32, i32; \"absolute\": f32)",
        ),
        (
            ok.replace("type = \"f32\"", "type = \"u32\""),
            "counter",
            "counter = \"absolute\" does not apply to type u32 (\"wrapping\": u16, i16, u32, i32; \"absolute\": f32)",
        ),
    ];
    for (text, key, message) in &cases {
        let line = line_of(text, |l| l.starts_with(key));
        let Err(e) = IoMap::parse("abs.toml", text, required_signals(false)) else {
            panic!("accepted: {message}");
        };
        assert_eq!(
            e.to_string(),
            format!("abs.toml:{line}: signal \"energy_vacuum_pump_1\": key \"{key}\": {message}")
        );
    }
}

#[test]
fn the_resolution_at_full_scale_is_stated_against_one_count() {
    // (max, scale, step at full scale, coarse): an f32 holds every count up to 2^24.
    let table: [(f64, f64, f64, bool); 6] = [
        (1.0e6, 1.0, 0.0625, false),
        (16_777_215.0, 1.0, 1.0, false),
        (16_777_216.0, 1.0, 2.0, true),
        (1.0e9, 1.0, 64.0, true),
        (1.0e6, 0.1, 0.1, false), // 10^7 counts of 0.1 J: below 2^24, one step one count
        (1.0e7, 0.1, 0.8, true),  // 10^8 counts: one f32 step is 8 counts
    ];
    for (max, scale, step, coarse) in table {
        let text = absolute_scaled(scale, &format!("max = {max:.1}\n"), "");
        let map = IoMap::parse("abs.toml", &text, required_signals(false))
            .unwrap_or_else(|e| panic!("{e}"));
        let r = map[map.signal("energy_vacuum_pump_1").expect("mapped")]
            .float_resolution()
            .expect("absolute with max");
        assert!(
            (r.step - step).abs() <= 1e-9 * step,
            "max {max} scale {scale}: step {} want {step}",
            r.step
        );
        assert_eq!(r.coarse(), coarse, "max {max} scale {scale}: {r:?}");
        assert!((r.bound - scale).abs() <= 1e-12, "{r:?}");
    }
    // An integer counter has no float resolution.
    let map = IoMap::parse("ok.toml", &default_map_text(), required_signals(false))
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        map[map.signal("energy_vacuum_pump_1").expect("mapped")]
            .float_resolution()
            .is_none()
    );
}

/// A controller that keeps everything off.
struct Off;

impl Controller for Off {
    fn name(&self) -> &'static str {
        "off"
    }
    fn decide(&mut self, _: &ProcessInputs, _: f64, _: Option<&PeriodOutcome>) -> Action {
        Action::OFF
    }
}

#[test]
fn an_absolute_reading_is_subtracted_as_floats_and_a_fall_is_refused() {
    let text = absolute("max = 1000000.0\n", "");
    let map =
        IoMap::parse("abs.toml", &text, required_signals(false)).unwrap_or_else(|e| panic!("{e}"));
    let id = map.signal("energy_vacuum_pump_1").expect("mapped");
    let address = usize::from(map[id].address);
    let mut bank = MemoryBank::for_map(&map);
    let config = ScanConfig {
        clock: Clock::Realtime { speed: 1.0 },
        ..ScanConfig::default()
    };
    let mut scanner = Scanner::new(&map, Off, config).expect("scanner");
    // (reading J, quality after the scan): 10 ms scans, max_rate 10 kJ/s = 100 J per scan.
    let steps: [(f32, Quality); 8] = [
        (5000.0, Quality::Good),
        (5012.5, Quality::Good), // +12.5 J
        (5062.5, Quality::Good), // +50 J
        (0.0, Quality::Bad),     // fell 5062.5 J: the meter was reset (or the reading is wrong)
        (50.0, Quality::Good),   // +50 J from the reading before; the account counts from 0
        (400.0, Quality::Bad),   // +350 J in 10 ms: above max_rate
        (450.0, Quality::Good),  // +50 J
        (450.25, Quality::Good), // +0.25 J: a float's fraction, not a count
    ];
    for (k, (reading, quality)) in (1u64..).zip(steps) {
        let bits = reading.to_bits();
        let regs = bank.input_registers_mut();
        regs[address] = (bits >> 16) as u16;
        regs[address + 1] = bits as u16;
        let outcome = scanner.scan(&mut bank, k * 10_000_000);
        assert_eq!(
            scanner.image().quality(id),
            quality,
            "scan {k}: {reading} J"
        );
        assert_eq!(outcome.inputs_good, quality == Quality::Good, "scan {k}");
    }
    let report = scanner.report(&bank, RtReport::default());
    // The account spans the refused readings from good reading to good reading: 12.5 + 50 +
    // 50 (from zero after the fall) + 400 (50 -> 450) + 0.25 J.
    let want_kj = 0.51275;
    assert!(
        (report.energy_by_actuator_kj.vacuum_pump_1 - want_kj).abs() <= 1e-9,
        "vacuum pump 1 {} kJ want {want_kj}",
        report.energy_by_actuator_kj.vacuum_pump_1
    );
    assert_eq!(
        report.counter_faults.len(),
        1,
        "{:?}",
        report.counter_faults
    );
    let fault = &report.counter_faults[0];
    assert_eq!(fault.refused_readings, 2);
    assert_eq!(
        fault.to_string(),
        "signal \"energy_vacuum_pump_1\": implausible counter: its absolute reading fell 5062.500 J in 0.010 s (a reset or a wrong reading; counted from zero); 2 reading(s) refused, their periods not good"
    );
    // The reading's own arithmetic: a float subtraction, never a wrapping one of its bits.
    let (a, b) = (Counter::reading(5012.5, 1.0), Counter::reading(5000.0, 1.0));
    assert_eq!(a.since(&b), 12.5);
    assert_eq!(b.since(&a), 5000.0, "a fall counts from zero");
    assert_eq!(b.absolute_change(&a), Some(-12.5));
    assert_eq!(
        Counter::counts(5, 0.1).absolute_change(&Counter::counts(3, 0.1)),
        None
    );
}
