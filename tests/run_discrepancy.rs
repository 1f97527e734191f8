//! Actuators that do not obey, end to end: `ecoscan sim` with a belt conveyor that cannot
//! be stopped (the scenario's `[faults] belt_conveyor_cannot_stop`) and `ecoscan run` of
//! `rule` over Modbus TCP. The belt's running feedback (a discrete input of the default
//! map) says it runs after `rule` has commanded it off at mini hopper 1's stop level: the
//! run raises the belt's discrepancy alarm once, logs it, counts it in the report and exits
//! non-zero saying why. The same plant without the fault raises
//! nothing and exits 0.

mod common;

use std::path::Path;

use common::{SimProcess, run_rule};

/// Vacuum pump 1 held off by a full buffer 2 (and the stages below it full), so the belt
/// fills mini hopper 1 from 55 % to `rule`'s 80 % stop level within seconds.
const LEVELS: &str = "[initial]\nbuffer_1_pct = 80.0\nmini_hopper_1_pct = 55.0\nbuffer_2_pct = 95.0\nmini_hopper_2_pct = 95.0\nbuffer_3_pct = 90.0\n";

fn run_with(scenario: &str, dir: &Path) -> (std::process::Output, serde_json::Value) {
    std::fs::create_dir_all(dir).expect("temp dir");
    let file = dir.join("scenario.toml");
    std::fs::write(&file, scenario).expect("scenario");
    let report = dir.join("report.json");
    let sim = SimProcess::lockstep(&["--scenario", file.to_str().expect("utf-8 path")]);
    let out = run_rule(&sim.addr.to_string(), "30", &report);
    let text = std::fs::read_to_string(&report).expect("the report is written either way");
    (out, serde_json::from_str(&text).expect("JSON"))
}

#[test]
fn a_belt_that_cannot_be_stopped_raises_its_alarm_and_fails_the_run() {
    let dir = std::env::temp_dir().join(format!("ecoscan-discrepancy-{}", std::process::id()));
    let (out, json) = run_with(
        &format!("{LEVELS}[faults]\nbelt_conveyor_cannot_stop = true\n"),
        &dir.join("fault"),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("belt_conveyor runs although commanded off"),
        "{err}"
    );
    assert!(
        err.contains("an actuator did not obey its command (discrepancy alarms: belt_conveyor 1)"),
        "{err}"
    );
    assert!(
        summary
            .contains("discrepancy alarms (feedback disagreed with the command): belt_conveyor 1"),
        "{summary}"
    );
    let alarms = &json["discrepancy_alarms"];
    assert_eq!(alarms["belt_conveyor"], 1, "{json}");
    assert_eq!(alarms["vacuum_pump_1"], 0, "{json}");
    assert_eq!(alarms["vibration_conveyor"], 0, "{json}");
    assert_eq!(alarms["vacuum_pump_2"], 0, "{json}");
    // (The lock-out never has to override `rule` here: mini hopper 1 never falls back to
    // its start level; `runtime/tests/control_discrepancy.rs` shows it acting.)

    // The same plant whose belt obeys: no alarm, exit 0.
    let (out, json) = run_with(LEVELS, &dir.join("healthy"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("discrepancy alarm"), "{err}");
    assert_eq!(json["discrepancy_alarms"]["belt_conveyor"], 0, "{json}");
    let _ = std::fs::remove_dir_all(&dir);
}
