//! `ecoscan run` falls back from an optional signal that is mapped but never good: against
//! the simulator, with a map whose `buffer_1_level` accepts only 200..300 % (so every reading
//! is Bad), the run is told once in the event log, listed in the summary and in the report's
//! `demoted_signals`, and the scans after the demotion are good. Real processes: `ecoscan
//! sim` as a child on a kernel-chosen port, `ecoscan run` as another.

mod common;

use std::process::Command;

use common::{SimProcess, relaxed_map_path};

#[test]
fn a_level_that_is_never_good_is_demoted_once_and_the_run_goes_on() {
    let dir = std::env::temp_dir().join(format!("ecoscan-run-fallback-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    // The relaxed map: a request timed out by a loaded machine would make a scan not good
    // and move the counts below.
    let text = std::fs::read_to_string(relaxed_map_path()).expect("the relaxed map");
    let block = "name = \"buffer_1_level\"\n";
    assert!(text.contains(block));
    let text = text.replace(block, &format!("{block}min = 200.0\nmax = 300.0\n"));
    let map = dir.join("never_good.toml");
    std::fs::write(&map, text).expect("write the map");
    let report = dir.join("report.json");
    let sim = SimProcess::lockstep(&[]);
    let out = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["run", "--quiet", "--map"])
        .arg(&map)
        .args(["--device", &sim.addr.to_string(), "--controller", "rule"])
        .args(["--duration", "20", "--speed", "1000", "--report"])
        .arg(&report)
        .output()
        .expect("ecoscan run");
    let err = String::from_utf8_lossy(&out.stderr);
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{err}\n{summary}");
    let told = "signal \"buffer_1_level\" (optional) not good for 15.00 s of plant time since 0.00 s: from scan 1500 on it is read as unmapped for the rest of the run — unavailable; the buffer's switches tell enough.";
    assert_eq!(err.matches(told).count(), 1, "{err}");
    assert!(
        summary.lines().any(|l| l
            == "  optional signal buffer_1_level not good for an episode since 0.00 s: read as unmapped from 15.00 s to the end of the run (unavailable; the buffer's switches tell enough.)"),
        "{summary}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("the report")).expect("JSON");
    let demoted = json["demoted_signals"].as_array().expect("a list");
    assert_eq!(demoted.len(), 1, "{json}");
    assert_eq!(demoted[0]["signal"], "buffer_1_level");
    assert_eq!(demoted[0]["scan"], 1500);
    // 2000 scans: the 1500 before the demotion not good, the 500 from it on good.
    assert_eq!(json["cycles"], 2000);
    assert_eq!(json["good_scans"], 500, "{json}");
    let _ = std::fs::remove_dir_all(&dir);
}
