//! Checks a deployment file completely before any process starts, and reports every problem
//! found as `file:line:column: message`, naming the component, port or field at fault.
//!
//! What is checked, beyond the shape checks of [`crate::parse`]: names (`[a-z0-9_-]`, 1–32
//! characters, not starting with `_`), duplicate component names, known component types and
//! external executables (`--describe` through the [`Catalog`]), activity values (periods,
//! priorities, trigger ports), restart policies and back-off, every configuration through the
//! component type's own check (errors mapped to the exact field in the file), every connection
//! (endpoint syntax, known components and ports with "did you mean" hints, output → input,
//! equal payload types, one source per input, no duplicates, non-empty buffers), required
//! inputs left unconnected, and `start_after` (known names, no cycles).
//!
//! ```
//! use std::path::Path;
//! use kiste_deployer::validate::{validate_source, Catalog};
//! use kiste_deployer::diagnostic::SourceText;
//! use kiste_realtime::describe::ComponentDescription;
//! use kiste_realtime::runner::ConfigCheckError;
//!
//! struct NoTypes;
//! impl Catalog for NoTypes {
//!     fn describe(&self, t: &str, _: Option<&Path>) -> Result<ComponentDescription, String> {
//!         Err(format!("no type '{t}' in this catalog"))
//!     }
//!     fn check_config(&self, _: &str, _: Option<&Path>, _: &str) -> Result<(), ConfigCheckError> {
//!         Ok(())
//!     }
//! }
//! let src = SourceText::new("d.ron", r#"(name: "Demo", components: {"a": (type: "x")})"#.into());
//! let errors = validate_source(&src, &NoTypes).unwrap_err();
//! assert_eq!(errors.len(), 2);
//! assert!(errors[0].to_string().starts_with("d.ron:1:8: invalid deployment name 'Demo'"));
//! assert!(errors[1].to_string().starts_with("d.ron:1:41: component 'a': unknown component type 'x'"));
//! ```

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use kiste_realtime::describe::{
    ComponentDescription, Direction, PayloadType, PortDescription, TypeInfo,
};
use kiste_realtime::runner::ConfigCheckError;
use kiste_realtime::spec::{Activity, ConnectionPolicy};

use crate::diagnostic::{Diagnostic, Position, Report, SourceText, closest, hint};
use crate::model::{
    Backoff, Endpoint, RestartPolicy, ValidComponent, ValidConnection, ValidDeployment,
};
use crate::parse::{Field, Located, ParsedComponent, ParsedConnection, locate, parse};

/// Where component types come from: built-in types of the `kiste` binary, and external
/// executables built on kiste-realtime (asked with `--describe` and `--check-config`).
pub trait Catalog {
    /// Description of a type; `executable` is Some for external components (already resolved
    /// relative to the deployment file). For a built-in type an error means the type is
    /// unknown; for an executable it means `--describe` failed (the message says why).
    fn describe(
        &self,
        type_name: &str,
        executable: Option<&Path>,
    ) -> Result<ComponentDescription, String>;

    /// Parses and checks a config text for that type (positions relative to `config_text`).
    fn check_config(
        &self,
        type_name: &str,
        executable: Option<&Path>,
        config_text: &str,
    ) -> Result<(), ConfigCheckError>;

    /// Names of the built-in types, used for "did you mean" hints on unknown types.
    fn type_names(&self) -> Vec<String> {
        Vec::new()
    }
}

/// Checks a name of a deployment or component instance: 1–32 characters of `a-z`, `0-9`, `_`
/// and `-`, not starting with `_` (those names are reserved for the deployer's own nodes).
///
/// ```
/// use kiste_deployer::validate::check_name;
/// assert!(check_name("cam-left_2").is_ok());
/// assert!(check_name("Cam").unwrap_err().contains("'C'"));
/// assert!(check_name("_x").is_err());
/// assert!(check_name("").is_err());
/// ```
pub fn check_name(name: &str) -> Result<(), String> {
    let len = name.chars().count();
    if len == 0 {
        return Err("a name must not be empty".into());
    }
    if len > 32 {
        return Err(format!(
            "names have at most 32 characters, this one has {len}"
        ));
    }
    if let Some(c) = name
        .chars()
        .find(|c| !matches!(c, 'a'..='z' | '0'..='9' | '_' | '-'))
    {
        return Err(format!(
            "'{c}' is not allowed; names use only a-z, 0-9, '_' and '-'"
        ));
    }
    if name.starts_with('_') {
        return Err("names must not start with '_' (reserved for the deployer)".into());
    }
    Ok(())
}

/// Reads and validates the deployment file at `file`.
pub fn validate(file: &Path, catalog: &dyn Catalog) -> Result<ValidDeployment, Vec<Diagnostic>> {
    let source = SourceText::read(file).map_err(|d| vec![d])?;
    validate_source(&source, catalog)
}

/// Validates a deployment already read into memory (its path resolves relative executables).
/// On failure all diagnostics are returned, sorted by position.
pub fn validate_source(
    source: &SourceText,
    catalog: &dyn Catalog,
) -> Result<ValidDeployment, Vec<Diagnostic>> {
    let mut report = Report::new(source);
    let Some(parsed) = parse(&mut report) else {
        return Err(report.into_sorted());
    };
    let dir = match source.path().parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut v = Validator {
        report,
        catalog,
        dir,
    };

    let name = v.deployment_name(&parsed.name);
    let log = v.log_filter(&parsed.log);
    if parsed.components.is_empty() && parsed.components_complete {
        v.report
            .error(parsed.offset, "deployment has no components");
    }
    let components = v.components(&parsed.components);
    let order = v.start_order(&components, parsed.components_complete);
    let connections = v.connections(&parsed.connections, &components, parsed.components_complete);
    if parsed.connections_complete {
        v.required_inputs(&components, &connections);
    }

    if !v.report.is_empty() {
        return Err(v.report.into_sorted());
    }
    let position = |offset| source.position(offset);
    let mut valid = Vec::new();
    for i in order {
        let c = &components[i];
        let (Some(description), Some(activity), Some(config), Some(type_name)) = (
            c.description.clone(),
            c.activity.clone(),
            c.config.clone(),
            c.parsed.type_name.given(),
        ) else {
            // Unreachable when no diagnostic was reported; stay safe rather than panic.
            return Err(vec![
                source.error(c.parsed.offset, "internal: incomplete component"),
            ]);
        };
        valid.push(ValidComponent {
            name: c.parsed.name.value.clone(),
            type_name: type_name.value.clone(),
            executable: c.executable.clone(),
            config,
            activity,
            restart: c
                .parsed
                .restart
                .given()
                .map_or_else(RestartPolicy::default, |r| r.value),
            backoff: c
                .parsed
                .backoff
                .given()
                .map_or_else(Backoff::default, |b| b.value),
            start_after: c
                .parsed
                .start_after
                .given()
                .map(|l| l.value.iter().map(|n| n.value.clone()).collect())
                .unwrap_or_default(),
            description,
            position: position(c.parsed.name.offset),
        });
    }
    Ok(ValidDeployment {
        name: name.unwrap_or_default(),
        file: source.path().to_path_buf(),
        log,
        components: valid,
        connections: connections.into_iter().filter_map(|c| c.valid).collect(),
    })
}

/// A component entry after its own checks.
struct Checked<'p, 's> {
    parsed: &'p ParsedComponent<'s>,
    /// `None` when the type is unknown or the entry broken: checks that need ports skip it.
    description: Option<ComponentDescription>,
    executable: Option<PathBuf>,
    activity: Option<Activity>,
    config: Option<String>,
}

/// A connection after its checks; `target` is set whenever `to` names an existing input (even
/// if something else is wrong), so a required input is not reported as unconnected as well.
struct CheckedConnection {
    target: Option<Endpoint>,
    /// A component whose input this connection meant but could not name (unknown port, or
    /// a reversed connection): its required inputs are not reported as unconnected.
    suspect: Option<String>,
    valid: Option<ValidConnection>,
}

struct Validator<'c, 's> {
    report: Report<'s>,
    catalog: &'c dyn Catalog,
    dir: PathBuf,
}

impl<'s> Validator<'_, 's> {
    fn at(&self, offset: usize) -> Position {
        self.report.source().position(offset)
    }

    fn deployment_name(&mut self, name: &Field<'s, String>) -> Option<String> {
        let name = name.given()?;
        if let Err(why) = check_name(&name.value) {
            self.report.error(
                name.offset,
                format!("invalid deployment name '{}': {why}", name.value),
            );
        }
        Some(name.value.clone())
    }

    fn log_filter(&mut self, log: &Field<'s, String>) -> Option<String> {
        let log = log.given()?;
        if let Err(e) = tracing_subscriber::EnvFilter::builder().parse(&log.value) {
            self.report.error(
                log.offset,
                format!("invalid log filter '{}': {e}", log.value),
            );
        }
        Some(log.value.clone())
    }

    fn components<'p>(&mut self, parsed: &'p [ParsedComponent<'s>]) -> Vec<Checked<'p, 's>> {
        let mut out: Vec<Checked<'p, 's>> = Vec::new();
        for c in parsed {
            if let Some(first) = out.iter().find(|o| o.parsed.name.value == c.name.value) {
                let first = self.at(first.parsed.name.offset);
                self.report.error(
                    c.name.offset,
                    format!(
                        "duplicate component name '{}' (first defined at {first})",
                        c.name.value
                    ),
                );
                continue;
            }
            out.push(self.component(c));
        }
        out
    }

    fn component<'p>(&mut self, c: &'p ParsedComponent<'s>) -> Checked<'p, 's> {
        let name = &c.name.value;
        if let Err(why) = check_name(name) {
            self.report.error(
                c.name.offset,
                format!("invalid component name '{name}': {why}"),
            );
        }
        let mut checked = Checked {
            parsed: c,
            description: None,
            executable: None,
            activity: None,
            config: None,
        };
        if !c.well_formed {
            return checked;
        }
        self.restart(c);
        self.backoff(c);

        let executable = match &c.executable {
            Field::Absent => Some(None),
            Field::Invalid => None,
            Field::Given(exe) => self.executable(name, exe).map(Some),
        };
        let description = match (c.type_name.given(), executable) {
            (Some(ty), Some(exe)) => {
                let d = self.describe(name, ty, exe.as_deref(), c.executable.given());
                checked.executable = exe;
                d
            }
            _ => None,
        };
        let Some(description) = description else {
            return checked;
        };
        checked.activity = match &c.activity {
            Field::Absent => Some(description.default_activity.clone()),
            Field::Invalid => None,
            Field::Given(a) => self
                .activity(name, a, &description)
                .then(|| a.value.clone()),
        };
        checked.config = match &c.config {
            Field::Absent => Some(description.default_config.clone()),
            Field::Invalid => None,
            Field::Given(text) => self
                .config(
                    name,
                    &description.type_name,
                    checked.executable.as_deref(),
                    text,
                )
                .then(|| text.value.to_string()),
        };
        checked.description = Some(description);
        checked
    }

    fn restart(&mut self, c: &ParsedComponent<'s>) {
        if let Some(r) = c.restart.given()
            && r.value == (RestartPolicy::OnFailure { max: 0 })
        {
            self.report.error(
                locate(r.text, "max").value + r.offset,
                format!(
                    "component '{}': restart OnFailure(max: 0) would never restart; \
                     write `restart: Never`, or allow at least 1 restart",
                    c.name.value
                ),
            );
        }
    }

    fn backoff(&mut self, c: &ParsedComponent<'s>) {
        let Some(b) = c.backoff.given() else {
            return;
        };
        if b.value.initial_ms == 0 {
            self.report.error(
                b.offset + locate(b.text, "initial_ms").value,
                format!(
                    "component '{}': backoff initial_ms must be at least 1 ms",
                    c.name.value
                ),
            );
        } else if b.value.max_ms < b.value.initial_ms {
            self.report.error(
                b.offset + locate(b.text, "max_ms").value,
                format!(
                    "component '{}': backoff max_ms ({}) is less than initial_ms ({})",
                    c.name.value, b.value.max_ms, b.value.initial_ms
                ),
            );
        }
    }

    /// Resolves an executable against the deployment file's directory; `None` if missing.
    fn executable(&mut self, name: &str, exe: &Located<'s, String>) -> Option<PathBuf> {
        let joined = self.dir.join(&exe.value);
        let resolved = std::path::absolute(&joined).unwrap_or(joined);
        if exe.value.is_empty() {
            self.report.error(
                exe.offset,
                format!("component '{name}': executable is empty"),
            );
            return None;
        }
        match std::fs::metadata(&resolved) {
            Ok(m) if m.is_file() => Some(resolved),
            Ok(_) => {
                self.report.error(
                    exe.offset,
                    format!(
                        "component '{name}': executable '{}' is not a file (resolved to {})",
                        exe.value,
                        resolved.display()
                    ),
                );
                None
            }
            Err(e) => {
                self.report.error(
                    exe.offset,
                    format!(
                        "component '{name}': executable '{}' not found (resolved to {}, \
                         relative to the deployment file): {e}",
                        exe.value,
                        resolved.display()
                    ),
                );
                None
            }
        }
    }

    fn describe(
        &mut self,
        name: &str,
        ty: &Located<'s, String>,
        exe: Option<&Path>,
        exe_field: Option<&Located<'s, String>>,
    ) -> Option<ComponentDescription> {
        match (self.catalog.describe(&ty.value, exe), exe_field) {
            (Ok(d), None) => Some(d),
            (Ok(d), Some(_)) => {
                if d.type_name != ty.value {
                    self.report.error(
                        ty.offset,
                        format!(
                            "component '{name}': the executable implements type '{}', not '{}'",
                            d.type_name, ty.value
                        ),
                    );
                }
                Some(d)
            }
            (Err(_), None) => {
                // Without an executable only built-in types exist: the hint lists them.
                let known = self.catalog.type_names();
                let help = hint(&ty.value, known.iter().map(String::as_str));
                self.report.error(
                    ty.offset,
                    format!(
                        "component '{name}': unknown component type '{}'{help}; an external \
                         component needs `executable: \"path\"`",
                        ty.value
                    ),
                );
                None
            }
            (Err(why), Some(field)) => {
                self.report.error(
                    field.offset,
                    format!(
                        "component '{name}': `--describe` of executable '{}' failed: {why}",
                        field.value
                    ),
                );
                None
            }
        }
    }

    /// Checks an activity's values and trigger ports; `true` when it is fine.
    fn activity(
        &mut self,
        name: &str,
        a: &Located<'s, Activity>,
        description: &ComponentDescription,
    ) -> bool {
        let before = self.report.len();
        let at = |field: &str| a.offset + locate(a.text, field).value;
        let what = format!("component '{name}': activity");
        let check_priority = |v: &mut Self, priority: u8| {
            if priority > 99 {
                v.report.error(
                    at("priority"),
                    format!(
                        "{what}: priority must be 0 (normal scheduler) or 1..=99 (SCHED_FIFO), \
                         got {priority}"
                    ),
                );
            }
        };
        let check_cpu = |v: &mut Self, cpu: Option<usize>| {
            if let Some(cpu) = cpu
                && cpu >= libc::CPU_SETSIZE as usize
            {
                v.report.error(
                    at("cpu"),
                    format!(
                        "{what}: cpu {cpu} is beyond the largest CPU index Linux can pin to ({})",
                        libc::CPU_SETSIZE - 1
                    ),
                );
            }
        };
        match &a.value {
            Activity::Periodic {
                period_ms,
                priority,
                cpu,
                ..
            } => {
                if !(period_ms.is_finite() && *period_ms > 0.0) {
                    self.report.error(
                        at("period_ms"),
                        format!(
                            "{what}: period_ms must be a finite number of milliseconds > 0, \
                             got {period_ms}"
                        ),
                    );
                }
                check_priority(self, *priority);
                check_cpu(self, *cpu);
            }
            Activity::FreeRunning { priority, cpu, .. } => {
                check_priority(self, *priority);
                check_cpu(self, *cpu);
            }
            Activity::Triggered { by, timeout_ms } => {
                if let Some(t) = timeout_ms
                    && !(t.is_finite() && *t > 0.0)
                {
                    self.report.error(
                        at("timeout_ms"),
                        format!(
                            "{what}: timeout_ms must be a finite number of milliseconds > 0, \
                             got {t}"
                        ),
                    );
                }
                if by.is_empty() && timeout_ms.is_none() {
                    self.report.error(
                        at("by"),
                        format!(
                            "{what}: Triggered with no trigger ports and no timeout_ms never runs"
                        ),
                    );
                }
                let inputs: Vec<&str> = description
                    .ports
                    .iter()
                    .filter(|p| p.direction == Direction::Input)
                    .map(|p| p.name.as_str())
                    .collect();
                for (i, port) in by.iter().enumerate() {
                    let pos = at(&format!("by[{i}]"));
                    match description.port(port) {
                        Some(p) if p.direction == Direction::Input => {
                            if by[..i].contains(port) {
                                self.report.error(
                                    pos,
                                    format!("{what}: trigger port '{port}' is listed twice"),
                                );
                            }
                        }
                        Some(_) => self.report.error(
                            pos,
                            format!(
                                "{what}: trigger port '{port}' is an output of type '{}'; \
                                 Triggered(by) names input ports{}",
                                description.type_name,
                                list(&inputs)
                            ),
                        ),
                        None => self.report.error(
                            pos,
                            format!(
                                "{what}: trigger port '{port}' is not an input of type '{}'{}",
                                description.type_name,
                                hint(port, inputs.iter().copied())
                            ),
                        ),
                    }
                }
            }
        }
        self.report.len() == before
    }

    /// Checks a config block with the type's own check; `true` when it is fine.
    fn config(
        &mut self,
        name: &str,
        type_name: &str,
        exe: Option<&Path>,
        text: &Located<'s, &'s str>,
    ) -> bool {
        match self.catalog.check_config(type_name, exe, text.value) {
            Ok(()) => true,
            Err(ConfigCheckError::Parse {
                line,
                column,
                message,
            }) => {
                let offset = self.report.source().offset_from(
                    text.offset,
                    Position {
                        line: line.max(1),
                        column: column.max(1),
                    },
                );
                self.report
                    .error(offset, format!("component '{name}': config: {message}"));
                false
            }
            Err(ConfigCheckError::Invalid { field, message }) if field.is_empty() => {
                self.report.error(
                    text.offset,
                    format!("component '{name}': config: {message}"),
                );
                false
            }
            Err(ConfigCheckError::Invalid { field, message }) => {
                let found = locate(text.value, &field);
                let (offset, note) = if found.complete {
                    (found.value, "")
                } else {
                    (
                        found.key.unwrap_or(found.value),
                        " (the field is not written here: its default value is rejected)",
                    )
                };
                self.report.error(
                    text.offset + offset,
                    format!("component '{name}': config field `{field}`: {message}{note}"),
                );
                false
            }
        }
    }

    /// Start order: file order, except that a component comes after everything it names in
    /// `start_after`. Reports unknown names and cycles.
    fn start_order(&mut self, comps: &[Checked<'_, 's>], all_known: bool) -> Vec<usize> {
        let index: HashMap<&str, usize> = comps
            .iter()
            .enumerate()
            .map(|(i, c)| (c.parsed.name.value.as_str(), i))
            .collect();
        let names: Vec<&str> = comps.iter().map(|c| c.parsed.name.value.as_str()).collect();
        // deps[i]: (index of the component it waits for, position of that name).
        let mut deps: Vec<Vec<(usize, usize)>> = vec![Vec::new(); comps.len()];
        for (i, c) in comps.iter().enumerate() {
            let Some(list) = c.parsed.start_after.given() else {
                continue;
            };
            for dep in &list.value {
                match index.get(dep.value.as_str()) {
                    Some(&j) if j == i => self.report.error(
                        dep.offset,
                        format!(
                            "component '{}': start_after names the component itself",
                            names[i]
                        ),
                    ),
                    Some(&j) => deps[i].push((j, dep.offset)),
                    // Components lost to errors reported already may be the ones named.
                    None if !all_known => {}
                    None => self.report.error(
                        dep.offset,
                        format!(
                            "component '{}': start_after names unknown component '{}'{}",
                            names[i],
                            dep.value,
                            hint(&dep.value, names.iter().copied())
                        ),
                    ),
                }
            }
        }
        // Stable topological order: always start the earliest ready component in file order.
        let mut started = vec![false; comps.len()];
        let mut order = Vec::with_capacity(comps.len());
        while order.len() < comps.len() {
            let next =
                (0..comps.len()).find(|&i| !started[i] && deps[i].iter().all(|&(j, _)| started[j]));
            match next {
                Some(i) => {
                    started[i] = true;
                    order.push(i);
                }
                None => break,
            }
        }
        if order.len() < comps.len() {
            // Walk waiting edges from the first blocked component until one repeats.
            let first = (0..comps.len()).find(|&i| !started[i]).unwrap_or(0);
            let mut path = vec![first];
            let mut edge_offsets = Vec::new();
            let mut cur = first;
            // Every blocked component waits for another blocked one, so this ends on a cycle.
            while let Some(&(next, offset)) = deps[cur].iter().find(|&&(j, _)| !started[j]) {
                edge_offsets.push(offset);
                if let Some(pos) = path.iter().position(|&p| p == next) {
                    let cycle: Vec<&str> = path[pos..]
                        .iter()
                        .chain(std::iter::once(&next))
                        .map(|&k| names[k])
                        .collect();
                    self.report.error(
                        edge_offsets[pos],
                        format!(
                            "component '{}': start_after forms a cycle: {}",
                            names[path[pos]],
                            cycle.join(" → ")
                        ),
                    );
                    break;
                }
                path.push(next);
                cur = next;
            }
            // Keep going with the rest in file order so later checks still run.
            order.extend((0..comps.len()).filter(|&i| !started[i]));
        }
        order
    }

    fn connections(
        &mut self,
        parsed: &[ParsedConnection<'s>],
        comps: &[Checked<'_, 's>],
        all_known: bool,
    ) -> Vec<CheckedConnection> {
        let mut out: Vec<CheckedConnection> = Vec::new();
        // Earlier connections by (from, to) and by input, with their positions.
        let mut seen: HashMap<(Endpoint, Endpoint), usize> = HashMap::new();
        let mut fed: HashMap<Endpoint, (Endpoint, usize)> = HashMap::new();
        for (i, c) in parsed.iter().enumerate() {
            let what = format!("connection #{}", i + 1);
            let from = self.endpoint(&what, "from", &c.from, comps, all_known);
            let to = self.endpoint(&what, "to", &c.to, comps, all_known);
            let mut checked = CheckedConnection {
                target: None,
                suspect: None,
                valid: None,
            };
            if to.is_none()
                && let Some(text) = c.to.given()
                && let Some(ep) = Endpoint::parse(&text.value)
            {
                checked.suspect = Some(ep.component);
            }
            let policy = match &c.policy {
                Field::Absent => Some(ConnectionPolicy::Data),
                Field::Invalid => None,
                Field::Given(p) => {
                    if p.value == ConnectionPolicy::Buffer(0) {
                        self.report.error(
                            p.offset,
                            format!(
                                "{what}: Buffer(0) holds no samples; use Buffer(n) with n ≥ 1, \
                                 or Data"
                            ),
                        );
                        None
                    } else {
                        Some(p.value)
                    }
                }
            };
            if let Some((ep, port, _)) = &to
                && port.direction == Direction::Input
            {
                checked.target = Some(ep.clone());
            }
            let (Some((from_ep, from_port, from_at)), Some((to_ep, to_port, to_at))) = (from, to)
            else {
                out.push(checked);
                continue;
            };
            match (from_port.direction, to_port.direction) {
                (Direction::Output, Direction::Input) => {}
                (Direction::Input, Direction::Output) => {
                    checked.suspect = Some(from_ep.component.clone());
                    self.report.error(
                        from_at,
                        format!(
                            "{what}: connection is reversed: '{from_ep}' is an input and \
                             '{to_ep}' an output; write from: \"{to_ep}\", to: \"{from_ep}\""
                        ),
                    );
                    out.push(checked);
                    continue;
                }
                (Direction::Input, Direction::Input) => {
                    self.report.error(
                        from_at,
                        format!(
                            "{what}: input connected to input: `from` '{from_ep}' is an input \
                             port; `from` must name an output"
                        ),
                    );
                    out.push(checked);
                    continue;
                }
                (Direction::Output, Direction::Output) => {
                    self.report.error(
                        to_at,
                        format!(
                            "{what}: output connected to output: `to` '{to_ep}' is an output \
                             port; `to` must name an input"
                        ),
                    );
                    out.push(checked);
                    continue;
                }
            }
            let mut ok = policy.is_some();
            if from_port.payload != to_port.payload {
                self.report.error(
                    to_at,
                    format!(
                        "{what}: payload types differ: '{from_ep}' sends {}, '{to_ep}' expects {}",
                        payload_text(&from_port.payload),
                        payload_text(&to_port.payload)
                    ),
                );
                ok = false;
            }
            let key = (from_ep.clone(), to_ep.clone());
            if let Some(&first) = seen.get(&key) {
                let first = self.at(first);
                self.report.error(
                    c.offset,
                    format!(
                        "{what}: duplicate connection '{from_ep}' → '{to_ep}' (first at {first})"
                    ),
                );
                out.push(checked);
                continue;
            }
            seen.insert(key, c.offset);
            if let Some((source, first)) = fed.get(&to_ep) {
                let first = self.at(*first);
                self.report.error(
                    to_at,
                    format!(
                        "{what}: input '{to_ep}' is already connected (from '{source}' at \
                         {first}); an input has exactly one source"
                    ),
                );
                out.push(checked);
                continue;
            }
            fed.insert(to_ep.clone(), (from_ep.clone(), to_at));
            if ok && let Some(policy) = policy {
                checked.valid = Some(ValidConnection {
                    from: from_ep,
                    to: to_ep,
                    policy,
                    position: self.at(c.offset),
                });
            }
            out.push(checked);
        }
        out
    }

    /// Resolves one endpoint to a declared port; `None` (after reporting, unless the
    /// component's own entry is already broken) when that fails.
    fn endpoint<'d>(
        &mut self,
        what: &str,
        side: &str,
        field: &Field<'s, String>,
        comps: &'d [Checked<'_, 's>],
        all_known: bool,
    ) -> Option<(Endpoint, &'d PortDescription, usize)> {
        let text = field.given()?;
        let Some(ep) = Endpoint::parse(&text.value) else {
            self.report.error(
                text.offset,
                format!(
                    "{what}: `{side}` must be \"component.port\", got \"{}\"",
                    text.value
                ),
            );
            return None;
        };
        let Some(comp) = comps.iter().find(|c| c.parsed.name.value == ep.component) else {
            if !all_known {
                return None;
            }
            let names = comps.iter().map(|c| c.parsed.name.value.as_str());
            self.report.error(
                text.offset,
                format!(
                    "{what}: `{side}` names unknown component '{}'{}",
                    ep.component,
                    hint(&ep.component, names)
                ),
            );
            return None;
        };
        // A component whose type is unknown was reported already.
        let description = comp.description.as_ref()?;
        let Some(port) = description.port(&ep.port) else {
            let ports: Vec<&str> = description.ports.iter().map(|p| p.name.as_str()).collect();
            let help = match closest(&ep.port, ports.iter().copied()) {
                Some(c) => format!(" (did you mean '{c}'?)"),
                None => list(&ports),
            };
            self.report.error(
                text.offset,
                format!(
                    "{what}: component '{}' (type '{}') has no port '{}'{help}",
                    ep.component, description.type_name, ep.port
                ),
            );
            return None;
        };
        Some((ep, port, text.offset))
    }

    fn required_inputs(&mut self, comps: &[Checked<'_, 's>], conns: &[CheckedConnection]) {
        let connected: HashSet<&Endpoint> =
            conns.iter().filter_map(|c| c.target.as_ref()).collect();
        let suspects: HashSet<&str> = conns.iter().filter_map(|c| c.suspect.as_deref()).collect();
        for c in comps {
            let Some(d) = &c.description else {
                continue;
            };
            if suspects.contains(c.parsed.name.value.as_str()) {
                continue;
            }
            for p in d
                .ports
                .iter()
                .filter(|p| p.direction == Direction::Input && p.required)
            {
                let ep = Endpoint {
                    component: c.parsed.name.value.clone(),
                    port: p.name.clone(),
                };
                if !connected.contains(&ep) {
                    self.report.error(
                        c.parsed.name.offset,
                        format!(
                            "component '{}' (type '{}'): required input '{}' is not connected",
                            ep.component, d.type_name, p.name
                        ),
                    );
                }
            }
        }
    }
}

/// " (ports: 'a', 'b')" or nothing.
fn list(names: &[&str]) -> String {
    if names.is_empty() {
        " (it has no such ports)".into()
    } else {
        let quoted: Vec<String> = names.iter().map(|n| format!("'{n}'")).collect();
        format!(" (ports: {})", quoted.join(", "))
    }
}

fn type_text(t: &TypeInfo) -> String {
    format!("{} ({} B, align {})", t.name, t.size, t.align)
}

/// A payload type with everything that must match: kind, names, sizes and alignments.
pub fn payload_text(p: &PayloadType) -> String {
    match p {
        PayloadType::Fixed(t) => format!("fixed {}", type_text(t)),
        PayloadType::Slice { header, element } => {
            format!("slice {} + [{}]", type_text(header), type_text(element))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert!(check_name("a").is_ok());
        assert!(check_name(&"a".repeat(32)).is_ok());
        assert!(check_name(&"a".repeat(33)).unwrap_err().contains("33"));
        assert!(check_name("a.b").unwrap_err().contains("'.'"));
        assert!(check_name("ä").unwrap_err().contains("'ä'"));
        assert!(check_name("-ok").is_ok());
    }

    #[test]
    fn payload_texts_show_kind_sizes_and_alignment() {
        let t = TypeInfo {
            name: "kiste::Tick".into(),
            size: 24,
            align: 8,
        };
        assert_eq!(
            payload_text(&PayloadType::Fixed(t.clone())),
            "fixed kiste::Tick (24 B, align 8)"
        );
        let s = PayloadType::Slice {
            header: t.clone(),
            element: TypeInfo {
                name: "kiste::PointXYZ".into(),
                size: 12,
                align: 4,
            },
        };
        assert_eq!(
            payload_text(&s),
            "slice kiste::Tick (24 B, align 8) + [kiste::PointXYZ (12 B, align 4)]"
        );
    }
}
