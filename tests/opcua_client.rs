//! `ecoscan run --opcua` against a third-party OPC UA client: Python's `asyncua` (2.1.0)
//! runs `tests/opcua/check_server.py` against a real run of the `rule` controller on a real
//! `ecoscan sim` process (lockstep, 10 ms scans at real-time pace), on a copy of the
//! repository's map that gives every signal a description and the level signals a range (and
//! the end-to-end tests' relaxed request timeout, `tests/common`).
//! The script browses, reads, subscribes, is refused a write; this test kills the
//! simulator and starts another on the same port when the script asks, and the script sees
//! the statuses turn bad and good again. Then a second run on the same `--opcua` port must
//! fail at once, naming the address, before it starts scanning.
//!
//! The Python comes from `ECOSCAN_PYTHON` (`.ci/run` makes a virtual environment and sets
//! it), or else from a virtual environment the test makes under cargo's target directory
//! with the client pinned in `tests/opcua/requirements.txt`. When neither works the test
//! fails and says why: it is never skipped.

mod common;

use std::io::{BufRead, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant};

use common::{SimProcess, relaxed_map_path};
use runtime::io_map::{DataType, IoMap};

/// The longest the run may take to start serving (a debug build on a loaded machine).
const START: Duration = Duration::from_secs(60);
/// The longest the script may run (its own waits are bounded below this).
const SCRIPT: Duration = Duration::from_secs(240);
/// The longest a run on a port in use may take to fail.
const IN_USE: Duration = Duration::from_secs(30);

/// The range the test map gives the percent levels (engineering units).
const LEVEL_RANGE: (f64, f64) = (0.0, 150.0);

/// A child process killed (and reaped) when dropped: a failed assertion leaves no run or
/// script behind.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The lines of a child's pipe, read on a thread of their own.
fn lines(pipe: impl std::io::Read + Send + 'static) -> Receiver<String> {
    let (send, receive) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(pipe).lines() {
            let Ok(line) = line else { break };
            if send.send(line).is_err() {
                break;
            }
        }
    });
    receive
}

/// Wait (bounded) for a line that satisfies `wanted`; every line seen goes to `log`.
fn wait_line(
    from: &Receiver<String>,
    log: &mut Vec<String>,
    limit: Duration,
    wanted: impl Fn(&str) -> bool,
) -> Option<String> {
    let deadline = Instant::now() + limit;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match from.recv_timeout(left) {
            Ok(line) => {
                log.push(line.clone());
                if wanted(&line) {
                    return Some(line);
                }
            }
            Err(_) => return None,
        }
    }
}

/// The repository's map (relaxed timeout) with a description for every signal and [`LEVEL_RANGE`] for every
/// signal in percent.
fn test_map(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(relaxed_map_path()).expect("repository map");
    let mut out = String::new();
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        out.push_str(line);
        out.push('\n');
        if line.trim() == "[[signal]]"
            && let Some(name_line) = lines.next()
        {
            out.push_str(name_line);
            out.push('\n');
            let name = name_line.split('"').nth(1).expect("a signal's name line");
            out.push_str(&format!(
                "description = \"{name}, as the test map names it\"\n"
            ));
        }
        if line.trim() == "unit = \"%\"" {
            out.push_str(&format!(
                "min = {:?}\nmax = {:?}\n",
                LEVEL_RANGE.0, LEVEL_RANGE.1
            ));
        }
    }
    let path = dir.join("io_map.toml");
    std::fs::write(&path, out).expect("write the test map");
    path
}

/// What the script must find for each signal of `map`.
fn expected(map: &IoMap) -> serde_json::Value {
    let signals: Vec<serde_json::Value> = map
        .signals()
        .iter()
        .map(|s| {
            let bit = s.data_type == DataType::Bool;
            let device = &map.devices()[s.device.index()].name;
            serde_json::json!({
                "name": s.name,
                "device": device,
                "table": s.table.name(),
                "description": s.description,
                // A bit has no unit or range in the address space.
                "unit": if bit { "" } else { s.unit.as_str() },
                "range": match (s.min, s.max) {
                    (Some(lo), Some(hi)) if !bit => serde_json::json!([lo, hi]),
                    _ => serde_json::Value::Null,
                },
                "access": s.access.name(),
            })
        })
        .collect();
    serde_json::Value::Array(signals)
}

/// The Python with the pinned client (`tests/opcua/requirements.txt`): `ECOSCAN_PYTHON` if
/// set, else a virtual environment this test makes once under cargo's target directory
/// (`python3 -m venv`, `pip install -r`; needs `python3` and the package index). Any step
/// that fails fails the test, saying which and how to set `ECOSCAN_PYTHON` instead.
fn python() -> String {
    if let Ok(python) = std::env::var("ECOSCAN_PYTHON") {
        return python;
    }
    let requirements = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/opcua/requirements.txt");
    let pin = std::fs::read_to_string(&requirements).expect("tests/opcua/requirements.txt");
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("venv-ua");
    let python = venv.join("bin/python");
    // The environment holds the pin when pip's own record of the package says so.
    let holds_pin = || {
        Command::new(&python)
            .args(["-m", "pip", "freeze", "--disable-pip-version-check"])
            .output()
            .is_ok_and(|o| {
                o.status.success()
                    && pin.lines().all(|p| {
                        String::from_utf8_lossy(&o.stdout)
                            .lines()
                            .any(|l| l == p.trim())
                    })
            })
    };
    if !holds_pin() {
        let step = |what: &str, cmd: &mut Command| {
            let out = cmd
                .output()
                .unwrap_or_else(|e| panic!("{what}: {e}{}", setup_hint()));
            assert!(
                out.status.success(),
                "{what} failed: {}{}",
                String::from_utf8_lossy(&out.stderr),
                setup_hint()
            );
        };
        step(
            "python3 -m venv",
            Command::new("python3").arg("-m").arg("venv").arg(&venv),
        );
        step(
            "pip install -r tests/opcua/requirements.txt",
            Command::new(&python)
                .args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                    "-r",
                ])
                .arg(&requirements),
        );
        assert!(
            holds_pin(),
            "{} does not hold {pin}{}",
            venv.display(),
            setup_hint()
        );
    }
    python.to_string_lossy().into_owned()
}

fn setup_hint() -> &'static str {
    "\n(this test needs a Python with the client pinned in tests/opcua/requirements.txt: make one \
     with `python3 -m venv DIR && DIR/bin/pip install -r tests/opcua/requirements.txt` and run \
     with ECOSCAN_PYTHON=DIR/bin/python)"
}

/// `ecoscan run` of the rule controller against `sim`, serving OPC UA on `opcua`.
fn run(map: &Path, sim: &SimProcess, opcua: &str) -> Child {
    Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["run", "--quiet", "--map"])
        .arg(map)
        .args(["--device", &sim.addr.to_string(), "--clock", "lockstep"])
        .args(["--controller", "rule", "--duration", "600"])
        .args(["--opcua", opcua])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start ecoscan run")
}

fn reply(stdin: &mut ChildStdin, word: &str) {
    writeln!(stdin, "{word}").expect("answer the script");
    stdin.flush().expect("answer the script");
}

#[test]
fn an_asyncua_client_browses_reads_subscribes_and_sees_comm_loss() {
    let python = python();
    let dir = std::env::temp_dir().join(format!("ecoscan-opcua-client-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let map_path = test_map(&dir);
    let map = IoMap::load(&map_path, &[]).expect("the test map loads");
    let signals = dir.join("signals.json");
    std::fs::write(&signals, expected(&map).to_string()).expect("write the signals");

    let mut sim = SimProcess::spawn_at("127.0.0.1:0", &["--clock", "lockstep"]);
    let bind = sim.addr.to_string();
    let mut ecoscan = Killed(run(&map_path, &sim, "127.0.0.1:0"));
    let stderr = lines(ecoscan.0.stderr.take().expect("piped stderr"));
    let mut run_log = Vec::new();
    let url = wait_line(&stderr, &mut run_log, START, |l| l.contains("opc.tcp://"))
        .and_then(|l| {
            l.split_whitespace()
                .find(|w| w.starts_with("opc.tcp://"))
                .map(str::to_owned)
        })
        .unwrap_or_else(|| panic!("no endpoint URL from ecoscan run:\n{}", run_log.join("\n")));
    let port = url
        .trim_start_matches("opc.tcp://127.0.0.1:")
        .trim_end_matches('/')
        .to_owned();

    let mut script = Killed(
        Command::new(&python)
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/opcua/check_server.py"))
            .args(["--url", &url, "--scan-ms", "10", "--signals"])
            .arg(&signals)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {python}: {e}")),
    );
    let mut to_script = script.0.stdin.take().expect("piped stdin");
    let from_script = lines(script.0.stdout.take().expect("piped stdout"));
    let mut script_log = Vec::new();
    let deadline = Instant::now() + SCRIPT;
    let result = loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let Some(line) = wait_line(&from_script, &mut script_log, left, |_| true) else {
            break None;
        };
        match line.as_str() {
            "KILL" => {
                sim.kill();
                reply(&mut to_script, "killed");
            }
            "RESTART" => {
                sim = SimProcess::spawn_at(&bind, &["--clock", "lockstep"]);
                reply(&mut to_script, "restarted");
            }
            l if l.starts_with("opcua check:") => break Some(line),
            _ => {}
        }
    };
    let status = script
        .0
        .wait()
        .expect("the script ends after its result line");
    let script_text = script_log.join("\n");
    eprintln!("{script_text}");
    let result = result.unwrap_or_else(|| panic!("no result from the script:\n{script_text}"));
    assert!(
        status.success() && result.ends_with(" 0 failed"),
        "{result}\n{script_text}\n-- ecoscan run:\n{}",
        run_log.join("\n")
    );

    // A second run on the same port fails before it scans.
    let started = Instant::now();
    let second = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["run", "--quiet", "--map"])
        .arg(&map_path)
        .args(["--device", &sim.addr.to_string(), "--clock", "lockstep"])
        .args(["--duration", "5", "--opcua", &format!("127.0.0.1:{port}")])
        .output()
        .expect("ecoscan run");
    let text = String::from_utf8_lossy(&second.stderr);
    assert!(
        !second.status.success(),
        "a second server on the port: {text}"
    );
    assert!(
        started.elapsed() < IN_USE,
        "took {:?} to fail",
        started.elapsed()
    );
    assert!(
        text.contains(&format!("--opcua 127.0.0.1:{port}")) && text.contains("in use"),
        "{text}"
    );
    assert!(
        !text.contains("ecoscan run:"),
        "it started scanning before it failed: {text}"
    );

    // The first run ends normally on SIGTERM, its server shut down.
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(ecoscan.0.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
    .expect("SIGTERM");
    let end = Instant::now() + START;
    let exit = loop {
        if let Some(exit) = ecoscan.0.try_wait().expect("wait for ecoscan run") {
            break Some(exit);
        }
        if Instant::now() > end {
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    while let Ok(line) = stderr.recv_timeout(Duration::from_secs(5)) {
        run_log.push(line);
    }
    let run_text = run_log.join("\n");
    assert!(
        exit.is_some(),
        "ecoscan run did not end on SIGTERM:\n{run_text}"
    );
    assert!(!run_text.contains("panicked"), "{run_text}");
    // The stack's complaints about the certificate an unencrypted endpoint does not need
    // stay out of the run's stderr.
    assert!(
        !run_text.contains("certificate") && !run_text.contains("private key"),
        "{run_text}"
    );
    assert!(
        !run_text.contains("warning: OPC UA server"),
        "the server did not shut down cleanly:\n{run_text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
