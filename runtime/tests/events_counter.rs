//! A counter's implausible reading as a live event: with a monitor attached, the first
//! refused reading of a counter ([`runtime::process::CounterCheck`]) is queued once per run,
//! however many readings follow it refused, and described with the signal, its unit and the
//! word-order hint; the scans that find and queue it allocate nothing.
//!
//! On the in-memory register bank with the repository's `io_map.toml`, whose `energy_total`
//! is here declared in the wrong word order. This test binary's counting allocator is its
//! only `unsafe`: it forwards to the system allocator.

use std::sync::Arc;
use std::time::Duration;

use runtime::control::{Rule, RuleConfig};
use runtime::events::{self, Describer, Event, LiveStatus, Monitor, Received, Severity};
use runtime::io_map::{IoMap, WordOrder};
use runtime::process::required_signals;
use runtime::scan::{Clock, ScanConfig, Scanner};
use runtime::timing::RtReport;
use runtime::transport::MemoryBank;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// The default map with `energy_total` declared low word first (the device holds it high
/// word first).
fn swapped_map() -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../io_map.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let start = text.find("name = \"energy_total\"").expect("energy_total");
    let end = start + text[start..].find("[[signal]]").expect("a next signal");
    let block = text[start..end].replace("word_order = \"big\"", "word_order = \"little\"");
    assert_ne!(
        block,
        text[start..end],
        "energy_total has word_order = \"big\""
    );
    let text = format!("{}{block}{}", &text[..start], &text[end..]);
    IoMap::parse("swapped.toml", &text, required_signals(true)).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn an_implausible_counter_is_one_event_with_the_word_order_hint_and_no_allocation() {
    let map = swapped_map();
    let id = map.signal("energy_total").expect("mapped");
    let address = usize::from(map[id].address);
    let mut bank = MemoryBank::for_map(&map);
    let config = ScanConfig {
        clock: Clock::Realtime { speed: 1.0 },
        ..ScanConfig::default()
    };
    let mut s = Scanner::new(&map, Rule::new(RuleConfig::default()), config)
        .unwrap_or_else(|e| panic!("{e}"));
    let (tx, rx) = events::channel(64);
    s.attach_monitor(Monitor::new(tx, Arc::new(LiveStatus::default())));
    let describer = Describer::new(map.clone(), s.image().plan().clone());

    let mut counts = 0u32;
    let n = allocations(|| {
        for k in 0..200u64 {
            // Still for 3 scans, then 5 counts (0.5 J) per 10 ms scan: 50 W, which read
            // low word first is 5 × 65536 counts a scan.
            if k >= 3 {
                counts += 5;
            }
            let regs = bank.input_registers_mut();
            regs[address] = (counts >> 16) as u16;
            regs[address + 1] = counts as u16;
            s.scan(&mut bank, (k + 1) * 10_000_000);
        }
    });
    assert_eq!(n, 0, "allocations in 200 scans with a refused counter");

    let mut counter_events = Vec::new();
    while let Received::Event(e) = rx.next(Duration::ZERO) {
        if let Event::CounterImplausible { scan, fault } = e {
            counter_events.push((scan, fault));
        }
    }
    assert_eq!(counter_events.len(), 1, "{counter_events:#?}");
    let (scan, fault) = counter_events[0];
    assert_eq!(scan, 3);
    assert_eq!(fault.signal, "energy_total");
    assert_eq!(fault.swapped, Some((WordOrder::Big, 0.5)));
    let report = s.report(&bank, RtReport::default());
    assert_eq!(report.events_dropped, 0);
    assert_eq!(report.counter_faults.len(), 1);
    assert!(report.counter_faults[0].refused_readings > 1);

    let (severity, text) = describer.describe(&Event::CounterImplausible { scan, fault });
    assert_eq!(severity, Severity::Error);
    assert_eq!(
        text,
        "at scan 3 (0.03 s plant time): signal \"energy_total\": implausible counter: rose 32768.0 J in 0.010 s (max_rate 10000 J/s); with word_order = \"big\" it would have risen 0.5 J: check the map's word_order; its readings are refused, their periods not good"
    );
}
