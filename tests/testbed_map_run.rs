//! `ecoscan run --map tests/data/testbed_map.toml` (its request timeout relaxed, as every
//! end-to-end test's not about timeouts) of the learner against a real `ecoscan sim`
//! process: every scan good, the volumes measured by the runtime (the
//! map has no volume counter), the safe state confirmed, exit 0. The testbed map has no
//! `status` word (a real plant has none), so `--clock auto` would choose realtime; the run
//! against the lockstep simulator says `--clock lockstep`. Its own test binary: no other
//! test competes with its 10 ms scans for the two cores, and paced at 10× real time so that
//! the simulator and the scan do not crowd them either (6 s of wall time).

mod common;

use std::path::Path;
use std::process::Command;

#[test]
fn the_learner_runs_over_modbus_on_the_testbed_map() {
    let sim = common::SimProcess::lockstep(&[]);
    let dir = std::env::temp_dir().join(format!("ecoscan-testbed-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let report = dir.join("report.json");
    let out = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["run", "--quiet", "--map"])
        .arg(common::relaxed_copy(Path::new(
            "tests/data/testbed_map.toml",
        )))
        .args(["--device", &sim.addr.to_string(), "--clock", "lockstep"])
        .args([
            "--controller",
            "learner",
            "--duration",
            "60",
            "--speed",
            "10",
        ])
        .arg("--report")
        .arg(&report)
        .output()
        .expect("ecoscan run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("JSON");
    let cycles = json["cycles"].as_u64().expect("cycles");
    assert_eq!(cycles, 6000, "60 s of 10 ms scans");
    assert_eq!(json["comm_lost_cycles"], 0, "{json}");
    assert_eq!(json["safe_state"], "confirmed");
    // No volume counter in the map: nothing the device reported, the runtime's own figures.
    assert!(json["device"].is_null(), "{}", json["device"]);
    let delivered = json["volume_l"].as_f64().expect("volume_l");
    assert!(
        delivered > 0.0 && delivered < 60.0 * 0.2,
        "delivered {delivered} L in 60 s"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
