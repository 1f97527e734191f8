//! The shipped per-module map (`plant_sim/maps/per_module.toml`) agrees with the simulator
//! served as one device per module (`ecoscan sim --per-module`): it is the single-device
//! `io_map.toml` signal for signal (same table, address, type, scale, unit, word order),
//! each signal on the device of the module that answers its address
//! ([`plant_sim::modules::module_of`]), the devices named and ported as the simulator binds
//! them by default, and the same plant constants.

use plant_sim::layout::Table as SimTable;
use plant_sim::modules::{MODULES, device_name, module_of};
use runtime::io_map::{IoMap, Table};

fn load(relative: &str) -> IoMap {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(relative);
    IoMap::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"))
}

fn sim_table(table: Table) -> SimTable {
    match table {
        Table::Coil => SimTable::Coil,
        Table::DiscreteInput => SimTable::DiscreteInput,
        Table::InputRegister => SimTable::InputRegister,
        Table::HoldingRegister => SimTable::HoldingRegister,
    }
}

#[test]
fn every_signal_is_the_single_device_maps_on_its_modules_device() {
    let single = load("io_map.toml");
    let per_module = load("plant_sim/maps/per_module.toml");
    assert_eq!(per_module.len(), single.len(), "signal count");
    let mut per_device = [0usize; 3];
    for s in single.signals() {
        let id = per_module
            .signal(&s.name)
            .unwrap_or_else(|| panic!("{} is not in the per-module map", s.name));
        let p = &per_module[id];
        assert_eq!(
            (p.table, p.address, p.data_type, p.word_order, &p.unit),
            (s.table, s.address, s.data_type, s.word_order, &s.unit),
            "{}",
            s.name
        );
        assert!(
            (p.scale - s.scale).abs() <= 1e-12 * s.scale.abs(),
            "{}: scale",
            s.name
        );
        let module = module_of(sim_table(s.table), s.address);
        let device = per_module
            .device_by_id(p.device)
            .unwrap_or_else(|| panic!("{}: no device", s.name));
        assert_eq!(device.name, device_name(module), "{}: device", s.name);
        per_device[usize::from(module - 1)] += 1;
    }
    // Module 1 holds the plant-wide registers too; module 2 has four stages' signals.
    assert_eq!(per_device, [22, 16, 13], "signals per module device");
    assert_eq!(per_module.plant(), single.plant(), "plant constants");
}

#[test]
fn the_devices_are_where_the_simulator_listens_by_default() {
    let map = load("plant_sim/maps/per_module.toml");
    let bind = plant_sim::server::DEFAULT_BIND;
    assert_eq!(map.devices().len(), MODULES.len());
    for (device, module) in map.devices().iter().zip(MODULES) {
        assert_eq!(device.name, device_name(module));
        assert_eq!(device.host, bind.ip(), "{}", device.name);
        assert_eq!(
            device.port,
            bind.port() + u16::from(module - 1),
            "{}",
            device.name
        );
        assert_eq!(
            device.unit_id,
            plant_sim::server::DEFAULT_UNIT_ID,
            "{}",
            device.name
        );
        // Each device answers only its module's addresses: no read may bridge them.
        assert_eq!(device.max_gap, 0, "{}", device.name);
    }
}
