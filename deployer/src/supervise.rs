//! Starting, supervising and stopping the processes of a deployment.
//!
//! The [`Supervisor`] spawns every component as its own process (in its own process group, so
//! a Ctrl-C in the terminal reaches only the deployer, which then stops everything in order),
//! configures all of them, then starts all; any refusal stops and cleans up the rest. While
//! running it restarts crashed components according to their restart policy with
//! exponential backoff, after removing the dead process's stale iceoryx2 resources. Stopping
//! goes in reverse start order: a Shutdown command, then SIGTERM, then SIGKILL.

use std::collections::BTreeMap;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use kiste_realtime::State;
use kiste_realtime::ports::Ipc;
use kiste_realtime::runner::domain_config;
use kiste_realtime::spec::{Domain, InstanceSpec};
use kiste_realtime::status::{Command as Ctl, ComponentStatus};

use crate::control::ControlClient;
use crate::logs::LogSink;
use crate::model::{Backoff, RestartPolicy};
use crate::report::{ComponentReport, MemoryReport, Report};
use crate::request::{RequestServer, SwapRequest};
use crate::rundir::{RunComponent, RunInfo, remove_domain, run_dir};
use crate::validate::Catalog;

/// Everything needed to launch one instance.
#[derive(Debug, Clone)]
pub struct Launch {
    /// The spec handed to the process.
    pub spec: InstanceSpec,
    /// Program to run.
    pub program: PathBuf,
    /// Arguments before `--spec FILE` (`["component", TYPE]` for built-ins).
    pub args: Vec<String>,
    /// Restart policy.
    pub restart: RestartPolicy,
    /// Restart backoff.
    pub backoff: Backoff,
    /// Declared ports (recorded for `kiste status` / `kiste echo`).
    pub ports: Vec<kiste_realtime::describe::PortDescription>,
}

/// Options of a deployment run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Stop after this long (None: until Ctrl-C or `kiste stop`).
    pub duration: Option<Duration>,
    /// Tracing filter for the components unless `RUST_LOG` is set.
    pub log_filter: Option<String>,
    /// Do not copy component output to the terminal.
    pub quiet: bool,
}

/// A deployment failed to come up or to run.
#[derive(Debug)]
pub struct DeployError {
    /// The component at fault, if one is.
    pub component: Option<String>,
    /// What happened.
    pub message: String,
    /// The report of what ran until then (boxed: it is large and errors travel far).
    pub report: Option<Box<Report>>,
}

impl std::fmt::Display for DeployError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.component {
            Some(c) => write!(f, "component '{c}': {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for DeployError {}

const ALIVE_TIMEOUT: Duration = Duration::from_secs(10);
const COMMAND_TIMEOUT: Duration = Duration::from_secs(10);
const SHUTDOWN_GRACE: Duration = Duration::from_secs(3);
const TERM_GRACE: Duration = Duration::from_secs(2);

/// Per-instance supervision state.
struct Supervised {
    launch: Launch,
    child: Option<Child>,
    client: ControlClient,
    restarts: u32,
    exit_code: Option<i32>,
    restart_at: Option<Instant>,
    /// Last status seen from any incarnation, for the report.
    last_status: Option<ComponentStatus>,
    /// State when the deployment was asked to stop (the report's `state`).
    state_at_stop: Option<State>,
    failed: bool,
    /// Resident memory over time: `(seconds since the deployment came up, kB)`, one sample
    /// every [`MEMORY_SAMPLE_PERIOD`] of whichever incarnation was running.
    memory: Vec<(f64, u64)>,
    /// The threads copying the current incarnation's stdout and stderr into its log.
    log_threads: Vec<std::thread::JoinHandle<()>>,
}

/// How long a stopped component's log threads may take to write its last lines (they end
/// at the end of its pipes; a grandchild holding a pipe open must not stall the stop).
const LOG_DRAIN: Duration = Duration::from_secs(2);

impl Supervised {
    /// Waits (up to [`LOG_DRAIN`]) until everything the exited incarnation wrote is in its
    /// log file, so that no last line — a summary written while stopping — is lost.
    fn drain_logs(&mut self) {
        let end = Instant::now() + LOG_DRAIN;
        for t in self.log_threads.drain(..) {
            while !t.is_finished() && Instant::now() < end {
                std::thread::sleep(Duration::from_millis(5));
            }
            if t.is_finished() {
                let _ = t.join();
            }
        }
    }
}

/// How often the supervisor samples each component's resident memory for the report.
pub const MEMORY_SAMPLE_PERIOD: Duration = Duration::from_secs(10);

/// Samples kept per component (older ones are thinned to every other one, so an hour-long
/// soak keeps its whole curve at a coarser step).
const MEMORY_SAMPLES: usize = 512;

/// Resident set size of process `pid` in kB, from `/proc/PID/status` (`VmRSS`).
pub fn resident_kb(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

impl Supervised {
    fn name(&self) -> &str {
        &self.launch.spec.instance
    }
}

static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_stop_signal(_: libc::c_int) {
    STOP.store(true, std::sync::atomic::Ordering::SeqCst);
}

fn install_stop_handler() {
    // SAFETY: the handler only stores to an atomic (async-signal-safe).
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_stop_signal as *const () as usize;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGINT, &action, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &action, std::ptr::null_mut());
    }
}

/// `true` once Ctrl-C / SIGTERM reached the deployer.
pub fn stop_requested() -> bool {
    STOP.load(std::sync::atomic::Ordering::Relaxed)
}

/// Runs a deployment: the whole life from spawning to cleanup.
pub struct Supervisor {
    name: String,
    file: PathBuf,
    dir: PathBuf,
    domain: Domain,
    node: Option<Node<Ipc>>,
    members: Vec<Supervised>,
    logs: LogSink,
    options: RunOptions,
    started: Instant,
    info: RunInfo,
    requests: Option<RequestServer>,
    swapper: Option<Swapper>,
    next_memory_sample: Instant,
}

/// What the supervisor needs to replace a component by another type at run time.
pub struct Swapper {
    /// Describes and checks the new type.
    pub catalog: Box<dyn Catalog>,
    /// Program that runs built-in types (`kiste component TYPE --spec FILE`).
    pub builtin_program: PathBuf,
}

/// The iceoryx2 domain of deployment `name` run by this process.
///
/// The prefix names the deployment and the deployer's pid, so two runs never share a file.
/// The root is short on purpose: iceoryx2 event services are Unix sockets named
/// `<root><prefix><39 digits>.event`, and a socket path has at most 107 characters; with a
/// 32-character deployment name and a 7-digit pid this comes to 105. (The run directory, which
/// users and tests may put anywhere, would not fit.)
pub fn domain_for(name: &str, _dir: &Path) -> Domain {
    let pid = std::process::id();
    Domain {
        prefix: format!("ks_{name}_{pid}_"),
        root: PathBuf::from(format!("/tmp/ks/{pid}")),
    }
}

impl Supervisor {
    /// Brings the deployment up: spawns all, configures all, starts all. On any failure
    /// everything started so far is stopped and cleaned up, and the error names the component.
    pub fn bring_up(
        name: &str,
        file: &Path,
        launches: Vec<Launch>,
        options: RunOptions,
    ) -> Result<Supervisor, DeployError> {
        install_stop_handler();
        let dir = run_dir(name);
        if let Ok(info) = RunInfo::load(name) {
            return Err(DeployError {
                component: None,
                message: format!(
                    "a deployment named '{name}' is already running (deployer pid {}); stop it \
                     with `kiste stop {name}` or deploy under another name with --name",
                    info.pid
                ),
                report: None,
            });
        }
        let fail = |m: String| DeployError {
            component: None,
            message: m,
            report: None,
        };
        let _ = std::fs::remove_dir_all(dir.join("specs"));
        for sub in ["specs", "logs"] {
            std::fs::create_dir_all(dir.join(sub))
                .map_err(|e| fail(format!("cannot create {}: {e}", dir.join(sub).display())))?;
        }
        let domain = domain_for(name, &dir);
        let config = domain_config(&domain).map_err(fail)?;
        let node = NodeBuilder::new()
            .name(&NodeName::new("_deployer").map_err(|e| fail(format!("{e:?}")))?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| fail(format!("cannot create the deployer's iceoryx2 node: {e:?}")))?;
        let width = launches
            .iter()
            .map(|l| l.spec.instance.len())
            .max()
            .unwrap_or(8)
            .max(8);
        let logs = if options.quiet {
            LogSink::files_only()
        } else {
            LogSink::stderr(width)
        };
        let info = RunInfo {
            name: name.to_string(),
            file: file.to_path_buf(),
            pid: std::process::id(),
            domain: domain.clone(),
            components: launches
                .iter()
                .map(|l| RunComponent {
                    instance: l.spec.instance.clone(),
                    type_name: l.spec.component_type.clone(),
                    ports: l.ports.clone(),
                })
                .collect(),
        };
        let mut sup = Supervisor {
            name: name.to_string(),
            file: file.to_path_buf(),
            dir: dir.clone(),
            domain,
            node: None,
            members: Vec::new(),
            logs,
            options,
            started: Instant::now(),
            info: info.clone(),
            requests: None,
            swapper: None,
            next_memory_sample: Instant::now(),
        };
        if let Err(e) = info.save(&dir) {
            return Err(fail(format!("cannot write {}: {e}", dir.display())));
        }
        for mut launch in launches {
            launch.spec.domain = sup.domain.clone();
            launch.spec.deployment = name.to_string();
            let client = match ControlClient::open(&node, &launch.spec.instance) {
                Ok(c) => c,
                Err(e) => {
                    let instance = launch.spec.instance.clone();
                    sup.node = Some(node);
                    return Err(sup.abort(Some(instance), e));
                }
            };
            sup.members.push(Supervised {
                launch,
                child: None,
                client,
                restarts: 0,
                exit_code: None,
                restart_at: None,
                last_status: None,
                state_at_stop: None,
                failed: false,
                memory: Vec::new(),
                log_threads: Vec::new(),
            });
        }
        match RequestServer::open(&node) {
            Ok(r) => sup.requests = Some(r),
            Err(e) => sup
                .logs
                .deployer_line(&format!("run-time requests (kiste swap) unavailable: {e}")),
        }
        sup.node = Some(node);
        // Spawn all, then configure all, then start all.
        for i in 0..sup.members.len() {
            if let Err(e) = sup.spawn(i) {
                let n = sup.members[i].name().to_string();
                return Err(sup.abort(Some(n), e));
            }
        }
        for phase in [Ctl::Configure, Ctl::Start] {
            for i in 0..sup.members.len() {
                let m = &mut sup.members[i];
                if let Err(e) = m.client.command(phase, COMMAND_TIMEOUT) {
                    let n = m.name().to_string();
                    let what = if phase == Ctl::Configure {
                        "configure"
                    } else {
                        "start"
                    };
                    return Err(sup.abort(Some(n), format!("{what} failed: {e}")));
                }
            }
        }
        sup.logs.deployer_line(&format!(
            "deployment '{}' running: {} components ({}); Ctrl-C or `kiste stop {}` to stop",
            sup.name,
            sup.members.len(),
            sup.members
                .iter()
                .map(|m| m.name().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            sup.name
        ));
        Ok(sup)
    }

    fn spawn(&mut self, i: usize) -> Result<(), String> {
        let dir = self.dir.clone();
        let filter = self.options.log_filter.clone();
        let m = &mut self.members[i];
        m.launch.spec.incarnation = m.restarts;
        let instance = m.launch.spec.instance.clone();
        let spec_path = dir.join("specs").join(format!("{instance}.ron"));
        let text = ron::ser::to_string_pretty(&m.launch.spec, ron::ser::PrettyConfig::default())
            .map_err(|e| format!("cannot render spec: {e}"))?;
        std::fs::write(&spec_path, text)
            .map_err(|e| format!("cannot write {}: {e}", spec_path.display()))?;
        let mut cmd = Command::new(&m.launch.program);
        cmd.args(&m.launch.args)
            .arg("--spec")
            .arg(&spec_path)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0);
        if std::env::var_os("RUST_LOG").is_none()
            && let Some(f) = &filter
        {
            cmd.env("RUST_LOG", f);
        }
        let mut child = cmd
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", m.launch.program.display()))?;
        let log_file = dir.join("logs").join(format!("{instance}.log"));
        m.drain_logs();
        if let Some(out) = child.stdout.take() {
            m.log_threads
                .push(self.logs.follow(&instance, out, &log_file));
        }
        if let Some(err) = child.stderr.take() {
            m.log_threads
                .push(self.logs.follow(&instance, err, &log_file));
        }
        let pid = child.id();
        m.child = Some(child);
        m.client.forget();
        if !m.client.wait_alive(pid, ALIVE_TIMEOUT) {
            let exited = m
                .child
                .as_mut()
                .and_then(|c| c.try_wait().ok().flatten())
                .map(describe_exit)
                .unwrap_or_else(|| "did not report within 10 s".into());
            return Err(format!(
                "process {pid} {exited} before joining the deployment (see {})",
                log_file.display()
            ));
        }
        m.last_status = m.client.latest().copied();
        Ok(())
    }

    /// Stops everything started so far and builds the error.
    fn abort(mut self, component: Option<String>, message: String) -> DeployError {
        self.logs.deployer_line(&format!(
            "aborting: {}{message}",
            component
                .as_ref()
                .map(|c| format!("component '{c}': "))
                .unwrap_or_default()
        ));
        let report = self.shutdown();
        DeployError {
            component,
            message,
            report: Some(Box::new(report)),
        }
    }

    /// Supervises until the duration ends, Ctrl-C / SIGTERM arrives, or every component is gone
    /// for good; then stops everything and returns the report.
    pub fn run(mut self) -> Report {
        let end = self.options.duration.map(|d| Instant::now() + d);
        loop {
            if stop_requested() || end.is_some_and(|e| Instant::now() >= e) {
                break;
            }
            self.supervise_once();
            if self.all_ended() {
                self.logs
                    .deployer_line("every component has ended and none will be restarted");
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.shutdown()
    }

    /// Records every running component's resident memory.
    fn sample_memory(&mut self) {
        let t = self.started.elapsed().as_secs_f64();
        for m in &mut self.members {
            let Some(rss) = m.child.as_ref().and_then(|c| resident_kb(c.id())) else {
                continue;
            };
            if m.memory.len() >= MEMORY_SAMPLES {
                let thinned: Vec<(f64, u64)> = m.memory.iter().step_by(2).copied().collect();
                m.memory = thinned;
            }
            m.memory.push((t, rss));
        }
    }

    /// Kills one running component with SIGKILL, as a crash would (fault injection:
    /// `kiste deploy --chaos`); its restart policy then applies. Returns the pid killed, or
    /// `None` when the component is unknown or not running.
    pub fn kill_member(&mut self, name: &str) -> Option<u32> {
        let member = self.members.iter().find(|m| m.name() == name)?;
        let child = member.child.as_ref()?;
        signal(child, libc::SIGKILL);
        self.logs.deployer_line(&format!(
            "chaos: killed '{name}' (pid {}) with SIGKILL",
            child.id()
        ));
        Some(child.id())
    }

    /// Names of the components, in start order.
    pub fn member_names(&self) -> Vec<String> {
        self.members.iter().map(|m| m.name().to_string()).collect()
    }

    /// Whether every component has ended and none will be restarted.
    pub fn all_ended(&self) -> bool {
        self.members
            .iter()
            .all(|m| m.child.is_none() && m.restart_at.is_none())
    }

    /// Current statuses by instance (for progress displays).
    pub fn statuses(&self) -> BTreeMap<String, ComponentStatus> {
        self.members
            .iter()
            .filter_map(|m| m.last_status.map(|s| (m.name().to_string(), s)))
            .collect()
    }

    /// Enables `kiste swap` for this deployment.
    pub fn enable_swap(&mut self, swapper: Swapper) {
        self.swapper = Some(swapper);
    }

    /// One supervision step: serve requests, read statuses, reap exits, run due restarts.
    pub fn supervise_once(&mut self) {
        if Instant::now() >= self.next_memory_sample {
            self.next_memory_sample += MEMORY_SAMPLE_PERIOD;
            self.sample_memory();
        }
        while let Some(request) = self.requests.as_ref().and_then(|r| r.next()) {
            let result = self.swap(&request);
            match &result {
                Ok(m) => self.logs.deployer_line(m),
                Err(m) => self.logs.deployer_line(&format!("swap refused: {m}")),
            }
            if let Some(r) = &self.requests {
                r.reply(request.seq, &result);
            }
        }
        for i in 0..self.members.len() {
            let m = &mut self.members[i];
            if let Some(s) = m.client.poll() {
                m.last_status = Some(*s);
            }
            let exited = match m.child.as_mut() {
                Some(c) => c.try_wait().ok().flatten(),
                None => None,
            };
            if let Some(status) = exited {
                m.child = None;
                m.exit_code = status.code().or(status.signal().map(|s| 128 + s));
                let failure = !status.success();
                let allowed = m.launch.restart.should_restart(m.restarts, failure);
                let msg = format!(
                    "component '{}' {}{}",
                    m.launch.spec.instance,
                    describe_exit(status),
                    if allowed {
                        format!(
                            "; restarting in {:?} (restart {})",
                            m.launch.backoff.delay(m.restarts),
                            m.restarts + 1
                        )
                    } else {
                        String::new()
                    }
                );
                if allowed {
                    m.restart_at = Some(Instant::now() + m.launch.backoff.delay(m.restarts));
                } else if failure {
                    m.failed = true;
                }
                self.logs.deployer_line(&msg);
            }
            let m = &mut self.members[i];
            if m.restart_at.is_some_and(|t| Instant::now() >= t) {
                m.restart_at = None;
                m.restarts += 1;
                self.remove_dead_nodes();
                let result = self.spawn(i).and_then(|()| {
                    let m = &mut self.members[i];
                    m.client
                        .command(Ctl::Configure, COMMAND_TIMEOUT)
                        .and_then(|()| m.client.command(Ctl::Start, COMMAND_TIMEOUT))
                        .map_err(|e| e.to_string())
                });
                let m = &mut self.members[i];
                match result {
                    Ok(()) => self
                        .logs
                        .deployer_line(&format!("component '{}' restarted", m.name())),
                    Err(e) => {
                        let name = m.name().to_string();
                        if let Some(mut c) = m.child.take() {
                            let _ = c.kill();
                            let _ = c.wait();
                        }
                        let again = m.launch.restart.should_restart(m.restarts, true);
                        if again {
                            m.restart_at =
                                Some(Instant::now() + m.launch.backoff.delay(m.restarts));
                        } else {
                            m.failed = true;
                        }
                        self.logs
                            .deployer_line(&format!("restart of '{name}' failed: {e}"));
                    }
                }
            }
        }
    }

    /// Replaces a running component by another type with a compatible port set, without
    /// touching the rest; reports how long its consumers went without data.
    fn swap(&mut self, req: &SwapRequest) -> Result<String, String> {
        let name = req.component.as_str().to_string();
        let new_type = req.new_type.as_str().to_string();
        let swapper = self
            .swapper
            .as_ref()
            .ok_or("this deployer was started without run-time swapping")?;
        let i = self
            .members
            .iter()
            .position(|m| m.name() == name)
            .ok_or_else(|| format!("deployment '{}' has no component '{name}'", self.name))?;
        let executable = Some(req.executable.as_str())
            .filter(|e| !e.is_empty())
            .map(PathBuf::from);
        let description = swapper.catalog.describe(&new_type, executable.as_deref())?;
        if description.type_name != new_type {
            return Err(format!(
                "the executable implements type '{}', not '{new_type}'",
                description.type_name
            ));
        }
        let config = match Some(req.config_path.as_str()).filter(|p| !p.is_empty()) {
            Some(path) => std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?,
            None => description.default_config.clone(),
        };
        swapper
            .catalog
            .check_config(&new_type, executable.as_deref(), &config)
            .map_err(|e| {
                let file = Some(req.config_path.as_str())
                    .filter(|p| !p.is_empty())
                    .unwrap_or("default configuration");
                format!("{file}:{e}")
            })?;
        // Port compatibility: every connected input and every output of the old type must exist
        // in the new type with the same direction and payload; new required inputs must be
        // connected.
        let old = &self.members[i].launch;
        for port in old.spec.inputs.keys() {
            let before = old.ports.iter().find(|p| &p.name == port);
            let after = description.port(port);
            match (before, after) {
                (Some(b), Some(a)) if a.direction == b.direction && a.payload == b.payload => {}
                (Some(b), Some(a)) => {
                    return Err(format!(
                        "port '{port}' differs: '{}' has {:?} {}, '{new_type}' has {:?} {}",
                        old.spec.component_type,
                        b.direction,
                        b.payload.summary(),
                        a.direction,
                        a.payload.summary()
                    ));
                }
                _ => {
                    return Err(format!(
                        "'{new_type}' has no input '{port}', which is connected"
                    ));
                }
            }
        }
        for b in old
            .ports
            .iter()
            .filter(|p| p.direction == kiste_realtime::describe::Direction::Output)
        {
            match description.port(&b.name) {
                Some(a) if a.direction == b.direction && a.payload == b.payload => {}
                _ => {
                    return Err(format!(
                        "'{new_type}' has no output '{}' of type {}",
                        b.name,
                        b.payload.summary()
                    ));
                }
            }
        }
        if let Some(p) = description.ports.iter().find(|p| {
            p.direction == kiste_realtime::describe::Direction::Input
                && p.required
                && !old.spec.inputs.contains_key(&p.name)
        }) {
            return Err(format!(
                "'{new_type}' needs input '{}', which is not connected",
                p.name
            ));
        }
        let old_type = old.spec.component_type.clone();
        let mut launch = old.clone();
        launch.spec.component_type = new_type.clone();
        launch.spec.config = config;
        launch.spec.activity = description.default_activity.clone();
        for p in &description.ports {
            if p.direction == kiste_realtime::describe::Direction::Output {
                launch
                    .spec
                    .outputs
                    .entry(p.name.clone())
                    .or_insert_with(|| kiste_realtime::spec::OutputBinding {
                        service: kiste_realtime::spec::ServiceSpec::unconnected(&name, &p.name),
                    });
            }
        }
        launch.ports = description.ports.clone();
        match executable {
            Some(exe) => {
                launch.program = exe;
                launch.args = Vec::new();
            }
            None => {
                launch.program = swapper.builtin_program.clone();
                launch.args = vec!["component".into(), new_type.clone()];
            }
        }
        // Readers of this component's outputs, to report their gap.
        let prefix = format!("{name}/");
        let consumers: Vec<(usize, String)> = self
            .members
            .iter()
            .enumerate()
            .flat_map(|(j, m)| {
                m.launch
                    .spec
                    .inputs
                    .iter()
                    .filter(|(_, b)| b.service.name.starts_with(&prefix))
                    .map(move |(port, _)| (j, port.clone()))
            })
            .collect();
        let received_before: Vec<u64> = consumers
            .iter()
            .map(|(j, port)| self.port_received(*j, port))
            .collect();
        let t0 = Instant::now();
        self.stop_member(i);
        self.remove_dead_nodes();
        let m = &mut self.members[i];
        m.launch = launch;
        m.restarts = 0;
        m.exit_code = None;
        self.spawn(i)?;
        let m = &mut self.members[i];
        m.client
            .command(Ctl::Configure, COMMAND_TIMEOUT)
            .and_then(|()| m.client.command(Ctl::Start, COMMAND_TIMEOUT))
            .map_err(|e| format!("'{name}' as '{new_type}': {e}"))?;
        let switched = t0.elapsed();
        if let Some(c) = self.info.components.iter_mut().find(|c| c.instance == name) {
            c.type_name = new_type.clone();
            c.ports = description.ports.clone();
        }
        let _ = self.info.save(&self.dir);
        // Wait (up to 10 s) for every consumer to receive from the new component.
        let end = Instant::now() + Duration::from_secs(10);
        let mut gaps = Vec::new();
        for ((j, port), before) in consumers.iter().zip(received_before) {
            let mut gap = None;
            while Instant::now() < end {
                if let Some(s) = self.members[*j].client.poll().copied() {
                    self.members[*j].last_status = Some(s);
                    if let Some(p) = s.ports().iter().find(|p| p.name.as_str() == port)
                        && p.received > before
                    {
                        gap = Some(p.max_gap_ns as f64 / 1e6);
                        break;
                    }
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            let consumer = self.members[*j].name().to_string();
            gaps.push(match gap {
                Some(ms) => format!("'{consumer}.{port}' longest gap {ms:.0} ms"),
                None => format!("'{consumer}.{port}' has received nothing new yet"),
            });
        }
        Ok(format!(
            "swapped '{name}' from '{old_type}' to '{new_type}' in {:.0} ms{}{}",
            switched.as_secs_f64() * 1000.0,
            if gaps.is_empty() { "" } else { "; consumers: " },
            gaps.join(", ")
        ))
    }

    fn port_received(&mut self, j: usize, port: &str) -> u64 {
        let m = &mut self.members[j];
        if let Some(s) = m.client.poll() {
            m.last_status = Some(*s);
        }
        m.last_status
            .and_then(|s| {
                s.ports()
                    .iter()
                    .find(|p| p.name.as_str() == port)
                    .map(|p| p.received)
            })
            .unwrap_or(0)
    }

    /// Removes the iceoryx2 resources of nodes whose process died (a `kill -9` leaves them).
    fn remove_dead_nodes(&self) -> usize {
        let Some(node) = &self.node else { return 0 };
        let mut removed = 0;
        let _ = Node::<Ipc>::list(node.config(), |state| {
            if let NodeState::Dead(view) = state
                && view.try_remove_stale_resources().is_ok()
            {
                removed += 1;
            }
            CallbackProgression::Continue
        });
        removed
    }

    /// Stops one member: a Shutdown command, then SIGTERM, then SIGKILL.
    fn stop_member(&mut self, i: usize) {
        let m = &mut self.members[i];
        m.restart_at = None;
        let Some(mut child) = m.child.take() else {
            return;
        };
        if let Some(s) = m.client.poll() {
            m.last_status = Some(*s);
        }
        m.state_at_stop = m.last_status.map(|s| s.state());
        m.client.send(Ctl::Shutdown);
        let status = wait_child(&mut child, SHUTDOWN_GRACE)
            .or_else(|| {
                signal(&child, libc::SIGTERM);
                wait_child(&mut child, TERM_GRACE)
            })
            .or_else(|| {
                let _ = child.kill();
                child.wait().ok()
            });
        if let Some(s) = m.client.poll() {
            m.last_status = Some(*s);
        }
        if let Some(s) = status {
            m.exit_code = s.code().or(s.signal().map(|sig| 128 + sig));
        }
        m.drain_logs();
    }

    /// Stops all components in reverse start order and removes the domain; returns the report.
    fn shutdown(&mut self) -> Report {
        for i in (0..self.members.len()).rev() {
            self.stop_member(i);
        }
        self.remove_dead_nodes();
        let report = self.report();
        // Close every port of the deployer before its domain is removed.
        self.members.clear();
        self.requests = None;
        drop(self.node.take());
        let left = remove_domain(&self.domain);
        let _ = std::fs::remove_dir_all(self.dir.join("specs"));
        let _ = std::fs::remove_file(RunInfo::path(&self.dir));
        let mut report = report;
        report.shm_left = left.iter().map(|p| p.display().to_string()).collect();
        self.logs.deployer_line(&format!(
            "deployment '{}' stopped after {:.1} s{}",
            self.name,
            self.started.elapsed().as_secs_f64(),
            if left.is_empty() {
                String::new()
            } else {
                format!("; left behind: {}", report.shm_left.join(", "))
            }
        ));
        report
    }

    fn report(&self) -> Report {
        let mut components = BTreeMap::new();
        for m in &self.members {
            let state = if m.failed {
                "failed".to_string()
            } else {
                m.state_at_stop
                    .or(m.last_status.map(|s| s.state()))
                    .map(|s| s.as_str().to_string())
                    .unwrap_or_else(|| "never started".into())
            };
            let mut entry = ComponentReport::new(
                &m.launch.spec.component_type,
                state,
                m.restarts,
                m.exit_code,
                m.last_status.as_ref(),
            );
            entry.memory = MemoryReport::from_samples(&m.memory);
            components.insert(m.name().to_string(), entry);
        }
        Report {
            deployment: self.name.clone(),
            file: self.file.display().to_string(),
            duration_s: self.started.elapsed().as_secs_f64(),
            components,
            shm_left: Vec::new(),
        }
    }

    /// `true` if a component ended for good with a failure.
    pub fn any_failed(&self) -> bool {
        self.members.iter().any(|m| m.failed)
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        if self.members.iter().any(|m| m.child.is_some()) {
            self.shutdown();
        }
    }
}

fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: sending a signal to our own child process.
    unsafe {
        libc::kill(child.id() as libc::pid_t, sig);
    }
}

fn wait_child(child: &mut Child, timeout: Duration) -> Option<std::process::ExitStatus> {
    let end = Instant::now() + timeout;
    loop {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        if Instant::now() >= end {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// "exited with code 1" / "was killed by signal 9 (SIGKILL)".
pub fn describe_exit(status: std::process::ExitStatus) -> String {
    if let Some(code) = status.code() {
        format!("exited with code {code}")
    } else if let Some(sig) = status.signal() {
        let name = match sig {
            libc::SIGKILL => " (SIGKILL)",
            libc::SIGTERM => " (SIGTERM)",
            libc::SIGSEGV => " (SIGSEGV)",
            libc::SIGABRT => " (SIGABRT)",
            libc::SIGINT => " (SIGINT)",
            _ => "",
        };
        format!("was killed by signal {sig}{name}")
    } else {
        "ended".into()
    }
}

/// Final state of the report's components, for the exit code of `kiste deploy`.
pub fn report_has_failure(report: &Report) -> bool {
    report
        .components
        .values()
        .any(|c| c.state == "failed" || c.state == State::Fatal.as_str())
}
