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

/// A loopback port nothing listens on (bound by the kernel, then released).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// `ecoscan run --quiet` of the `rule` controller against `addr` for `duration_s` plant
/// seconds at speed 1000, writing its report to `report`.
pub fn run_rule(addr: &str, duration_s: &str, report: &Path) -> Output {
    run_rule_on(&io_map_path(), addr, duration_s, report)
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
