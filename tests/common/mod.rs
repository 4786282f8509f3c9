//! Shared helpers of the integration tests: every test gets its own run directory (and so its
//! own deployments and iceoryx2 domains), and every process it starts is stopped.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The `kiste` binary under test.
pub fn kiste_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_kiste"))
}

/// The external example component. `cargo nextest run --workspace` builds it; when only the
/// root package was built it may be missing or stale (built against older payload types), so
/// it is (re)built here — a no-op when it is up to date.
pub fn external_ticker() -> PathBuf {
    static BUILD: std::sync::Once = std::sync::Once::new();
    let path = kiste_bin().with_file_name("kiste-example-ticker");
    BUILD.call_once(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .args(["build", "-p", "kiste-example-external"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .status()
            .expect("cargo build of the external example");
        assert!(status.success(), "building kiste-example-external failed");
    });
    assert!(path.exists(), "{} missing", path.display());
    path
}

/// A private run directory for one test; removed (with anything left in it) on drop.
pub struct Sandbox {
    pub dir: PathBuf,
    children: Vec<Child>,
}

impl Sandbox {
    pub fn new(test: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("kiste-test-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Sandbox {
            dir,
            children: Vec::new(),
        }
    }

    /// A `kiste` command running in this sandbox.
    pub fn kiste(&self) -> Command {
        let mut c = Command::new(kiste_bin());
        c.env("KISTE_RUN_DIR", self.dir.join("run"))
            .env("RUST_LOG", "warn")
            .current_dir(env!("CARGO_MANIFEST_DIR"));
        c
    }

    /// Runs `kiste ARGS` to completion.
    pub fn run(&self, args: &[&str]) -> Output {
        self.kiste().args(args).output().expect("run kiste")
    }

    /// Starts `kiste deploy FILE ARGS` in the background; it is stopped when the sandbox drops.
    pub fn deploy_bg(&mut self, file: &Path, args: &[&str]) -> usize {
        self.deploy_bg_logging(file, args, "warn")
    }

    /// [`deploy_bg`](Self::deploy_bg) with the components logging at `rust_log`.
    pub fn deploy_bg_logging(&mut self, file: &Path, args: &[&str], rust_log: &str) -> usize {
        let child = self
            .kiste()
            .env("RUST_LOG", rust_log)
            .arg("deploy")
            .arg(file)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn kiste deploy");
        self.children.push(child);
        self.children.len() - 1
    }

    /// Starts `kiste deploy FILE --duration DURATION --report REPORT --quiet` in the
    /// background: a run that ends by itself and leaves its report.
    pub fn deploy_for(&mut self, file: &Path, duration: &str, report: &Path) -> usize {
        let report = report.to_str().expect("a UTF-8 report path");
        self.deploy_bg(
            file,
            &["--duration", duration, "--report", report, "--quiet"],
        )
    }

    /// Waits for background deployment `i` to end; returns its output.
    pub fn wait(&mut self, i: usize, timeout: Duration) -> Output {
        let end = Instant::now() + timeout;
        loop {
            if let Ok(Some(_)) = self.children[i].try_wait() {
                break;
            }
            assert!(
                Instant::now() < end,
                "deployment did not end in {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let child = self.children.remove(i);
        child.wait_with_output().unwrap()
    }

    /// Writes a deployment file into the sandbox.
    pub fn file(&self, name: &str, text: &str) -> PathBuf {
        let p = self.dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    /// `kiste status NAME --json`, parsed.
    pub fn status(&self, name: &str) -> Option<serde_json::Value> {
        let out = self.run(&["status", name, "--json"]);
        if !out.status.success() {
            return None;
        }
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
        v.get(name).cloned()
    }

    /// Polls the status until `pred` holds (or panics after `timeout`).
    pub fn wait_status(
        &self,
        name: &str,
        timeout: Duration,
        what: &str,
        pred: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let end = Instant::now() + timeout;
        let mut last = None;
        while Instant::now() < end {
            if let Some(s) = self.status(name) {
                if pred(&s) {
                    return s;
                }
                last = Some(s);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        panic!("timed out waiting for {what}; last status: {last:#?}");
    }

    /// The run directory of deployment `name`.
    pub fn run_dir(&self, name: &str) -> PathBuf {
        self.dir.join("run").join(name)
    }
}

impl Drop for Sandbox {
    fn drop(&mut self) {
        for c in &mut self.children {
            // SAFETY: signalling our own child.
            unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
            let end = Instant::now() + Duration::from_secs(10);
            while Instant::now() < end {
                if let Ok(Some(_)) = c.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The report a finished `kiste deploy … --report REPORT` wrote; panics with its stderr if
/// the deployment failed.
pub fn finished_report(out: &Output, report: &Path) -> serde_json::Value {
    assert!(
        out.status.success(),
        "deploy failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text =
        std::fs::read_to_string(report).unwrap_or_else(|e| panic!("{}: {e}", report.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", report.display()))
}

/// Files in /dev/shm that start with `prefix`.
pub fn shm_files(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

/// Processes whose command line mentions `needle` (to prove nothing was left running).
pub fn processes_mentioning(needle: &str) -> Vec<u32> {
    let mut out = Vec::new();
    if let Ok(d) = std::fs::read_dir("/proc") {
        for e in d.flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
                continue;
            };
            if pid == std::process::id() {
                continue;
            }
            if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
                let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
                if cmd.contains(needle) {
                    out.push(pid);
                }
            }
        }
    }
    out
}

/// `components.NAME.ports.PORT.FIELD` of a status or report value.
pub fn port_count(v: &serde_json::Value, component: &str, port: &str, field: &str) -> u64 {
    v["components"][component]["ports"][port][field]
        .as_u64()
        .unwrap_or(0)
}
