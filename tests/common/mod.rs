//! Shared parts of the end-to-end tests: the simulator as a real child process.
#![allow(dead_code)] // each test binary uses a different subset

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Output, Stdio};

/// `ecoscan sim` running as a child process on a kernel-chosen loopback port.
/// Killed on drop, so no test leaves a simulator behind.
pub struct SimProcess {
    child: Child,
    /// Where it listens.
    pub addr: SocketAddr,
    _stdout: BufReader<ChildStdout>,
}

impl SimProcess {
    /// Start `ecoscan sim --bind <bind> <extra...>` and wait for its `listening ADDR` line
    /// (printed after the listener is bound, so the server is ready when this returns).
    pub fn spawn_at(bind: &str, extra: &[&str]) -> SimProcess {
        let mut child = Command::new(env!("CARGO_BIN_EXE_ecoscan"))
            .arg("sim")
            .args(["--bind", bind])
            .args(extra)
            // The pipe stays open while `child` lives; if this test process dies, the
            // simulator sees end of file and stops (no orphans, even after SIGKILL).
            .arg("--exit-on-stdin-eof")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start ecoscan sim");
        let stdout = child.stdout.take().expect("piped stdout");
        let mut reader = BufReader::new(stdout);
        let mut line = String::new();
        reader
            .read_line(&mut line)
            .expect("read the simulator's first line");
        let addr = line
            .trim()
            .strip_prefix("listening ")
            .and_then(|a| a.parse().ok())
            .unwrap_or_else(|| panic!("unexpected first line from ecoscan sim: {line:?}"));
        SimProcess {
            child,
            addr,
            _stdout: reader,
        }
    }

    /// Start a lockstep simulator on a free port.
    pub fn lockstep(extra: &[&str]) -> SimProcess {
        let mut args = vec!["--clock", "lockstep"];
        args.extend_from_slice(extra);
        SimProcess::spawn_at("127.0.0.1:0", &args)
    }

    /// Kill the process and reap it.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Close the simulator's standard input (as the death of this process would).
    pub fn close_stdin(&mut self) {
        drop(self.child.stdin.take());
    }

    /// Wait up to `limit` for the process to exit; its status, or None if it is still running.
    pub fn wait_exit(&mut self, limit: std::time::Duration) -> Option<std::process::ExitStatus> {
        let deadline = std::time::Instant::now() + limit;
        loop {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status);
            }
            if std::time::Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    /// The child's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }
}

impl Drop for SimProcess {
    fn drop(&mut self) {
        self.kill();
    }
}

/// The repository's io_map.toml.
pub fn io_map_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("io_map.toml")
}

/// The request timeout line of the shipped maps (`io_map.toml` and the maps in `tests/data`
/// derived from it): 5 ms, right for a 10 ms scan on a real plant.
pub const SHIPPED_TIMEOUT: &str = "timeout_ms = 5\n";
/// The request timeout of the relaxed maps (see [`relaxed_copy`]).
pub const RELAXED_TIMEOUT: &str = "timeout_ms = 500\n";

/// `text`, a map's TOML, with every device's request timeout [`SHIPPED_TIMEOUT`] replaced by
/// [`RELAXED_TIMEOUT`] and nothing else changed.
///
/// The end-to-end tests run `ecoscan sim` and `ecoscan run` as processes that keep each
/// other busy (lockstep at high pacing), often several tests at once on a small machine: a
/// scheduling delay longer than the shipped 5 ms then fails a request, which the run reports
/// honestly (link lost, failed requests, unconfirmed steps) and which breaks every count a
/// test not about timeouts asserts. Such tests run on a relaxed copy; tests about timeouts,
/// watchdogs and communication loss keep the shipped map.
///
/// Panics if `text` has no [`SHIPPED_TIMEOUT`] line, so the copy cannot silently stop
/// differing from the shipped map.
pub fn relaxed(text: &str) -> String {
    assert!(
        text.contains(SHIPPED_TIMEOUT),
        "the map has no {SHIPPED_TIMEOUT:?} line to relax"
    );
    text.replace(SHIPPED_TIMEOUT, RELAXED_TIMEOUT)
}

/// A [`relaxed`] copy of the map at `map` (relative to the repository root unless
/// absolute), written into this test process's own temp directory under the same file name;
/// its path. Panics if the map cannot be read or the copy written.
pub fn relaxed_copy(map: &Path) -> PathBuf {
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join(map);
    let text = std::fs::read_to_string(&source)
        .unwrap_or_else(|e| panic!("read {}: {e}", source.display()));
    let dir = std::env::temp_dir().join(format!("ecoscan-relaxed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir for the relaxed maps");
    let name = source.file_name().expect("a map file name");
    let copy = dir.join(name);
    // Written to a unique name and renamed into place: tests of one process that copy the
    // same map at once never read a half-written file.
    let part = dir.join(format!(
        "{}.{:?}.part",
        name.to_string_lossy(),
        std::thread::current().id()
    ));
    std::fs::write(&part, relaxed(&text)).expect("write the relaxed map");
    std::fs::rename(&part, &copy).expect("rename the relaxed map into place");
    copy
}

/// The repository's `io_map.toml` with a relaxed request timeout ([`relaxed`]): the map
/// of every end-to-end test that is not about timeouts. Written once per test process.
pub fn relaxed_map_path() -> PathBuf {
    static PATH: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PATH.get_or_init(|| relaxed_copy(&io_map_path())).clone()
}

/// A loopback port nothing listens on (bound by the kernel, then released).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// `ecoscan run --quiet` of the `rule` controller on the relaxed map
/// ([`relaxed_map_path`]) against `addr` for `duration_s` plant seconds at speed 1000,
/// writing its report to `report`.
pub fn run_rule(addr: &str, duration_s: &str, report: &Path) -> Output {
    run_rule_on(&relaxed_map_path(), addr, duration_s, report)
}

/// [`run_rule`] with another map.
pub fn run_rule_on(map: &Path, addr: &str, duration_s: &str, report: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .args(["run", "--quiet", "--map"])
        .arg(map)
        .args(["--device", addr, "--controller", "rule"])
        .args(["--duration", duration_s, "--speed", "1000", "--report"])
        .arg(report)
        .output()
        .expect("ecoscan run")
}

/// `ecoscan train --episodes 20 --seeds 2 --quiet --out <out> <extra...>` from the repository
/// root; its exit status.
pub fn train(out: &Path, extra: &[&str]) -> std::process::ExitStatus {
    Command::new(env!("CARGO_BIN_EXE_ecoscan"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "train",
            "--episodes",
            "20",
            "--seeds",
            "2",
            "--quiet",
            "--out",
        ])
        .arg(out)
        .args(extra)
        .status()
        .expect("run ecoscan train")
}

/// SplitMix64: a few lines, deterministic, good enough to pick test actions.
pub struct SplitMix(pub u64);

impl SplitMix {
    /// The next 64 random bits.
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Counter resolution of `energy_total` (kJ): one count, 0.1 J.
pub const COUNT_KJ: f64 = 1e-4;
/// Float rounding of sums of ~10⁴ terms (relative; far above it).
pub const REL: f64 = 1e-9;

/// Assert that no episode of `rows` and not its last `window` episodes measure below the
/// limit of the litres they delivered — metered energy plus the ledger's stock correction,
/// as `ecoscan train` reports it — by more than the `energy_total` counter's resolution per
/// episode end and float rounding (the bound is otherwise exact: `ecoscan::eval::ledger`).
/// Returns the window's and the worst episode's corrected energy over the limit.
pub fn assert_not_below_limit(
    what: &str,
    rows: &ecoscan::train::sim::RunRows,
    window: usize,
) -> (f64, f64) {
    let corrected =
        |r: &ecoscan::train::sim::EpisodeRow| r.record.energy_total_kj + r.account.correction_kj;
    let mut worst = f64::INFINITY;
    for (i, r) in rows.episodes.iter().enumerate() {
        let limit = r.account.limit_kj;
        assert!(
            corrected(r) >= limit * (1.0 - REL) - COUNT_KJ,
            "{what}: episode {} measures {} kJ against its limit {limit} kJ",
            i + 1,
            corrected(r)
        );
        if limit > 0.0 {
            worst = worst.min(corrected(r) / limit);
        }
    }
    let tail = &rows.episodes[rows.episodes.len().saturating_sub(window)..];
    let energy: f64 = tail.iter().map(corrected).sum();
    let limit: f64 = tail.iter().map(|r| r.account.limit_kj).sum();
    assert!(limit > 0.0, "{what}: litres were delivered");
    let ratio = energy / limit;
    assert!(
        ratio >= 1.0 - REL - 2.0 * COUNT_KJ / limit,
        "{what}: {ratio} x the limit over the last {window} episodes"
    );
    (ratio, worst)
}

/// `ecoscan train`'s options for the nominal plant with the default configuration, on 2
/// threads, no retain, no progress: what the library-level training tests share.
pub fn train_options(episodes: u32, seeds: u32) -> ecoscan::train::TrainOptions {
    ecoscan::train::TrainOptions {
        episodes,
        seeds,
        config: ecoscan::train::TrainConfig::default(),
        scenario: ecoscan::train::TrainScenario::nominal(),
        threads: 2,
        retain_dir: None,
        retain_every: 50,
        resume: false,
        progress: false,
        kill_after: None,
    }
}
