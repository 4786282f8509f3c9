//! Runs one component instance as a process: the deployer↔component protocol, the lifecycle
//! state machine and the activities (periodic, triggered, free-running).
//!
//! A built-in component is run by `kiste component <type> --spec FILE`; an external executable
//! built on this crate calls [`main_for`] from its `main` and accepts the same arguments:
//!
//! ```text
//! <exe> --describe              print the ComponentDescription as RON
//! <exe> --check-config FILE     check a configuration (RON) and exit 0, or print the error
//! <exe> --spec FILE             run the instance described by an InstanceSpec
//! ```

use std::path::Path;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::component::{Component, ComponentError, Context, Severity, State};
use crate::describe::{ComponentDescription, Direction};
use crate::ports::{Ipc, PortCounters, Ports, listener_for};
use crate::spec::{Activity, InstanceSpec, ServiceSpec};
use crate::stats::{LoopStats, NOT_MEASURED};
use crate::status::{
    Command, ComponentStatus, ControlCommand, FixedStr, MAX_STATUS_PORTS, RtMode, control_service,
    status_service,
};
use crate::time::{monotonic_ns, sleep_until_ns};

/// Exit code of a process whose component went to [`State::Fatal`].
pub const EXIT_FATAL: i32 = 3;
/// Exit code of a process that could not set up its runtime (bad spec, iceoryx2 failure).
pub const EXIT_SETUP: i32 = 2;

/// How often status is published at least.
const STATUS_INTERVAL_NS: u64 = 100_000_000;

/// The self-description of component type `C` (ports from a describe-mode `new` with the
/// default configuration).
pub fn describe<C: Component>() -> ComponentDescription {
    let mut ports = Ports::describe();
    let built = C::new(&mut ports, C::Config::default());
    let summary = match &built {
        Ok(_) => C::SUMMARY.to_string(),
        Err(e) => format!("{} (describe failed: {e})", C::SUMMARY),
    };
    ComponentDescription {
        type_name: C::TYPE.to_string(),
        summary,
        ports: ports.declared().to_vec(),
        default_activity: C::default_activity(),
        default_config: ron::ser::to_string_pretty(
            &C::Config::default(),
            ron::ser::PrettyConfig::default(),
        )
        .unwrap_or_default(),
    }
}

/// Why a configuration was rejected: a parse error with its position in the configuration
/// text, or a semantic error naming the field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigCheckError {
    /// RON syntax or shape error (unknown field, wrong type, ...), positions 1-based.
    Parse {
        /// Line in the configuration text.
        line: usize,
        /// Column in the configuration text.
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// A value that parses but is not allowed.
    Invalid {
        /// Dotted field path.
        field: String,
        /// Why.
        message: String,
    },
}

impl std::fmt::Display for ConfigCheckError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConfigCheckError::Parse {
                line,
                column,
                message,
            } => write!(f, "{line}:{column}: {message}"),
            ConfigCheckError::Invalid { field, message } => {
                write!(f, "field '{field}': {message}")
            }
        }
    }
}

impl std::error::Error for ConfigCheckError {}

/// Parses and checks a configuration of `C` from RON text.
pub fn parse_config<C: Component>(text: &str) -> Result<C::Config, ConfigCheckError> {
    let config: C::Config =
        ron::Options::default()
            .from_str(text)
            .map_err(|e| ConfigCheckError::Parse {
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })?;
    C::check_config(&config).map_err(|e| ConfigCheckError::Invalid {
        field: e.field,
        message: e.message,
    })?;
    Ok(config)
}

/// A component type erased to function pointers, for the registry of a multi-call binary.
#[derive(Clone, Copy)]
pub struct ComponentType {
    /// Type name used in deployments.
    pub name: &'static str,
    /// One sentence on what it does.
    pub summary: &'static str,
    /// See [`describe`].
    pub describe: fn() -> ComponentDescription,
    /// Parses and checks a configuration.
    pub check_config: fn(&str) -> Result<(), ConfigCheckError>,
    /// Runs an instance in this process; returns the exit code.
    pub run: fn(InstanceSpec) -> i32,
}

impl ComponentType {
    /// The erased form of `C`.
    pub fn of<C: Component>() -> Self {
        ComponentType {
            name: C::TYPE,
            summary: C::SUMMARY,
            describe: describe::<C>,
            check_config: |text| parse_config::<C>(text).map(|_| ()),
            run: run_instance::<C>,
        }
    }
}

/// Entry point for an external component executable: handles `--describe`,
/// `--check-config FILE` and `--spec FILE`, then exits.
pub fn main_for<C: Component>() -> ! {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let code = run_args(ComponentType::of::<C>(), &args);
    std::process::exit(code)
}

/// Handles the component command line for `ty` (shared by [`main_for`] and `kiste component`).
pub fn run_args(ty: ComponentType, args: &[String]) -> i32 {
    match args.first().map(String::as_str) {
        Some("--describe") => {
            println!("{}", (ty.describe)().to_ron());
            0
        }
        Some("--check-config") => {
            let Some(path) = args.get(1) else {
                eprintln!("--check-config needs a file");
                return EXIT_SETUP;
            };
            match std::fs::read_to_string(path) {
                Ok(text) => match (ty.check_config)(&text) {
                    Ok(()) => 0,
                    Err(e) => {
                        println!("{e}");
                        1
                    }
                },
                Err(e) => {
                    eprintln!("{path}: {e}");
                    EXIT_SETUP
                }
            }
        }
        Some("--spec") => {
            let Some(path) = args.get(1) else {
                eprintln!("--spec needs a file");
                return EXIT_SETUP;
            };
            match load_spec(Path::new(path)) {
                Ok(spec) => (ty.run)(spec),
                Err(e) => {
                    eprintln!("{e}");
                    EXIT_SETUP
                }
            }
        }
        _ => {
            eprintln!(
                "usage: --describe | --check-config FILE | --spec FILE   (component type '{}')",
                ty.name
            );
            EXIT_SETUP
        }
    }
}

/// Reads an [`InstanceSpec`] file.
pub fn load_spec(path: &Path) -> Result<InstanceSpec, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    ron::from_str(&text).map_err(|e| format!("{}:{e}", path.display()))
}

static TERMINATE: AtomicBool = AtomicBool::new(false);

extern "C" fn on_terminate(_: libc::c_int) {
    TERMINATE.store(true, Ordering::SeqCst);
}

/// Installs SIGTERM/SIGINT handlers that only set a flag the loops check, and asks the kernel
/// to send SIGTERM when the deployer dies, so no component outlives its deployment.
fn install_signal_handlers() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_terminate as *const () as usize;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGTERM, &action, std::ptr::null_mut());
        libc::sigaction(libc::SIGINT, &action, std::ptr::null_mut());
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
    }
}

/// `true` once SIGTERM or SIGINT arrived.
pub fn termination_requested() -> bool {
    TERMINATE.load(Ordering::Relaxed)
}

/// The iceoryx2 configuration of a deployment's private domain.
pub fn domain_config(domain: &crate::spec::Domain) -> Result<Config, String> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(domain.prefix.as_bytes())
        .map_err(|e| format!("invalid iceoryx2 prefix '{}': {e:?}", domain.prefix))?;
    let mut root = domain.root.to_string_lossy().into_owned();
    if !root.ends_with('/') {
        root.push('/');
    }
    let root = iceoryx2::prelude::Path::new(root.as_bytes())
        .map_err(|e| format!("invalid iceoryx2 root '{root}': {e:?}"))?;
    config.global.set_root_path(&root);
    Ok(config)
}

/// Attributes of the internal control service.
pub fn control_spec(instance: &str) -> ServiceSpec {
    ServiceSpec {
        name: control_service(instance),
        max_subscribers: 2,
        max_buffer: 8,
        history: 0,
    }
}

/// Attributes of the internal status service.
pub fn status_spec(instance: &str) -> ServiceSpec {
    ServiceSpec {
        name: status_service(instance),
        max_subscribers: 8,
        max_buffer: 4,
        history: 1,
    }
}

/// Opens the pub-sub service of a fixed payload with kiste's standard attributes and no user
/// header (the internal control and status services).
pub fn open_fixed_service<T: crate::ports::Payload>(
    node: &Node<Ipc>,
    svc: &ServiceSpec,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>, String> {
    let make = || -> Result<_, String> { Ok(crate::ports::pubsub_service!(node, svc, T, ())) };
    make()
}

pub use crate::ports::open_event_service;

/// The instance's side of the protocol: control in, status out.
struct Channel {
    control: Subscriber<Ipc, ControlCommand, ()>,
    control_listener: Listener<Ipc>,
    status: Publisher<Ipc, ComponentStatus, ()>,
    status_notifier: Notifier<Ipc>,
    current: ComponentStatus,
    last_publish_ns: u64,
    counters: Vec<Rc<PortCounters>>,
}

impl Channel {
    fn open(node: &Node<Ipc>, spec: &InstanceSpec) -> Result<Self, String> {
        let ctl = control_spec(&spec.instance);
        let control = open_fixed_service::<ControlCommand>(node, &ctl)?
            .subscriber_builder()
            .buffer_size(ctl.max_buffer)
            .create()
            .map_err(|e| format!("cannot subscribe to {}: {e:?}", ctl.name))?;
        let control_listener = open_event_service(node, &ctl)?
            .listener_builder()
            .create()
            .map_err(|e| format!("cannot listen on {}: {e:?}", ctl.name))?;
        let st = status_spec(&spec.instance);
        let status = open_fixed_service::<ComponentStatus>(node, &st)?
            .publisher_builder()
            .create()
            .map_err(|e| format!("cannot publish {}: {e:?}", st.name))?;
        let status_notifier = open_event_service(node, &st)?
            .notifier_builder()
            .create()
            .map_err(|e| format!("cannot notify on {}: {e:?}", st.name))?;
        Ok(Channel {
            control,
            control_listener,
            status,
            status_notifier,
            current: ComponentStatus::new(spec.incarnation),
            last_publish_ns: 0,
            counters: Vec::new(),
        })
    }

    fn next_command(&mut self) -> Option<(u64, Option<Command>)> {
        match self.control.receive() {
            Ok(Some(sample)) => Some((sample.seq, Command::from_u32(sample.command))),
            _ => None,
        }
    }

    fn set_state(&mut self, state: State) {
        self.current.state = state as u32;
    }

    fn ack(&mut self, seq: u64, result: &Result<(), ComponentError>) {
        self.current.ack_seq = seq;
        self.current.ack_ok = u32::from(result.is_ok());
        if let Err(e) = result {
            self.current.message.set(&e.message);
        }
        self.publish();
    }

    fn publish(&mut self) {
        self.current.heartbeat += 1;
        let n = self.counters.len().min(MAX_STATUS_PORTS);
        self.current.port_count = n as u32;
        for (slot, c) in self.current.ports.iter_mut().zip(&self.counters) {
            slot.name = FixedStr::new(&c.name);
            slot.direction = u32::from(c.direction == Direction::Output);
            slot.sent = c.sent.get();
            slot.received = c.received.get();
            slot.dropped = c.dropped.get();
            slot.last_ns = c.last_ns.get();
            slot.max_gap_ns = c.max_gap_ns.get();
        }
        if let Ok(sample) = self.status.loan_uninit() {
            let _ = sample.write_payload(self.current).send();
            let _ = self.status_notifier.notify();
        }
        self.last_publish_ns = monotonic_ns();
    }

    fn publish_if_due(&mut self, now_ns: u64) {
        if now_ns.saturating_sub(self.last_publish_ns) >= STATUS_INTERVAL_NS {
            self.publish();
        }
    }

    fn drain_wakeups(&self) {
        let _ = self.control_listener.try_wait(|_| {});
    }
}

/// Logs `tracing` events to stderr, filtered by `RUST_LOG` (default `info`), as every
/// component process does; tools that run a component's library in-process (e.g. `kiste
/// bench reach` with the planner) call it to show the same log lines. A second call is a
/// no-op.
///
/// ```
/// kiste_realtime::runner::init_stderr_logging();
/// tracing::info!("to stderr");
/// ```
pub fn init_stderr_logging() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .with_target(false)
        .try_init();
}

fn init_logging(spec: &InstanceSpec) {
    init_stderr_logging();
    tracing::debug!(
        instance = %spec.instance,
        incarnation = spec.incarnation,
        "component process up"
    );
}

/// Runs the instance described by `spec` with component type `C`; returns the exit code.
pub fn run_instance<C: Component>(spec: InstanceSpec) -> i32 {
    install_signal_handlers();
    init_logging(&spec);
    let config = match domain_config(&spec.domain) {
        Ok(c) => c,
        Err(e) => {
            tracing::error!("{e}");
            return EXIT_SETUP;
        }
    };
    let node_name = match NodeName::new(&spec.instance) {
        Ok(n) => n,
        Err(e) => {
            tracing::error!("invalid instance name '{}': {e:?}", spec.instance);
            return EXIT_SETUP;
        }
    };
    let node = match NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
    {
        Ok(n) => n,
        Err(e) => {
            tracing::error!("cannot create iceoryx2 node: {e:?}");
            return EXIT_SETUP;
        }
    };
    let mut channel = match Channel::open(&node, &spec) {
        Ok(c) => c,
        Err(e) => {
            tracing::error!("{e}");
            return EXIT_SETUP;
        }
    };
    channel.publish();
    let code = Lifecycle::<C> {
        node: &node,
        spec: &spec,
        component: None,
        cx: Context {
            deployment: spec.deployment.clone(),
            instance: spec.instance.clone(),
            incarnation: spec.incarnation,
            cycle: 0,
            now_ns: monotonic_ns(),
            period: spec.activity.period(),
        },
    }
    .run(&mut channel);
    channel.publish();
    code
}

/// What an activity loop ended with.
enum LoopEnd {
    /// A Stop command (with its sequence number).
    Stop(u64),
    /// A Shutdown command or a termination signal.
    Shutdown(Option<u64>),
    /// `update` failed fatally.
    Fatal,
}

struct Lifecycle<'a, C: Component> {
    node: &'a Node<Ipc>,
    spec: &'a InstanceSpec,
    component: Option<C>,
    cx: Context,
}

impl<C: Component> Lifecycle<'_, C> {
    fn run(mut self, ch: &mut Channel) -> i32 {
        loop {
            if termination_requested() {
                self.teardown(ch);
                return 0;
            }
            // Idle (Unconfigured or Stopped): wait for a command, publishing a heartbeat.
            let _ = ch
                .control_listener
                .timed_wait(|_| {}, Duration::from_millis(100));
            ch.publish_if_due(monotonic_ns());
            while let Some((seq, command)) = ch.next_command() {
                match command {
                    Some(Command::Configure) => {
                        let r = self.configure(ch);
                        ch.ack(seq, &r);
                    }
                    Some(Command::Start) => {
                        let r = self.start();
                        if r.is_ok() {
                            ch.set_state(State::Running);
                        }
                        ch.ack(seq, &r);
                        if r.is_ok() {
                            match self.run_activity(ch) {
                                LoopEnd::Stop(seq) => {
                                    self.stop_hook();
                                    ch.set_state(State::Stopped);
                                    ch.ack(seq, &Ok(()));
                                }
                                LoopEnd::Shutdown(seq) => {
                                    self.teardown(ch);
                                    if let Some(seq) = seq {
                                        ch.ack(seq, &Ok(()));
                                    }
                                    return 0;
                                }
                                LoopEnd::Fatal => {
                                    self.stop_hook();
                                    ch.set_state(State::Fatal);
                                    ch.publish();
                                    return EXIT_FATAL;
                                }
                            }
                        }
                    }
                    Some(Command::Stop) => ch.ack(seq, &Ok(())),
                    Some(Command::Cleanup) => {
                        self.cleanup_hook();
                        ch.set_state(State::Unconfigured);
                        ch.ack(seq, &Ok(()));
                    }
                    Some(Command::Shutdown) => {
                        self.teardown(ch);
                        ch.ack(seq, &Ok(()));
                        return 0;
                    }
                    None => ch.ack(seq, &Err(ComponentError::new("unknown command"))),
                }
            }
        }
    }

    fn configure(&mut self, ch: &mut Channel) -> Result<(), ComponentError> {
        if self.component.is_some() {
            return Err(ComponentError::new("already configured"));
        }
        let config = parse_config::<C>(&self.spec.config)
            .map_err(|e| ComponentError::new(format!("configuration: {e}")))?;
        let mut ports = Ports::live(self.node, self.spec);
        let mut component = C::new(&mut ports, config)?;
        ch.counters = ports.take_counters();
        self.cx.now_ns = monotonic_ns();
        component.configure(&self.cx)?;
        self.component = Some(component);
        ch.set_state(State::Stopped);
        Ok(())
    }

    fn start(&mut self) -> Result<(), ComponentError> {
        let Some(c) = self.component.as_mut() else {
            return Err(ComponentError::new("start before configure"));
        };
        self.cx.now_ns = monotonic_ns();
        c.start(&self.cx)
    }

    fn stop_hook(&mut self) {
        if let Some(c) = self.component.as_mut() {
            self.cx.now_ns = monotonic_ns();
            c.stop(&self.cx);
        }
    }

    fn cleanup_hook(&mut self) {
        if let Some(mut c) = self.component.take() {
            self.cx.now_ns = monotonic_ns();
            c.cleanup(&self.cx);
        }
    }

    fn teardown(&mut self, ch: &mut Channel) {
        if ch.current.state() == State::Running || ch.current.state() == State::Error {
            self.stop_hook();
        }
        self.cleanup_hook();
        // The port counters outlive the ports (shared cells): the final status still carries
        // the totals of this incarnation for the deployer's report.
        ch.set_state(State::Unconfigured);
    }

    /// One `update` (or `recover` in the Error state); returns `false` on a fatal error.
    fn step(&mut self, ch: &mut Channel, now_ns: u64) -> bool {
        let Some(c) = self.component.as_mut() else {
            return false;
        };
        self.cx.now_ns = now_ns;
        let in_error = ch.current.state() == State::Error;
        let result = if in_error {
            c.recover(&self.cx)
        } else {
            c.update(&self.cx)
        };
        self.cx.cycle += 1;
        match result {
            Ok(()) => {
                if in_error {
                    ch.set_state(State::Running);
                    ch.publish();
                }
                true
            }
            Err(e) => {
                let fatal = e.severity == Severity::Fatal;
                if !in_error || fatal {
                    ch.current.message.set(&e.message);
                    ch.set_state(if fatal { State::Fatal } else { State::Error });
                    ch.publish();
                }
                !fatal
            }
        }
    }

    /// Checks for commands and signals between cycles.
    fn poll_control(&mut self, ch: &mut Channel) -> Option<LoopEnd> {
        if termination_requested() {
            return Some(LoopEnd::Shutdown(None));
        }
        while let Some((seq, command)) = ch.next_command() {
            match command {
                Some(Command::Stop) => return Some(LoopEnd::Stop(seq)),
                Some(Command::Shutdown) => return Some(LoopEnd::Shutdown(Some(seq))),
                _ => ch.ack(
                    seq,
                    &Err(ComponentError::new("command not allowed while running")),
                ),
            }
        }
        None
    }

    fn run_activity(&mut self, ch: &mut Channel) -> LoopEnd {
        match self.spec.activity.clone() {
            Activity::Periodic {
                period_ms,
                priority,
                cpu,
                lock_memory,
            } => {
                let period_ns = (period_ms * 1e6).max(1.0) as u64;
                self.run_periodic(ch, period_ns, priority, cpu, lock_memory)
            }
            Activity::Triggered { by, timeout_ms } => self.run_triggered(ch, &by, timeout_ms),
            Activity::FreeRunning {
                priority,
                cpu,
                lock_memory,
            } => self.run_free(ch, priority, cpu, lock_memory),
        }
    }

    fn setup_rt(ch: &mut Channel, priority: u8, cpu: Option<usize>, lock_memory: bool) {
        if priority == 0 && cpu.is_none() && !lock_memory {
            return;
        }
        let outcome = crate::rt::setup_current_thread(priority, cpu, lock_memory);
        crate::rt::prefault_stack(256 * 1024);
        let degraded = outcome.degraded(cpu.is_some(), lock_memory);
        ch.current.rt_mode = if degraded {
            tracing::warn!(
                "rt: degraded — SCHED_FIFO {} (priority {priority}), cpu pinning {}, mlockall {}: \
                 the loop runs, but without real-time guarantees",
                if outcome.fifo { "ok" } else { "refused" },
                if outcome.pinned {
                    "ok"
                } else {
                    "refused/not requested"
                },
                if outcome.locked {
                    "ok"
                } else {
                    "refused/not requested"
                },
            );
            RtMode::Degraded as u32
        } else {
            RtMode::Realtime as u32
        };
    }

    fn run_periodic(
        &mut self,
        ch: &mut Channel,
        period_ns: u64,
        priority: u8,
        cpu: Option<usize>,
        lock_memory: bool,
    ) -> LoopEnd {
        Self::setup_rt(ch, priority, cpu, lock_memory);
        ch.current.stats = LoopStats::new(period_ns);
        ch.publish();
        // From here on every allocation of this thread comes from the real-time pool.
        let section = crate::alloc::RtSection::enter();
        let mut release = monotonic_ns() + period_ns;
        loop {
            sleep_until_ns(release);
            let wake = monotonic_ns();
            if let Some(end) = self.poll_control(ch) {
                return end;
            }
            if !self.step(ch, wake) {
                return LoopEnd::Fatal;
            }
            let done = monotonic_ns();
            let stats = &mut ch.current.stats;
            stats.wake_latency.record_ns(wake.saturating_sub(release));
            stats.compute.record_ns(done - wake);
            stats.cycles += 1;
            let deadline = release + period_ns;
            if done > deadline {
                stats.deadline_misses += 1;
            }
            release = deadline;
            while release < done {
                release += period_ns;
                stats.overruns += 1;
            }
            stats.rt_system_allocs = section.system_allocator_calls().unwrap_or(NOT_MEASURED);
            ch.publish_if_due(done);
        }
    }

    fn run_free(
        &mut self,
        ch: &mut Channel,
        priority: u8,
        cpu: Option<usize>,
        lock_memory: bool,
    ) -> LoopEnd {
        Self::setup_rt(ch, priority, cpu, lock_memory);
        ch.current.stats = LoopStats::new(0);
        let section = crate::alloc::RtSection::enter();
        loop {
            let start = monotonic_ns();
            if let Some(end) = self.poll_control(ch) {
                return end;
            }
            if !self.step(ch, start) {
                return LoopEnd::Fatal;
            }
            let done = monotonic_ns();
            ch.current.stats.compute.record_ns(done - start);
            ch.current.stats.cycles += 1;
            ch.current.stats.rt_system_allocs =
                section.system_allocator_calls().unwrap_or(NOT_MEASURED);
            ch.publish_if_due(done);
        }
    }

    fn run_triggered(
        &mut self,
        ch: &mut Channel,
        by: &[String],
        timeout_ms: Option<f64>,
    ) -> LoopEnd {
        ch.current.stats = LoopStats::new(0);
        let mut listeners = Vec::new();
        for port in by {
            if let Some(binding) = self.spec.inputs.get(port) {
                match listener_for(self.node, &binding.service) {
                    Ok(l) => listeners.push(l),
                    Err(e) => {
                        ch.current.message.set(&format!("trigger '{port}': {e}"));
                        return LoopEnd::Fatal;
                    }
                }
            }
        }
        let waitset = match WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
        {
            Ok(w) => w,
            Err(e) => {
                ch.current.message.set(&format!("waitset: {e:?}"));
                return LoopEnd::Fatal;
            }
        };
        let mut guards = Vec::new();
        for l in &listeners {
            match waitset.attach_notification(l) {
                Ok(g) => guards.push(g),
                Err(e) => {
                    ch.current.message.set(&format!("waitset attach: {e:?}"));
                    return LoopEnd::Fatal;
                }
            }
        }
        // A listener of its own on the control event, so that `ch` stays free for the loop.
        let control_listener = match listener_for(self.node, &control_spec(&self.spec.instance)) {
            Ok(l) => l,
            Err(e) => {
                ch.current.message.set(&e);
                return LoopEnd::Fatal;
            }
        };
        let control_guard = match waitset.attach_notification(&control_listener) {
            Ok(g) => g,
            Err(e) => {
                ch.current.message.set(&format!("waitset attach: {e:?}"));
                return LoopEnd::Fatal;
            }
        };
        let timeout_ns = timeout_ms.map(|t| (t * 1e6) as u64);
        let wait = Duration::from_nanos(
            timeout_ns
                .unwrap_or(STATUS_INTERVAL_NS)
                .min(STATUS_INTERVAL_NS),
        );
        let mut last_update = monotonic_ns();
        // Data may already be waiting (history): run once at start.
        let mut triggered = true;
        loop {
            let now = monotonic_ns();
            let timed_out = timeout_ns.is_some_and(|t| now.saturating_sub(last_update) >= t);
            if triggered || timed_out {
                if !self.step(ch, now) {
                    return LoopEnd::Fatal;
                }
                let done = monotonic_ns();
                ch.current.stats.compute.record_ns(done - now);
                ch.current.stats.cycles += 1;
                last_update = done;
            }
            ch.publish_if_due(monotonic_ns());
            if let Some(end) = self.poll_control(ch) {
                drop(control_guard);
                return end;
            }
            triggered = false;
            let result = waitset.wait_and_process_once_with_timeout(
                |id| {
                    if guards.iter().any(|g| id.has_event_from(g)) {
                        triggered = true;
                    }
                    CallbackProgression::Continue
                },
                wait,
            );
            for l in &listeners {
                let _ = l.try_wait(|_| {});
            }
            let _ = control_listener.try_wait(|_| {});
            ch.drain_wakeups();
            if result.is_err() {
                sleep_until_ns(monotonic_ns() + 1_000_000);
            }
        }
    }
}
