//! Integration tests that deploy real processes: end-to-end data flow, restart after
//! `kill -9` with stale-resource cleanup, two deployments side by side, refusal handling,
//! external executables, and a clean `/dev/shm` after stop.

mod common;

use std::time::Duration;

use common::{Sandbox, port_count, processes_mentioning, shm_files};

fn pipeline(name: &str, relay_restart: &str) -> String {
    format!(
        r#"(
    name: "{name}",
    components: {{
        "source": (type: "ticker", activity: Periodic(period_ms: 5)),
        "relay":  (type: "relay", config: (gain: 2.0), restart: {relay_restart}),
        "sink":   (type: "tick-sink"),
        "cloud":  (type: "cloud-source", config: (points: 20000), activity: Periodic(period_ms: 50)),
        "clouds": (type: "cloud-sink"),
    }},
    connections: [
        (from: "source.tick",  to: "relay.input", policy: Buffer(64)),
        (from: "relay.output", to: "sink.input",  policy: Buffer(64)),
        (from: "cloud.cloud",  to: "clouds.cloud", policy: Data),
    ],
)"#
    )
}

fn report(sb: &Sandbox, name: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(sb.dir.join(format!("{name}.json"))).expect("report");
    serde_json::from_str(&text).unwrap()
}

#[test]
fn pipeline_passes_data_end_to_end_and_cleans_up() {
    let sb = Sandbox::new("e2e");
    let file = sb.file("e2e.ron", &pipeline("e2e", "Never"));
    let report_path = sb.dir.join("e2e.json");
    let out = sb.run(&[
        "deploy",
        file.to_str().unwrap(),
        "--duration",
        "3s",
        "--report",
        report_path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "deploy failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = report(&sb, "e2e");
    assert_eq!(r["deployment"], "e2e");
    let sent = port_count(&r, "source", "tick", "sent");
    let relayed = port_count(&r, "relay", "output", "sent");
    let received = port_count(&r, "sink", "input", "received");
    assert!(sent > 100, "source sent only {sent}");
    assert!(received > 100, "sink received only {received}");
    assert!(
        relayed + 5 >= sent && received + 5 >= relayed,
        "{sent} → {relayed} → {received}"
    );
    assert_eq!(
        port_count(&r, "sink", "input", "dropped"),
        0,
        "Buffer(64) lost samples"
    );
    assert!(port_count(&r, "clouds", "cloud", "received") > 10);
    // the periodic source reports loop statistics
    let rt = &r["components"]["source"]["rt"];
    assert!(rt["cycles"].as_u64().unwrap() > 100, "{rt}");
    assert!(rt["wake_latency_us"]["p50"].as_f64().is_some());
    // the supervisor sampled every component's resident memory
    for c in ["source", "relay", "sink"] {
        let m = &r["components"][c]["memory"];
        assert!(m["max_kb"].as_u64().unwrap_or(0) > 100, "{c}: {m}");
        assert!(!m["samples"].as_array().unwrap().is_empty(), "{c}: {m}");
    }
    // nothing left behind
    assert_eq!(
        r["shm_left"].as_array().unwrap().len(),
        0,
        "{}",
        r["shm_left"]
    );
    assert!(
        shm_files("ks_e2e_").is_empty(),
        "{:?}",
        shm_files("ks_e2e_")
    );
    // only the logs stay in the run directory
    let left: Vec<_> = std::fs::read_dir(sb.run_dir("e2e"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, vec!["logs".to_string()], "{left:?}");
    assert!(sb.run_dir("e2e").join("logs").join("relay.log").exists());
    assert!(processes_mentioning(sb.dir.to_str().unwrap()).is_empty());
}

#[test]
fn killed_component_is_restarted_and_data_flows_again() {
    let mut sb = Sandbox::new("restart");
    let file = sb.file("restart.ron", &pipeline("restart", "OnFailure(max: 3)"));
    let report_path = sb.dir.join("restart.json");
    let d = sb.deploy_bg(&file, &["--report", report_path.to_str().unwrap()]);
    let before = sb.wait_status(
        "restart",
        Duration::from_secs(30),
        "pipeline running",
        |s| port_count(s, "sink", "input", "received") > 50,
    );
    let pid = before["components"]["relay"]["pid"].as_u64().unwrap() as i32;
    // SAFETY: killing the relay process of our own deployment.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let after = sb.wait_status("restart", Duration::from_secs(30), "relay restarted", |s| {
        s["components"]["relay"]["restarts"].as_u64() == Some(1)
            && s["components"]["relay"]["state"] == "running"
            && s["components"]["relay"]["pid"].as_u64() != Some(pid as u64)
    });
    // the new relay forwards again: the sink keeps receiving
    let received_after_restart = port_count(&after, "sink", "input", "received");
    sb.wait_status(
        "restart",
        Duration::from_secs(30),
        "data after restart",
        |s| {
            port_count(s, "sink", "input", "received") > received_after_restart + 50
                && port_count(s, "relay", "output", "sent") > 50
        },
    );
    // the dead relay's iceoryx2 node was removed before the restart
    let info: serde_json::Value = {
        let out = sb.run(&["status", "restart", "--json"]);
        serde_json::from_slice(&out.stdout).unwrap()
    };
    assert!(info["restart"].is_object());
    assert_eq!(
        dead_nodes(&sb, "restart"),
        0,
        "stale nodes left after restart"
    );
    let out = sb.run(&["stop", "restart"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = sb.wait(d, Duration::from_secs(30));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = report(&sb, "restart");
    assert_eq!(r["components"]["relay"]["restarts"], 1);
    assert_eq!(r["shm_left"].as_array().unwrap().len(), 0);
    assert!(shm_files("ks_restart_").is_empty());
}

/// Counts dead iceoryx2 nodes in a running deployment's domain.
fn dead_nodes(sb: &Sandbox, name: &str) -> usize {
    use iceoryx2::prelude::*;
    let text = std::fs::read_to_string(sb.run_dir(name).join("deployer.ron")).unwrap();
    let info: kiste_deployer::rundir::RunInfo = ron::from_str(&text).unwrap();
    let config = kiste_realtime::runner::domain_config(&info.domain).unwrap();
    let mut dead = 0;
    Node::<ipc::Service>::list(&config, |state| {
        if let NodeState::Dead(_) = state {
            dead += 1;
        }
        CallbackProgression::Continue
    })
    .unwrap();
    dead
}

#[test]
fn two_deployments_with_the_same_component_names_do_not_interfere() {
    let mut sb = Sandbox::new("twins");
    let a = sb.file("a.ron", &pipeline("twin-a", "Never"));
    let b = sb.file("b.ron", &pipeline("twin-b", "Never"));
    let ra = sb.dir.join("twin-a.json");
    let rb = sb.dir.join("twin-b.json");
    let da = sb.deploy_bg(&a, &["--duration", "4s", "--report", ra.to_str().unwrap()]);
    let db = sb.deploy_bg(&b, &["--duration", "4s", "--report", rb.to_str().unwrap()]);
    assert_eq!((da, db), (0, 1));
    let oa = sb.wait(0, Duration::from_secs(60));
    let ob = sb.wait(0, Duration::from_secs(60));
    assert!(
        oa.status.success(),
        "{}",
        String::from_utf8_lossy(&oa.stderr)
    );
    assert!(
        ob.status.success(),
        "{}",
        String::from_utf8_lossy(&ob.stderr)
    );
    for name in ["twin-a", "twin-b"] {
        let r = report(&sb, name);
        let sent = port_count(&r, "source", "tick", "sent");
        let received = port_count(&r, "sink", "input", "received");
        // Each sink saw exactly its own source's samples: a cross-talk would double them.
        assert!(
            received > 100 && received <= sent,
            "{name}: sent {sent}, received {received}"
        );
        assert_eq!(port_count(&r, "sink", "input", "dropped"), 0);
        assert!(shm_files(&format!("ks_{name}_")).is_empty());
    }
}

#[test]
fn a_refused_configure_stops_everything_and_names_the_component() {
    let sb = Sandbox::new("refuse");
    let file = sb.file(
        "refuse.ron",
        r#"(
    name: "refuse",
    components: {
        "source": (type: "ticker"),
        "picky":  (type: "tick-sink", config: (refuse_configure: true)),
    },
    connections: [ (from: "source.tick", to: "picky.input", policy: Data) ],
)"#,
    );
    let out = sb.run(&["deploy", file.to_str().unwrap(), "--duration", "10s"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("picky") && err.contains("refus"), "{err}");
    assert!(processes_mentioning(sb.dir.to_str().unwrap()).is_empty());
    assert!(shm_files("ks_refuse_").is_empty());
}

#[test]
fn an_external_executable_component_is_deployed_like_a_builtin() {
    let sb = Sandbox::new("external");
    let exe = common::external_ticker();
    let file = sb.file(
        "external.ron",
        &format!(
            r#"(
    name: "external",
    components: {{
        "square": (type: "square-wave", executable: "{}", config: (high: 3.0, half_period: 5),
                   activity: Periodic(period_ms: 5)),
        "sink":   (type: "tick-sink"),
    }},
    connections: [ (from: "square.tick", to: "sink.input", policy: Buffer(32)) ],
)"#,
            exe.display()
        ),
    );
    let out = sb.run(&["validate", file.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report_path = sb.dir.join("external.json");
    let out = sb.run(&[
        "deploy",
        file.to_str().unwrap(),
        "--duration",
        "2s",
        "--report",
        report_path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = report(&sb, "external");
    assert_eq!(r["components"]["square"]["type"], "square-wave");
    assert!(port_count(&r, "sink", "input", "received") > 50);
}

#[test]
fn stop_command_stops_a_running_deployment_in_order() {
    let mut sb = Sandbox::new("stopcmd");
    let file = sb.file("s.ron", &pipeline("stopcmd", "Never"));
    let d = sb.deploy_bg(&file, &[]);
    sb.wait_status("stopcmd", Duration::from_secs(30), "running", |s| {
        port_count(s, "sink", "input", "received") > 10
    });
    let table = sb.run(&["status", "stopcmd"]);
    let table = String::from_utf8_lossy(&table.stdout);
    assert!(
        table.contains("relay") && table.contains("running"),
        "{table}"
    );
    let out = sb.run(&["stop", "stopcmd"]);
    assert!(out.status.success());
    let out = sb.wait(d, Duration::from_secs(30));
    assert!(out.status.success());
    let log = String::from_utf8_lossy(&out.stderr);
    // every component's output is tagged with its instance name
    assert!(log.contains("deployer |"), "{log}");
    assert!(shm_files("ks_stopcmd_").is_empty());
    assert!(processes_mentioning(sb.dir.to_str().unwrap()).is_empty());
    let out = sb.run(&["status", "stopcmd"]);
    assert!(
        !out.status.success(),
        "status of a stopped deployment must fail"
    );
}

#[test]
fn echo_prints_fixed_and_slice_messages_of_a_running_deployment() {
    let mut sb = Sandbox::new("echo");
    let file = sb.file("echo.ron", &pipeline("echo", "Never"));
    let d = sb.deploy_bg(&file, &[]);
    sb.wait_status("echo", Duration::from_secs(30), "running", |s| {
        port_count(s, "sink", "input", "received") > 10
    });
    let out = sb.run(&["echo", "echo", "relay.output", "--count", "5"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().count(), 5, "{text}");
    assert!(
        text.lines()
            .all(|l| l.contains("Tick") && l.contains("value")),
        "{text}"
    );
    let out = sb.run(&["echo", "echo", "cloud.cloud", "--count", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.lines()
            .all(|l| l.contains("len=20000") && l.contains("finite=20000")),
        "{text}"
    );
    // an input cannot be echoed, an unknown port is named
    let out = sb.run(&["echo", "echo", "relay.input", "--count", "1"]);
    assert!(!out.status.success());
    let out = sb.run(&["echo", "echo", "relay.nope", "--count", "1"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("no port 'nope'"));
    let out = sb.run(&["stop", "echo"]);
    assert!(out.status.success());
    sb.wait(d, Duration::from_secs(30));
}

#[test]
fn swap_replaces_one_component_at_run_time_and_reports_the_consumer_gap() {
    let mut sb = Sandbox::new("swap");
    let exe = common::external_ticker();
    let file = sb.file("swap.ron", &pipeline("swap", "Never"));
    let d = sb.deploy_bg(&file, &[]);
    let before = sb.wait_status("swap", Duration::from_secs(30), "running", |s| {
        port_count(s, "sink", "input", "received") > 20
    });
    let relay_pid = before["components"]["relay"]["pid"].as_u64();
    // an incompatible type is refused and nothing changes
    let out = sb.run(&["swap", "swap", "source", "--type", "cloud-source"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no output 'tick'"), "{err}");
    // a compatible one replaces the source; relay and sink keep running
    let cfg = sb.file("square.ron", "(high: 5.0, half_period: 3)");
    let out = sb.run(&[
        "swap",
        "swap",
        "source",
        "--type",
        "square-wave",
        "--executable",
        exe.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
    ]);
    let msg = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        msg.contains("swapped 'source' from 'ticker' to 'square-wave'"),
        "{msg}"
    );
    assert!(msg.contains("'relay.input' longest gap"), "{msg}");
    let after = sb.wait_status(
        "swap",
        Duration::from_secs(30),
        "data from the new source",
        |s| {
            port_count(s, "sink", "input", "received")
                > port_count(&before, "sink", "input", "received") + 50
        },
    );
    assert_eq!(
        after["components"]["relay"]["pid"].as_u64(),
        relay_pid,
        "relay was restarted"
    );
    assert_eq!(after["components"]["source"]["state"], "running");
    let table = String::from_utf8_lossy(&sb.run(&["status", "swap"]).stdout).to_string();
    assert!(table.contains("square-wave"), "{table}");
    assert!(sb.run(&["stop", "swap"]).status.success());
    sb.wait(d, Duration::from_secs(30));
    assert!(shm_files("ks_swap_").is_empty());
}

#[test]
fn chaos_kills_the_named_component_and_its_restart_policy_brings_it_back() {
    let sb = Sandbox::new("chaos1");
    let file = sb.file("chaos1.ron", &pipeline("chaos1", "OnFailure(max: 3)"));
    // a name the deployment does not have is refused before anything starts
    let out = sb.run(&["deploy", file.to_str().unwrap(), "--chaos", "nope@1s"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no component 'nope'"), "{err}");
    let report_path = sb.dir.join("chaos1.json");
    let out = sb.run(&[
        "deploy",
        file.to_str().unwrap(),
        "--duration",
        "5s",
        "--chaos",
        "relay@1s",
        "--report",
        report_path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = report(&sb, "chaos1");
    let kills = r["chaos"].as_array().expect("chaos section");
    assert_eq!(kills.len(), 1, "{kills:?}");
    assert_eq!(kills[0]["component"], "relay");
    assert_eq!(kills[0]["killed"], true);
    assert!(
        kills[0]["t_s"].as_f64().unwrap() >= 1.0,
        "not before its time: {kills:?}"
    );
    assert_eq!(
        r["components"]["relay"]["restarts"], 1,
        "{}",
        r["components"]["relay"]
    );
    assert_eq!(r["components"]["relay"]["state"], "running");
    // data flowed again through the restarted relay
    assert!(port_count(&r, "relay", "output", "sent") > 100);
    assert_eq!(r["components"]["source"]["restarts"], 0);
    assert!(shm_files("ks_chaos1_").is_empty());
}
