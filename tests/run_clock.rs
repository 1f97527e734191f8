//! `ecoscan run` matches its clock to the device's: a lockstep run against a realtime
//! simulator and a realtime run against a lockstep one are refused at start, naming the
//! `--clock` to use; the default (`auto`) runs against either, in the clock the device's
//! status word names; a lockstep run whose confirmed steps the device's own clock does not
//! follow (a wrong `--device-step-ms`) ends early with exit 1 saying why. Real processes: `ecoscan sim` as a child on a kernel-chosen port,
//! `ecoscan run` as another.

mod common;

use std::process::{Command, Output};

use common::{SimProcess, relaxed_map_path};

/// `ecoscan run --quiet` of `rule` on the relaxed map against `sim` for 1 plant second at
/// speed 10, with `clock` (None: the default). These tests are about clocks, not request
/// timeouts: a request timed out by a loaded machine would leave a step unconfirmed.
fn run(sim: &SimProcess, clock: Option<&str>, report: &std::path::Path) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_ecoscan"));
    cmd.args(["run", "--quiet", "--map"])
        .arg(relaxed_map_path())
        .args(["--device", &sim.addr.to_string(), "--controller", "rule"])
        .args(["--duration", "1", "--speed", "10", "--report"])
        .arg(report);
    if let Some(c) = clock {
        cmd.args(["--clock", c]);
    }
    cmd.output().expect("ecoscan run")
}

fn realtime_sim() -> SimProcess {
    SimProcess::spawn_at("127.0.0.1:0", &["--clock", "realtime", "--speed", "10"])
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("ecoscan-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn report_json(report: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(report).expect("the report");
    serde_json::from_str(&text).expect("JSON")
}

/// `run --clock <clock>` against `sim` is refused at start, saying `reason` and naming
/// `--clock <wanted>`.
fn assert_refused(sim: &SimProcess, clock: &str, reason: &str, wanted: &str) {
    let dir = temp_dir(&format!("clock-{clock}"));
    let report = dir.join("report.json");
    let out = run(sim, Some(clock), &report);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains(&format!("--clock {clock}: {reason}")), "{err}");
    assert!(err.contains(&format!("use --clock {wanted}")), "{err}");
    assert!(!err.contains("link up"), "refused before the run: {err}");
    assert!(!report.exists(), "no run, no report");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn lockstep_against_a_realtime_device_is_refused_naming_realtime() {
    let reason = "the device runs its own clock";
    assert_refused(&realtime_sim(), "lockstep", reason, "realtime");
}

#[test]
fn realtime_against_a_lockstep_device_is_refused_naming_lockstep() {
    let reason = "the device waits for steps";
    assert_refused(&SimProcess::lockstep(&[]), "realtime", reason, "lockstep");
}

#[test]
fn the_default_clock_is_the_devices_own() {
    let dir = temp_dir("clock-auto");
    for (sim, clock) in [
        (SimProcess::lockstep(&[]), "lockstep"),
        (realtime_sim(), "realtime"),
    ] {
        let report = dir.join(format!("{clock}.json"));
        let out = run(&sim, None, &report);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{clock}: {err}");
        assert!(
            err.contains(&format!("({clock} clock, cycle 10 ms)")),
            "{err}"
        );
        let json = report_json(&report);
        assert_eq!(json["clock"], clock, "{json}");
        assert_eq!(json["unconfirmed_steps"], 0, "{json}");
        assert!(json["plant_clock_fault"].is_null(), "{json}");
        if clock == "lockstep" {
            // Every step confirmed, and the device's own clock agrees to the millisecond.
            assert_eq!(json["cycles"], 100, "{json}");
            assert!(
                (json["plant_time_s"].as_f64().unwrap_or(0.0) - 1.0).abs() < 1e-9,
                "{json}"
            );
            assert!(
                json["plant_clock_max_divergence_s"].as_f64() < Some(0.0015),
                "{json}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_device_clock_that_diverges_from_the_confirmed_steps_ends_the_run_with_exit_1() {
    // The simulator steps 10 ms per step; told 100 ms, the scan would count ten times the
    // plant time the device advanced.
    let dir = temp_dir("clock-diverged");
    let report = dir.join("report.json");
    let sim = SimProcess::lockstep(&[]);
    let out = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["run", "--quiet", "--map"])
        .arg(relaxed_map_path())
        .args(["--device", &sim.addr.to_string(), "--controller", "rule"])
        .args(["--cycle-ms", "100", "--device-step-ms", "100"])
        .args(["--duration", "60", "--speed", "1000", "--report"])
        .arg(&report)
        .output()
        .expect("ecoscan run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains(
            "the run failed: the device's plant clock diverged from the steps it confirmed"
        ),
        "{err}"
    );
    assert!(err.contains("WARN the device's plant clock is"), "{err}");
    let json = report_json(&report);
    assert!(json["cycles"].as_u64() < Some(600), "ended early: {json}");
    assert!(
        json["plant_clock_fault"]["divergence_s"].as_f64() < Some(-1.0),
        "{json}"
    );
    assert_eq!(json["safe_state"], "confirmed", "{json}");
    let _ = std::fs::remove_dir_all(&dir);
}
