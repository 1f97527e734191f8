//! `ecoscan run` ends by commanding every output off; when the device does not confirm that
//! write it says so and exits non-zero (its own watchdog must then act), and the report says
//! why. Against a device that answers, the safe state is confirmed and the exit code is 0.

mod common;

use std::path::Path;
use std::process::Output;

use common::{SimProcess, free_port, run_rule};

fn run(addr: &str, report: &Path) -> Output {
    run_rule(addr, "1", report)
}

fn safe_state(report: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(report).expect("the report is written either way");
    let json: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    json["safe_state"].clone()
}

#[test]
fn a_safe_state_the_device_did_not_confirm_fails_the_run() {
    let dir = std::env::temp_dir().join(format!("ecoscan-safe-state-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let report = dir.join("report.json");

    // A port nothing listens on: every request fails, the final safe-state write too.
    let out = run(&format!("127.0.0.1:{}", free_port()), &report);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("safe state NOT confirmed — the device's watchdog must act ("),
        "{err}"
    );
    assert!(
        safe_state(&report)["not_confirmed"].is_string(),
        "{}",
        safe_state(&report)
    );

    // A device that answers confirms it.
    let sim = SimProcess::lockstep(&[]);
    let out = run(&sim.addr.to_string(), &report);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert_eq!(safe_state(&report), "confirmed");
    let _ = std::fs::remove_dir_all(&dir);
}
