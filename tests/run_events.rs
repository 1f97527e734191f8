//! `ecoscan run` speaks when it fails: against a device that is not running, every scan's
//! connection is refused, the event log says so (the OS error, the request and its
//! signals) and the run exits non-zero saying why; against a simulator with another unit
//! id every request is refused, and the summary and the exit say so; a normal run exits 0
//! and its event log has no link-lost event. Real processes: `ecoscan sim` as a child on a
//! kernel-chosen port, `ecoscan run` as another.

mod common;

use std::path::Path;
use std::process::Output;

use common::{SimProcess, free_port, io_map_path, run_rule, run_rule_on};

fn run(addr: &str, report: &Path) -> Output {
    run_rule(addr, "2", report)
}

fn report_json(report: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(report).expect("the report is written either way");
    serde_json::from_str(&text).expect("JSON")
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("ecoscan-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

#[test]
fn a_device_that_is_not_running_is_named_and_fails_the_run() {
    let dir = temp_dir("events-refused");
    let report = dir.join("report.json");
    // A port nothing listens on.
    let out = run(&format!("127.0.0.1:{}", free_port()), &report);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("link lost at scan 0 (0.00 s plant time): connect: connection refused"),
        "{err}"
    );
    assert!(
        err.contains("request FC 16 WriteMultipleRegisters holding_register 2..=2 [step]"),
        "{err}"
    );
    assert!(
        err.contains("connect attempt at scan 0 failed: connect: connection refused"),
        "{err}"
    );
    assert!(err.contains("error: the run failed: no scan was good (0 of 200; 200 lost communication; last connect: connection refused)"), "{err}");
    assert!(
        err.contains("a request failed on every scan (200 of 200"),
        "{err}"
    );
    assert!(
        err.contains("safe state NOT confirmed — the device's watchdog must act ("),
        "{err}"
    );
    let json = report_json(&report);
    assert_eq!(json["good_scans"], 0);
    assert_eq!(json["last_connect_failure"], "connect: connection refused");
    assert!(
        json["failures"]["not connected"].as_u64() > Some(0),
        "{json}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_wrong_unit_id_fails_every_request_and_the_run() {
    let dir = temp_dir("events-unit-id");
    let report = dir.join("report.json");
    // The default map addresses unit 1. Its 5 ms request timeout is raised to 500 ms here:
    // every failure must be the device's exception, and under a loaded machine a 5 ms
    // timeout would add transport failures this test is not about.
    let map = dir.join("io_map.toml");
    let text = std::fs::read_to_string(io_map_path()).expect("the shipped map");
    assert!(
        text.contains("timeout_ms = 5\n"),
        "the shipped map's timeout moved"
    );
    std::fs::write(&map, text.replace("timeout_ms = 5\n", "timeout_ms = 500\n")).expect("map");
    let sim = SimProcess::lockstep(&["--unit-id", "7"]);
    let out = run_rule_on(&map, &sim.addr.to_string(), "2", &report);
    let err = String::from_utf8_lossy(&out.stderr);
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("request failed at scan 0 (the device answers)"),
        "{err}"
    );
    assert!(
        err.contains("a request failed on every scan (200 of 200"),
        "{err}"
    );
    assert!(err.contains("no scan was good"), "{err}");
    // The summary names the failed requests by kind.
    assert!(
        summary.contains("good scans 0 of 200, scans with a failed request 200"),
        "{summary}"
    );
    assert!(
        summary.contains("exception 0x0b GatewayTargetDeviceFailedToRespond"),
        "{summary}"
    );
    let json = report_json(&report);
    assert_eq!(json["failed_request_scans"], 200);
    assert_eq!(
        json["failures"]["exception 0x0b GatewayTargetDeviceFailedToRespond"],
        json["failed_requests"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_normal_run_exits_0_without_link_lost_events() {
    let dir = temp_dir("events-normal");
    let report = dir.join("report.json");
    let sim = SimProcess::lockstep(&[]);
    let out = run(&sim.addr.to_string(), &report);
    let err = String::from_utf8_lossy(&out.stderr);
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("link up: the device answers (scan 0)"),
        "{err}"
    );
    assert!(
        err.contains("safe state (every output off) confirmed by the device"),
        "{err}"
    );
    assert!(!err.contains("link lost"), "{err}");
    assert!(!err.contains("request failed"), "{err}");
    // --quiet, and not a terminal anyway: no status line.
    assert!(!err.contains("\x1b[2K"), "{err}");
    assert!(
        summary.contains(
            "good scans 200 of 200, scans with a failed request 0; failed requests 0: none"
        ),
        "{summary}"
    );
    let json = report_json(&report);
    assert_eq!(json["events_dropped"], 0);
    assert_eq!(json["failed_request_scans"], 0);
    let _ = std::fs::remove_dir_all(&dir);
}
