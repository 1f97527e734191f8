//! `ecoscan demo` (what `ecoscan` alone runs), shortened: the nominal and the drifted
//! plant's tables, the report and the pictures are written, nothing spills, and no simulator process outlives the demo, neither
//! on success nor on SIGTERM.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ecoscan-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The simulator pids the demo announced on stderr ("...: simulator pid N at ...").
fn sim_pids(stderr: &str) -> Vec<i32> {
    stderr
        .lines()
        .filter_map(|l| l.split("simulator pid ").nth(1))
        .filter_map(|rest| rest.split_whitespace().next()?.parse().ok())
        .collect()
}

/// Whether `pid` is a live (not zombie) process.
fn alive(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => false,
        // Field 3 is the state; Z = zombie (dead, not yet reaped by its parent).
        Ok(stat) => stat
            .rsplit(')')
            .next()
            .and_then(|s| s.split_whitespace().next())
            .is_some_and(|state| state != "Z"),
    }
}

#[test]
fn demo_short_run_prints_the_table_writes_report_and_picture_and_stops_its_simulators() {
    let out = out_dir("demo");
    let output = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args([
            "demo",
            "--episodes",
            "2",
            "--drift-episodes",
            "2",
            "--baseline-episodes",
            "2",
            "--window",
            "1",
        ])
        .args(["--realtime-s", "1", "--speed", "10"])
        .arg("--map")
        .arg(repo("io_map.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run ecoscan demo");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stdout}\n{stderr}");
    // One simulator per controller plus the realtime one, all gone.
    let pids = sim_pids(&stderr);
    assert!(pids.len() >= 3, "{stderr}");
    for pid in &pids {
        assert!(!alive(*pid), "simulator {pid} outlived the demo");
    }
    // Two tables (nominal, drifted), each with its header naming the episodes, the cycle and
    // the clock, and the line saying what the limit is and what could be saved.
    assert!(
        stdout.contains("Nominal plant: paper-baseline episodes 1-2"),
        "{stdout}"
    );
    assert!(
        stdout.contains("Drifted plant (") && stdout.contains("paper-baseline episodes 3-4"),
        "{stdout}"
    );
    assert_eq!(
        stdout
            .matches("scan every 100 ms of plant time (10 simulator steps of 10 ms)")
            .count(),
        2,
        "{stdout}"
    );
    assert_eq!(
        stdout.matches("any controller could save at most").count(),
        2
    );
    // A row per controller and table, paper-baseline as the 0 % reference, no spill; the
    // x limit figure with its bound.
    for controller in ["paper-baseline", "rule", "learner"] {
        let rows: Vec<Vec<&str>> = stdout
            .lines()
            .map(|l| l.split_whitespace().collect::<Vec<_>>())
            .filter(|c| c.first() == Some(&controller) && c.len() > 1)
            .filter(|c| c[1].parse::<f64>().is_ok())
            .collect();
        assert_eq!(rows.len(), 2, "{controller}: {stdout}");
        for cells in rows {
            assert!(cells[3].starts_with('±'), "{cells:?}"); // the bound of x limit
            assert_eq!(cells[4], "0.000", "{cells:?}"); // spill L
        }
    }
    assert_eq!(stdout.matches("+0.0 %").count(), 2, "{stdout}");
    assert!(stdout.contains("Interlock trips ("), "{stdout}");
    assert!(stdout.contains("lateness us p50 "), "{stdout}");
    // The report, with every episode.
    let report: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("report.json")).expect("report.json"),
    )
    .expect("valid JSON");
    let controllers = report["controllers"].as_array().expect("controllers");
    assert!(controllers.len() >= 2);
    for c in controllers {
        assert_eq!(c["report"]["episodes"], 4, "{}", c["report"]["controller"]);
        assert_eq!(c["change_after_episodes"], 2);
        assert_eq!(c["report"]["spill_l"], 0.0);
        assert_eq!(c["report"]["comm_lost_cycles"], 0);
        // Over a 1-episode start-up window the stock grows, so the corrected energy may be
        // anything finite; the metered energy is positive.
        for phase in ["nominal", "drift"] {
            let w = &c[phase];
            assert_eq!(w["episodes"], 1, "{phase}");
            let ej = w["energy_j_per_l"].as_f64().expect("J/L");
            assert!(ej.is_finite(), "{ej}");
            let metered = w["energy_kj"].as_f64().expect("kJ");
            assert!(metered > 0.0, "{metered}");
            let bound = w["unseen_stock_bound"].as_f64().expect("bound");
            assert!(bound.is_finite(), "{bound}");
        }
    }
    // The in-process reference of the same plant, before and after the change.
    assert_eq!(report["reference"]["nominal"]["episodes"], 2);
    assert_eq!(report["reference"]["drift"]["episodes"], 4);
    assert_eq!(report["realtime"]["clock"], "realtime");
    assert!(report["realtime"]["cycles"].as_u64().expect("cycles") > 0);
    // The picture: an SVG with one line per controller.
    let svg = std::fs::read_to_string(out.join("learning_curves.svg")).expect("svg");
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    // plotters draws each curve and axis as a polyline: the axes and two curves (episodes,
    // trailing mean) per controller at least.
    assert!(svg.matches("<polyline").count() > 2 * controllers.len());
    // The actuator timelines: one episode per controller, scan by scan (150 scans of
    // 100 ms), written next to the report.
    let timelines = std::fs::read_to_string(out.join("actuator_timelines.svg")).expect("svg");
    assert!(timelines.starts_with("<svg") && timelines.trim_end().ends_with("</svg>"));
    for c in controllers {
        let samples = c["last_episode"]["samples"].as_array().expect("samples");
        assert!((150..=151).contains(&samples.len()), "{}", samples.len());
        let t_end = samples.last().expect("a sample")["t_s"]
            .as_f64()
            .expect("t");
        assert!((14.8..=15.01).contains(&t_end), "{t_end}");
    }
    assert!(stdout.contains(&format!(
        "pictures: {}",
        out.join("learning_curves.svg").display()
    )));
    let _ = std::fs::remove_dir_all(&out);
}

fn wait_exit(child: &mut std::process::Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

fn sigterm_during(phase_args: &[&str], announce: &str, out: &Path) {
    let mut demo = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .arg("demo")
        .args(phase_args)
        .arg("--map")
        .arg(repo("io_map.toml"))
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start ecoscan demo");
    let stderr = demo.stderr.take().expect("piped stderr");
    let mut lines = BufReader::new(stderr).lines();
    // Wait for the announcement of the phase's simulator: it is running from then on.
    let pid = loop {
        let line = lines
            .next()
            .expect("the demo ended before announcing its simulator")
            .expect("read stderr");
        if line.starts_with(announce)
            && let Some(pid) = sim_pids(&line).first()
        {
            break *pid;
        }
    };
    assert!(alive(pid));
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(demo.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
    .expect("signal the demo");
    let status = wait_exit(&mut demo, Duration::from_secs(10)).unwrap_or_else(|| {
        let _ = demo.kill();
        panic!("the demo did not stop within 10 s of SIGTERM")
    });
    assert!(
        !status.success(),
        "an interrupted demo must not report success"
    );
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    assert!(
        rest.iter()
            .any(|l| l.contains("stopping (signal received)")),
        "{rest:?}"
    );
    assert!(!alive(pid), "simulator {pid} outlived the demo");
}

#[test]
fn demo_sigterm_during_the_lockstep_phase_stops_the_simulator() {
    let out = out_dir("demo-term-lockstep");
    // Long enough that the signal surely arrives during the first controller's run.
    sigterm_during(&["--baseline-episodes", "100000"], "paper-baseline:", &out);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn demo_sigterm_during_the_realtime_phase_stops_the_simulator() {
    let out = out_dir("demo-term-realtime");
    sigterm_during(
        &[
            "--episodes",
            "1",
            "--drift-episodes",
            "1",
            "--baseline-episodes",
            "1",
            "--realtime-s",
            "600",
        ],
        "realtime:",
        &out,
    );
    let _ = std::fs::remove_dir_all(&out);
}
