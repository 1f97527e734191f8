//! `ecoscan run --controller learner --retain FILE` against `ecoscan sim --clock lockstep`,
//! both as real processes over Modbus TCP on loopback: the learner's weights are written
//! while it runs and at the end, loaded by the next run, and a corrupt file is refused before
//! the scan starts and left as it was.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{SimProcess, relaxed_map_path};
use runtime::control::PlantConstants;
use runtime::control::learned::{Learned, LearnedConfig, SignalRanges};
use runtime::retain;

fn run(addr: &str, file: &Path, seconds: u32) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["run", "--map"])
        .arg(relaxed_map_path())
        .args(["--device", addr, "--controller", "learner"])
        .args([
            "--cycle-ms",
            "100",
            "--device-step-ms",
            "10",
            "--speed",
            "1e6",
        ])
        .args([
            "--duration",
            &seconds.to_string(),
            "--retain-every",
            "2",
            "--retain",
        ])
        .arg(file)
        .output()
        .expect("ecoscan run")
}

/// The episodes the run's summary reports ("learner: … cycles (… s plant time), N episodes").
/// In lockstep a step the device did not confirm (a request lost under load) does not
/// advance plant time, so a run may end fewer episodes than its scans would give; the
/// retain file must count exactly the episodes the runs reported.
fn episodes_reported(out: &Output) -> u64 {
    let summary = String::from_utf8_lossy(&out.stdout);
    summary
        .split(" s plant time), ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no episode count in {summary}"))
}

fn fresh_learner() -> Learned {
    Learned::new(
        LearnedConfig {
            ranges: SignalRanges::of(&PlantConstants::default()),
            ..LearnedConfig::default()
        },
        7,
    )
    .expect("valid")
}

#[test]
fn weights_are_retained_across_runs_and_a_corrupt_file_is_refused() {
    let sim = SimProcess::lockstep(&[]);
    let addr = sim.addr.to_string();
    let dir = std::env::temp_dir().join(format!("ecoscan-run-retain-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("learner.retain");
    let learner = fresh_learner();

    // First run: 91 plant seconds = 6 episodes of 15 s (fewer if steps were lost), from
    // scratch.
    let out = run(&addr, &file, 91);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let first = episodes_reported(&out);
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!((4..=6).contains(&first), "{summary}");
    assert!(err.contains("not found, learning from scratch"), "{err}");
    // The summary accounts for each pump's measured cycles.
    let summary = String::from_utf8_lossy(&out.stdout);
    for pump in ["vacuum pump 1: ", "vacuum pump 2: "] {
        let line = summary
            .lines()
            .find(|l| l.contains(pump))
            .unwrap_or_else(|| panic!("no {pump} line in {summary}"));
        let cycles: u32 = line
            .split(pump)
            .nth(1)
            .and_then(|t| t.split(' ').next())
            .and_then(|n| n.parse().ok())
            .expect("a cycle count");
        assert!(cycles >= 3 && line.ends_with(" J/L"), "{line}");
    }
    let r = retain::load_expecting(&file, learner.retain_kind(), learner.snapshot_len())
        .expect("readable")
        .expect("written");
    assert_eq!(r.episodes, first, "{err}");
    // Saved every 2 episodes from the writer thread (`first / 2` times, unless the writer was
    // still copying the previous snapshot out, which skips one), then once at the end.
    let saves: u64 = err
        .split("episodes learned; ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("the retain line");
    assert!(
        ((first / 2).saturating_sub(1)..=first / 2).contains(&saves),
        "{err}"
    );
    let mut check = fresh_learner();
    check
        .restore(&r.payload)
        .expect("a snapshot the learner accepts");
    assert_ne!(r.payload, fresh_learner().export(), "the weights moved");

    // Second run loads it and continues the count.
    let out = run(&addr, &file, 46);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains(&format!("loaded ({first} episodes learned)")),
        "{err}"
    );
    let second = episodes_reported(&out);
    assert!(second >= 1, "{}", String::from_utf8_lossy(&out.stdout));
    let r = retain::load(&file).expect("readable").expect("written");
    assert_eq!(r.episodes, first + second, "{err}");

    // A flipped byte: refused by name, the run does not start, the file stays as it is.
    let mut bytes = std::fs::read(&file).expect("read");
    bytes[100] ^= 0x55;
    std::fs::write(&file, &bytes).expect("write");
    let out = run(&addr, &file, 46);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("learner.retain: corrupt retain file: checksum mismatch"),
        "{err}"
    );
    assert!(!err.contains("cycles ("), "no scan ran: {err}");
    assert_eq!(std::fs::read(&file).expect("read"), bytes);

    // --retain is for the learner only.
    let out = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["run", "--device", &addr, "--controller", "rule", "--retain"])
        .arg(&file)
        .output()
        .expect("ecoscan run");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("only the learner controller"));
    let _ = std::fs::remove_dir_all(&dir);
}
