//! The repository's `io_map.toml`, as the runtime loads it, agrees with the simulator's device
//! manual ([`plant_sim::layout::LAYOUT`]): every signal's table, address, type, scale,
//! offset, unit and word order match the layout entry of the same name, every layout entry is
//! mapped exactly once, and `[device]` points at the simulator's default address.
//!
//! The two crates know nothing of each other (the runtime knows a device only through its
//! map), so this test lives in the root package, which depends on both.

use plant_sim::layout::{LAYOUT, by_name};
use runtime::io_map::{IoMap, WordOrder};

fn io_map() -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml");
    IoMap::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn every_signal_matches_the_device_layout() {
    let map = io_map();
    for sig in map.signals() {
        let name = &sig.name;
        let reg = by_name(name).unwrap_or_else(|| panic!("io_map signal {name} not in LAYOUT"));
        assert_eq!(sig.table.name(), reg.table.name(), "{name}: table");
        assert_eq!(sig.address, reg.address, "{name}: address");
        assert_eq!(sig.data_type.name(), reg.data_type.name(), "{name}: type");
        assert!(
            (sig.scale - reg.scale).abs() <= 1e-12 * reg.scale.abs(),
            "{name}: scale {} vs layout {}",
            sig.scale,
            reg.scale
        );
        assert_eq!(sig.offset, 0.0, "{name}: offset");
        assert_eq!(sig.unit, reg.unit, "{name}: unit");
        assert_eq!(sig.notation(), reg.notation(), "{name}: notation");
        // The layout's only word order is high word first; the loader rejects a word order
        // on 16-bit and bit signals.
        if sig.data_type.width() == 2 {
            assert_eq!(sig.word_order, WordOrder::Big, "{name}: word_order");
        }
    }
}

#[test]
fn every_layout_entry_is_mapped_once() {
    let map = io_map();
    for reg in LAYOUT {
        let n = map.signals().iter().filter(|s| s.name == reg.name).count();
        assert_eq!(n, 1, "{} is mapped {n} times in io_map.toml", reg.name);
    }
    assert_eq!(
        map.len(),
        LAYOUT.len(),
        "io_map.toml has signals beyond the layout"
    );
}

#[test]
fn device_section_targets_the_simulator_default() {
    let map = io_map();
    let device = map.device();
    assert_eq!(
        (device.socket_addr(), device.unit_id),
        (
            plant_sim::server::DEFAULT_BIND,
            plant_sim::server::DEFAULT_UNIT_ID
        ),
        "[device] host/port/unit_id must match the simulator's defaults"
    );
}
