//! Counters that cannot lie: a counter must be an integer type in the map (an `f32` not
//! declared an absolute reading is refused at check and at bind, naming the signal and why;
//! the absolute `f32` counter is tested in `faults_counters_absolute`), and a reading that rises faster
//! than the map's `max_rate` is refused (Bad tag, the scan's inputs and the decision period
//! not good), with one message that suggests the other word order when it would have been
//! plausible. Driven through the in-memory bank ([`MemoryBank`]) with the repository's
//! `io_map.toml`, whose `energy_vacuum_pump_1` (a meter the control program uses: `energy_total`
//! is evaluation only) is here declared in the wrong word order.

use runtime::control::{Action, ControlConfig, Controller, PeriodOutcome, ProcessInputs};
use runtime::image::Quality;
use runtime::io_map::IoMap;
use runtime::process::{Binding, required_signals};
use runtime::scan::{Clock, ScanConfig, Scanner};
use runtime::timing::RtReport;
use runtime::transport::MemoryBank;

#[path = "support/shipped_map.rs"]
mod shipped_map;
use shipped_map::{default_map_text, with_signal};

/// A counter a map may have (an evaluation-only one: its kind is checked when it is mapped,
/// by the binding that `map check` and every run go through).
const COUNTER: &str = "volume_delivered";

#[test]
fn a_float_counter_is_refused_at_check_and_at_bind() {
    let text = with_signal(COUNTER, |b| {
        b.replace("type = \"u32\"", "type = \"f32\"")
            .replace("max_rate = 50.0\n", "")
    });
    let why = "a counter: an integer type (u16, i16, u32 or i32: its increase is a difference of raw counts, which a float's bits are not) or an f32 declared counter = \"absolute\"";
    let map = IoMap::parse("f32.toml", &text, &[]).expect("valid without the program's needs");
    let Err(e) = Binding::bind(&map, false) else {
        panic!("an f32 counter was bound");
    };
    assert_eq!(
        e.to_string(),
        format!(
            "f32.toml: signal \"volume_delivered\": the control program needs {why} it reads, found type f32 with access \"read\""
        )
    );
    // `max_rate` on a float is refused where it is written.
    let text = with_signal(COUNTER, |b| b.replace("type = \"u32\"", "type = \"f32\""));
    let line = text
        .lines()
        .enumerate()
        .skip_while(|(_, l)| *l != "name = \"volume_delivered\"")
        .find(|(_, l)| l.starts_with("max_rate"))
        .expect("its max_rate")
        .0
        + 1;
    let Err(e) = IoMap::parse("f32.toml", &text, &[]) else {
        panic!("max_rate on f32 accepted");
    };
    assert_eq!(
        e.to_string(),
        format!(
            "f32.toml:{line}: signal \"volume_delivered\": key \"max_rate\": applies to counters only: integer types (u16, i16, u32, i32), or an f32 declared counter = \"absolute\"; not f32"
        )
    );
}

/// Records, at each decision, whether the period before it was good.
#[derive(Default)]
struct Recorder {
    previous_good: Vec<Option<bool>>,
}

impl Controller for Recorder {
    fn name(&self) -> &'static str {
        "recorder"
    }
    fn decide(&mut self, _: &ProcessInputs, _: f64, previous: Option<&PeriodOutcome>) -> Action {
        self.previous_good.push(previous.map(|p| p.inputs_good));
        Action::OFF
    }
}

#[test]
fn a_counter_in_the_wrong_word_order_is_refused_and_not_learned_from() {
    // The device holds energy_vacuum_pump_1 high word first (big); the map says little.
    let text = with_signal("energy_vacuum_pump_1", |b| {
        b.replace("word_order = \"big\"", "word_order = \"little\"")
    });
    let map = IoMap::parse("swapped.toml", &text, required_signals(false))
        .unwrap_or_else(|e| panic!("{e}"));
    let id = map.signal("energy_vacuum_pump_1").expect("mapped");
    let address = usize::from(map[id].address);
    let mut bank = MemoryBank::for_map(&map);
    let config = ScanConfig {
        clock: Clock::Realtime { speed: 1.0 },
        control: ControlConfig {
            decision_period_s: 0.010, // a decision (and a closed period) every scan
            ..ControlConfig::default()
        },
        ..ScanConfig::default()
    };
    let mut scanner = Scanner::new(&map, Recorder::default(), config).expect("scanner");
    let mut now_ns = 0u64;
    let mut device_counts = 0u32;
    let mut scan = |scanner: &mut Scanner<Recorder>, bank: &mut MemoryBank, rise: u32| {
        device_counts += rise;
        let regs = bank.input_registers_mut();
        regs[address] = (device_counts >> 16) as u16;
        regs[address + 1] = device_counts as u16;
        now_ns += 10_000_000;
        scanner.scan(bank, now_ns)
    };
    // A still counter is plausible in any word order.
    for _ in 0..3 {
        let o = scan(&mut scanner, &mut bank, 0);
        assert!(o.inputs_good, "{o:?}");
    }
    // 5 counts (0.5 J) per 10 ms scan is 50 W; read little-endian, each is 5 × 65536 counts.
    for k in 0..5 {
        let o = scan(&mut scanner, &mut bank, 5);
        assert_eq!(scanner.image().quality(id), Quality::Bad, "scan {k}");
        assert!(!o.inputs_good, "scan {k}: {o:?}");
    }
    // Every period with a refused reading reached the controller as not good.
    let seen = &scanner.program().controller().previous_good;
    assert_eq!(
        seen[seen.len() - 4..],
        [Some(false); 4],
        "a period with an implausible counter was learned from: {seen:?}"
    );
    let report = scanner.report(&bank, RtReport::default());
    assert_eq!(
        report.counter_faults.len(),
        1,
        "{:?}",
        report.counter_faults
    );
    let fault = &report.counter_faults[0];
    assert_eq!(fault.suggested_word_order, Some("big"));
    assert_eq!(
        fault.to_string(),
        "signal \"energy_vacuum_pump_1\": implausible counter: rose 32768.0 J in 0.010 s (max_rate 10000 J/s); 5 reading(s) refused, their periods not good; with word_order = \"big\" it would have risen 0.5 J: check the map's word_order"
    );
    // The other counters of the same device were never refused.
    assert!(
        report
            .counter_faults
            .iter()
            .all(|f| f.signal == "energy_vacuum_pump_1")
    );
}

#[test]
fn a_counter_in_the_right_word_order_is_never_refused() {
    let map = IoMap::parse("ok.toml", &default_map_text(), required_signals(false))
        .unwrap_or_else(|e| panic!("{e}"));
    let id = map.signal("energy_vacuum_pump_1").expect("mapped");
    let address = usize::from(map[id].address);
    let mut bank = MemoryBank::for_map(&map);
    let mut scanner = Scanner::new(
        &map,
        Recorder::default(),
        ScanConfig {
            clock: Clock::Realtime { speed: 1.0 },
            ..ScanConfig::default()
        },
    )
    .expect("scanner");
    // 50 W across the low word's carry: 65530 .. 65580 counts.
    let mut counts = 65_530u32;
    for k in 0..10u64 {
        counts += 5;
        let regs = bank.input_registers_mut();
        regs[address] = (counts >> 16) as u16;
        regs[address + 1] = counts as u16;
        let o = scanner.scan(&mut bank, (k + 1) * 10_000_000);
        assert!(o.inputs_good, "scan {k}: {o:?}");
    }
    assert!(
        scanner
            .report(&bank, RtReport::default())
            .counter_faults
            .is_empty()
    );
}
