//! The testbed maps (`tests/data/testbed_map.toml`, metered per drive, and
//! `tests/data/testbed_map_per_module.toml`): only what the laboratory testbed has.
//!
//! - Each holds exactly the signals the control program requires (and `step`, for the clocks
//!   that step a simulator), one complete set of energy meters and the air meters — no
//!   optional signal beyond those, no evaluation-only one — and each of its entries is the
//!   shipped `io_map.toml`'s entry of the same name, so the two cannot drift apart.
//! - `ecoscan map check` accepts both and states their metering.
//! - `ecoscan train --map` runs every controller on each (20 episodes, 2 seeds) with no spill
//!   and no shortfall by the simulator's truth.
//! - `ecoscan run --map` over Modbus: `tests/testbed_map_run.rs` (a binary of its own, so
//!   that no training runs beside its 10 ms scans).
//!
//! The learning figures of 10 seeds are README's (`ecoscan train --map
//! tests/data/testbed_map.toml --scenario drift`).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use runtime::io_map::IoMap;
use runtime::process::{Class, SIGNALS};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// The energy meters of a metering set.
const PER_DRIVE: [&str; 5] = [
    "energy_belt_conveyor",
    "energy_vibration_conveyor",
    "energy_vacuum_pump_1",
    "energy_vacuum_pump_2",
    "energy_rotary_feeder",
];
const PER_MODULE: [&str; 3] = ["energy_module_1", "energy_module_2", "energy_module_3"];
const AIR: [&str; 3] = [
    "air_energy_vibration_conveyor",
    "air_energy_vacuum_pump_1",
    "air_energy_vacuum_pump_2",
];

#[test]
fn each_testbed_map_is_the_required_set_with_one_metering_and_the_shipped_addresses() {
    let shipped = IoMap::load(repo("io_map.toml"), &[]).expect("io_map.toml");
    let required: Vec<&str> = SIGNALS
        .iter()
        .filter(|s| s.class.is_required(true))
        .map(|s| s.name)
        .collect();
    assert!(required.contains(&"step") && required.contains(&"buffer_3_weight"));
    for (file, meters) in [
        ("tests/data/testbed_map.toml", &PER_DRIVE[..]),
        ("tests/data/testbed_map_per_module.toml", &PER_MODULE[..]),
    ] {
        let map = IoMap::load(repo(file), &[]).expect(file);
        let mut want: Vec<&str> = required
            .iter()
            .copied()
            .chain(meters.iter().copied())
            .collect();
        want.extend(AIR);
        want.sort_unstable();
        let mut got: Vec<&str> = map.signals().iter().map(|s| s.name.as_str()).collect();
        got.sort_unstable();
        assert_eq!(got, want, "{file}");
        for s in map.signals() {
            let class = SIGNALS
                .iter()
                .find(|d| d.name == s.name)
                .map(|d| d.class)
                .expect("a signal of the process image");
            assert!(
                !matches!(class, Class::Reported),
                "{file}: {} is evaluation only",
                s.name
            );
            let id = shipped.signal(&s.name).expect("in io_map.toml");
            let at_line = |x: &runtime::io_map::Signal| runtime::io_map::Signal {
                line: 0,
                ..x.clone()
            };
            assert_eq!(
                at_line(s),
                at_line(&shipped[id]),
                "{file}: {} differs from io_map.toml",
                s.name
            );
        }
        assert_eq!(map.device(), shipped.device(), "{file}: [device]");
        assert_eq!(map.plant(), shipped.plant(), "{file}: [plant]");
    }
}

#[test]
fn map_check_accepts_both_and_states_the_metering() {
    for (file, metering) in [
        ("tests/data/testbed_map.toml", "energy metered per drive"),
        (
            "tests/data/testbed_map_per_module.toml",
            "energy metered per module",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["map", "check", file])
            .output()
            .expect("ecoscan map check");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{file}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.contains(&format!("{file}: ok,")), "{text}");
        assert!(text.contains(&format!("metering: {metering}")), "{text}");
        assert!(
            text.contains("; instrument air metered and counted"),
            "{text}"
        );
    }
}

#[test]
fn every_controller_trains_on_the_testbed_maps_without_spill_or_shortfall() {
    for file in [
        "tests/data/testbed_map.toml",
        "tests/data/testbed_map_per_module.toml",
    ] {
        let tag = Path::new(file)
            .file_stem()
            .and_then(|s| s.to_str())
            .expect("name");
        let out =
            std::env::temp_dir().join(format!("ecoscan-testbed-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let status = common::train(&out, &["--no-plots", "--map", file]);
        assert!(status.success(), "{file}");
        let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
        let json: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        for controller in ["paper_baseline", "rule", "learned"] {
            let c = &json[controller];
            let ratio = c["energy_vs_limit"]["mean"].as_f64().expect("a ratio");
            // 20 episodes from empty hoppers: far from settled, but a finite plant figure
            // at or above the limit.
            assert!((1.0..3.0).contains(&ratio), "{file} {controller}: {ratio}");
            assert_eq!(
                c["spill_l"]["mean"].as_f64(),
                Some(0.0),
                "{file} {controller}"
            );
            assert_eq!(
                c["shortfall_l"]["mean"].as_f64(),
                Some(0.0),
                "{file} {controller}"
            );
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}
