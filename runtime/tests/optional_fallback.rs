//! An optional signal that is mapped but never good falls back to unmapped
//! ([`runtime::process::Fallback`]): not good on every scan for a whole episode, it is
//! reported once (one event, one report entry) and read as unmapped for the rest of the run,
//! so the scans are good again, the learner learns and a demoted running feedback is no
//! longer under a discrepancy check. Not good for less than an episode it is kept; a required
//! signal, or an optional one the controller as configured needs, is never demoted; the scans, the demoting one included, allocate nothing.
//!
//! On the in-memory register bank with the repository's `io_map.toml`, in which the signal
//! under test is moved to an address the device does not have: its read is refused with
//! IllegalDataAddress (Modbus Application Protocol Specification V1.1b3 section 7, code
//! 0x02), so its tag is Bad on every scan while the rest of the map reads good. This test
//! binary's counting allocator is its only `unsafe`: it forwards to the system allocator.

use std::sync::Arc;
use std::time::Duration;

use runtime::control::learned::{Learned, LearnedConfig, LearnedReward, RewardChoice};
use runtime::control::{Actuator, Controller, Rule, RuleConfig};
use runtime::events::{self, Describer, Event, EventReceiver, LiveStatus, Monitor, Received};
use runtime::io_map::IoMap;
use runtime::process::{Demoted, required_signals};
use runtime::scan::{Clock, RunReport, ScanConfig, Scanner};
use runtime::timing::RtReport;
use runtime::transport::MemoryBank;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// Where the signal under test is moved: far past every other discrete input (beyond any
/// read gap), and past the end of the short bank's table.
const MOVED_TO: u16 = 1000;

/// Scans of 10 ms in the default 15 s episode.
const EPISODE_SCANS: u64 = 1500;

/// The default map with `signal` moved to address [`MOVED_TO`] of its table.
fn map_with_moved(signal: &str) -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let start = text
        .find(&format!("name = \"{signal}\"\n"))
        .unwrap_or_else(|| panic!("{signal} in the map"));
    let end = start + text[start..].find("[[signal]]").expect("a next signal");
    let block = &text[start..end];
    let line = block
        .lines()
        .find(|l| l.starts_with("address = "))
        .expect("its address");
    let moved = block.replace(line, &format!("address = {MOVED_TO}"));
    let text = format!("{}{moved}{}", &text[..start], &text[end..]);
    IoMap::parse("moved.toml", &text, required_signals(true)).unwrap_or_else(|e| panic!("{e}"))
}

/// Banks for `map`: one that answers every signal, and one whose tables end before
/// [`MOVED_TO`] (the moved signal's read is refused).
fn banks(map: &IoMap) -> (MemoryBank, MemoryBank) {
    let good = MemoryBank::for_map(map);
    let cut = |len: usize| len.min(usize::from(MOVED_TO));
    let short = MemoryBank::new(
        cut(good.coils().len()),
        cut(good.discrete_inputs().len()),
        cut(good.input_registers().len()),
        cut(good.holding_registers().len()),
    );
    (good, short)
}

fn scanner<C: Controller>(map: &IoMap, controller: C) -> Scanner<C> {
    let config = ScanConfig {
        clock: Clock::Virtual,
        ..ScanConfig::default()
    };
    Scanner::new(map, controller, config).unwrap_or_else(|e| panic!("{e}"))
}

fn learner() -> Learned {
    Learned::new(LearnedConfig::default(), 5).expect("the default learner is valid")
}

fn with_monitor<C: Controller>(s: &mut Scanner<C>) -> EventReceiver {
    let (tx, rx) = events::channel(256);
    s.attach_monitor(Monitor::new(tx, Arc::new(LiveStatus::default())));
    rx
}

fn demotions(rx: &EventReceiver) -> Vec<Demoted> {
    let mut out = Vec::new();
    while let Received::Event(e) = rx.next(Duration::ZERO) {
        if let Event::SignalDemoted { demoted } = e {
            out.push(demoted);
        }
    }
    out
}

/// `n` scans against `bank` from scan `*k` on; returns how many had every input good.
fn scans<C: Controller>(s: &mut Scanner<C>, bank: &mut MemoryBank, k: &mut u64, n: u64) -> u64 {
    let mut good = 0;
    for _ in 0..n {
        *k += 1;
        good += u64::from(s.scan(bank, *k * 10_000_000).inputs_good);
    }
    good
}

fn report<C: Controller>(s: &Scanner<C>, bank: &MemoryBank) -> RunReport {
    s.report(bank, RtReport::default())
}

#[test]
fn a_feedback_bad_for_an_episode_is_demoted_once_and_the_learner_learns() {
    let map = map_with_moved("belt_conveyor_running");
    let (mut good_bank, mut short_bank) = banks(&map);
    let mut s = scanner(&map, learner());
    let rx = with_monitor(&mut s);
    let mut k = 0;

    // The feedback's read is refused: no scan is good and nothing is learned from, until
    // the scan that ends a whole episode of it.
    let good = scans(&mut s, &mut short_bank, &mut k, EPISODE_SCANS);
    assert_eq!(good, 0, "scans good while the feedback is Bad");
    assert_eq!(s.program().controller().counters().updates, 0);
    assert!(demotions(&rx).is_empty(), "demoted before a whole episode");
    let good = scans(&mut s, &mut short_bank, &mut k, 1);
    assert_eq!(
        good, 1,
        "the demoting scan reads the feedback as unmapped already"
    );
    let events = demotions(&rx);
    assert_eq!(events.len(), 1, "{events:#?}");
    let d = events[0];
    assert_eq!(
        (d.signal, d.field, d.scan, d.without),
        (
            "belt_conveyor_running",
            "belt_conveyor_running",
            EPISODE_SCANS,
            "no feedback, not monitored."
        )
    );
    // Plant time 0.00 s (the first scan) to 15.00 s; tolerance 1e-9 s.
    assert!(d.not_good_since_s.abs() < 1e-9, "{d:?}");
    assert!((d.demoted_at_s - 15.0).abs() < 1e-9, "{d:?}");
    let describer = Describer::new(map.clone(), s.image().plan().clone());
    let (_, text) = describer.describe(&Event::SignalDemoted { demoted: d });
    assert_eq!(
        text,
        "signal \"belt_conveyor_running\" (optional) not good for 15.00 s of plant time since 0.00 s: from scan 1500 on it is read as unmapped for the rest of the run — no feedback, not monitored."
    );

    // Three more episodes, still refused: every scan good, the learner learns.
    let good = scans(&mut s, &mut short_bank, &mut k, 3 * EPISODE_SCANS);
    assert_eq!(good, 3 * EPISODE_SCANS);
    let learned = s.program().controller().counters();
    assert!(learned.updates > 0, "{learned:?}");
    // Then the device answers the address, the feedback saying "not running" while the belt
    // is commanded on: a demoted feedback is not read, so no discrepancy alarm, and it stays
    // demoted (no second event).
    let good = scans(&mut s, &mut good_bank, &mut k, 2 * EPISODE_SCANS);
    assert_eq!(good, 2 * EPISODE_SCANS);
    assert!(demotions(&rx).is_empty());
    let r = report(&s, &good_bank);
    assert_eq!(r.demoted_signals, vec![d]);
    assert_eq!(r.discrepancy_alarms.get(Actuator::BeltConveyor), 0, "{r:?}");
    assert!(r.good_episodes >= 4, "{} good episodes", r.good_episodes);
    assert!(
        s.program().controller().counters().updates > learned.updates,
        "learning went on"
    );
    let json = serde_json::to_value(&r).expect("the report serializes");
    assert_eq!(
        json["demoted_signals"][0]["without"],
        "no feedback, not monitored."
    );

    // The same learner with the feedback answered from the start: the belt commanded on
    // while its feedback says "not running" raises the alarm — what the demoted feedback no
    // longer could.
    let mut control = scanner(&map, learner());
    let mut k = 0;
    scans(&mut control, &mut good_bank, &mut k, 2 * EPISODE_SCANS);
    let r = report(&control, &good_bank);
    assert_eq!(r.discrepancy_alarms.get(Actuator::BeltConveyor), 1, "{r:?}");
    assert!(r.demoted_signals.is_empty());
}

#[test]
fn a_watchdog_bit_bad_for_an_episode_is_demoted_to_never_tripped() {
    let map = map_with_moved("watchdog_tripped");
    let (_, mut short_bank) = banks(&map);
    let mut s = scanner(&map, Rule::new(RuleConfig::default()));
    let rx = with_monitor(&mut s);
    let mut k = 0;
    assert_eq!(scans(&mut s, &mut short_bank, &mut k, EPISODE_SCANS), 0);
    assert_eq!(
        scans(&mut s, &mut short_bank, &mut k, EPISODE_SCANS),
        EPISODE_SCANS
    );
    let events = demotions(&rx);
    assert_eq!(events.len(), 1, "{events:#?}");
    assert_eq!(events[0].signal, "watchdog_tripped");
    assert!(
        events[0].without.starts_with("taken as never tripped"),
        "{}",
        events[0].without
    );
    assert_eq!(report(&s, &short_bank).demoted_signals, events);
}

#[test]
fn a_signal_bad_for_less_than_an_episode_is_kept() {
    let map = map_with_moved("vacuum_pump_1_running");
    let (mut good_bank, mut short_bank) = banks(&map);
    let mut s = scanner(&map, Rule::new(RuleConfig::default()));
    let rx = with_monitor(&mut s);
    let mut k = 0;
    // Bad for 1500 scans (14.99 s from the first to the last), good once, then Bad again
    // for as long: each span is short of an episode.
    for _ in 0..2 {
        assert_eq!(scans(&mut s, &mut short_bank, &mut k, EPISODE_SCANS), 0);
        assert_eq!(scans(&mut s, &mut good_bank, &mut k, 1), 1);
    }
    // A comm loss in between does not count as not good: it restarts the span.
    short_bank.set_connected(false);
    scans(&mut s, &mut short_bank, &mut k, 10);
    short_bank.set_connected(true);
    // 1500 scans: from the first to the last 14.99 s of plant time, short of the episode.
    assert_eq!(scans(&mut s, &mut short_bank, &mut k, EPISODE_SCANS), 0);
    assert!(demotions(&rx).is_empty());
    assert!(report(&s, &short_bank).demoted_signals.is_empty());
    // The next one is 15 s after the first: a whole episode.
    assert_eq!(scans(&mut s, &mut short_bank, &mut k, 1), 1);
    assert_eq!(demotions(&rx).len(), 1);
}

#[test]
fn a_required_signal_bad_for_an_episode_is_never_demoted() {
    let map = map_with_moved("buffer_2_full");
    let (_, mut short_bank) = banks(&map);
    let mut s = scanner(&map, Rule::new(RuleConfig::default()));
    let rx = with_monitor(&mut s);
    let mut k = 0;
    assert_eq!(scans(&mut s, &mut short_bank, &mut k, 3 * EPISODE_SCANS), 0);
    assert!(demotions(&rx).is_empty());
    let r = report(&s, &short_bank);
    assert!(r.demoted_signals.is_empty());
    assert_eq!(r.good_scans, 0);
    assert_eq!(r.good_episodes, 0);
}

#[test]
fn scans_that_watch_and_demote_allocate_nothing() {
    let map = map_with_moved("vibration_conveyor_running");
    let (_, mut short_bank) = banks(&map);
    let mut s = scanner(&map, Rule::new(RuleConfig::default()));
    let rx = with_monitor(&mut s);
    let mut k = 0;
    let n = allocations(|| {
        scans(&mut s, &mut short_bank, &mut k, EPISODE_SCANS + 100);
    });
    assert_eq!(
        n,
        0,
        "allocations in {} scans with a demotion",
        EPISODE_SCANS + 100
    );
    assert_eq!(demotions(&rx).len(), 1);
}

#[test]
fn an_optional_signal_the_controller_needs_is_never_demoted() {
    // The learner's `module-flow` reward reads buffer 2's level: it has nothing to fall
    // back to, so its scans stay not good and nothing is learned.
    let map = map_with_moved("buffer_2_level");
    let (_, mut short_bank) = banks(&map);
    let config = LearnedConfig {
        reward: LearnedReward {
            kind: RewardChoice::ModuleFlow,
            ..LearnedReward::default()
        },
        ..LearnedConfig::default()
    };
    let module_flow = Learned::new(config, 5).expect("valid");
    assert_eq!(module_flow.needs(), ["buffer_2_level"]);
    let mut s = scanner(&map, module_flow);
    let rx = with_monitor(&mut s);
    let mut k = 0;
    assert_eq!(scans(&mut s, &mut short_bank, &mut k, 3 * EPISODE_SCANS), 0);
    assert!(demotions(&rx).is_empty());
    assert!(report(&s, &short_bank).demoted_signals.is_empty());
    assert_eq!(s.program().controller().counters().updates, 0);

    // The default learner does not need it: demoted after an episode.
    let mut s = scanner(&map, learner());
    let rx = with_monitor(&mut s);
    let mut k = 0;
    scans(&mut s, &mut short_bank, &mut k, EPISODE_SCANS + 1);
    assert_eq!(demotions(&rx).len(), 1);
}
