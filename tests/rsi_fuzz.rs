//! The `rsi-driver` component as a deployed process, fed 100,000 fuzzed and malformed
//! datagrams over loopback UDP (from the robot's address and from a foreign one): it must not
//! crash, must answer every valid frame with its IPOC, and must count every other datagram —
//! exactly as the protocol library's driver state machine, run beside it as an oracle, says.

mod common;
mod rsi_support;

use std::net::{SocketAddr, UdpSocket};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use common::Sandbox;
use kiste_rsi_driver::{
    DatagramOutcome, DriverConfig, ParseErrorKind, RECEIVE_CAPACITY, RsiDriver, SenElements,
    SenParser,
};
use rsi_support::{
    FUZZ_KINDS, Fuzz, Rng, count_after, free_udp_port, fuzzed, link_summary, sent, valid_rob,
};

const DATAGRAMS: usize = 100_000;
/// At most this many datagrams without an answer before a valid frame is sent (flow control:
/// the answer proves every earlier datagram was processed, so none is lost in socket buffers).
const MAX_UNANSWERED: usize = 12;

/// A `kiste deploy` started by the test; stopped (SIGTERM, then SIGKILL) if the test ends early.
struct Deployment(Child);

impl Deployment {
    fn wait(mut self, timeout: Duration) -> Output {
        let end = Instant::now() + timeout;
        while self.0.try_wait().ok().flatten().is_none() {
            assert!(
                Instant::now() < end,
                "deployment did not end in {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let child = std::mem::replace(&mut self.0, dummy_child());
        child.wait_with_output().expect("deployment output")
    }
}

/// An already finished child to leave behind in a consumed [`Deployment`].
fn dummy_child() -> Child {
    let mut c = std::process::Command::new("true")
        .spawn()
        .expect("spawn true");
    let _ = c.wait();
    c
}

impl Drop for Deployment {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            // SAFETY: signalling our own child process.
            unsafe { libc::kill(self.0.id() as libc::pid_t, libc::SIGTERM) };
            let end = Instant::now() + Duration::from_secs(10);
            while Instant::now() < end && self.0.try_wait().ok().flatten().is_none() {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

fn deployment(port: u16) -> String {
    format!(
        r#"(
    name: "rsi-fuzz",
    components: {{
        "rsi": (
            type: "rsi-driver",
            activity: FreeRunning(),
            config: (
                rsi: (listen_address: "127.0.0.1", listen_port: {port}, robot_address: "127.0.0.1",
                      receive_timeout: 0.02),
                session_timeout: 60.0,
            ),
        ),
    }},
    connections: [],
)"#
    )
}

#[test]
fn deployed_driver_survives_fuzzing_answers_valid_frames_and_counts_every_bad_one() {
    let sb = Sandbox::new("rsi-fuzz");
    let port = free_udp_port();
    let file = sb.file("rsi-fuzz.ron", &deployment(port));
    let report_path = sb.dir.join("rsi-fuzz.json");
    // Info logs, for the driver's link summary at stop.
    let deployment = Deployment(
        sb.kiste()
            .env("RUST_LOG", "info")
            .arg("deploy")
            .arg(&file)
            .args(["--duration", "600s", "--report"])
            .arg(&report_path)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn kiste deploy"),
    );
    let driver: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
    let stranger = UdpSocket::bind("127.0.0.2:0").unwrap();
    robot
        .set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    let robot_addr = robot.local_addr().unwrap();
    let stranger_addr = stranger.local_addr().unwrap();

    // The oracle: the library's state machine, configured like the component.
    let config = DriverConfig::new("127.0.0.1".parse().unwrap());
    let mut oracle = RsiDriver::new(&config).unwrap();
    let sen = SenParser::new(&SenElements::default());
    let mut rng = Rng(0x000F_0CCA_CC1A);
    let actual = [10.0, -80.0, 85.0, 5.0, 60.0, -20.0];
    let mut buf = [0u8; 2048];

    // Open the session: valid frames until the driver is up and answers; then drain, so
    // that every frame it received has been answered and its newest IPOC is ours.
    let mut newest = 5_000u64;
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut warmup_answers = 0u64;
    while warmup_answers == 0 {
        assert!(Instant::now() < deadline, "the driver never answered");
        newest += 12;
        let d = valid_rob(&mut rng, newest, actual, 0);
        robot.send_to(&d, driver).unwrap();
        while let Ok((n, _)) = robot.recv_from(&mut buf) {
            let reply = sen.parse(&buf[..n]).expect("answer parses");
            assert!(reply.ipoc <= newest);
            warmup_answers += 1;
        }
    }
    robot
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    // The oracle's session starts at the newest warm-up frame.
    let first = valid_rob(&mut rng, newest, actual, 0);
    assert!(matches!(
        oracle.handle_datagram(robot_addr, &first),
        DatagramOutcome::Frame { .. }
    ));

    let mut per_kind = [0usize; FUZZ_KINDS.len()];
    let mut unanswered = 0usize;
    let mut answers = 0u64;
    for n in 0..DATAGRAMS {
        let kind = if unanswered >= MAX_UNANSWERED {
            Fuzz::Valid
        } else {
            FUZZ_KINDS[rng.index(FUZZ_KINDS.len())]
        };
        per_kind[FUZZ_KINDS.iter().position(|k| *k == kind).unwrap()] += 1;
        let f = fuzzed(&mut rng, kind, newest, actual);
        let from = if f.foreign { stranger_addr } else { robot_addr };
        // The kernel hands the driver at most its receive buffer.
        let seen = &f.bytes[..f.bytes.len().min(RECEIVE_CAPACITY)];
        let expected = oracle.handle_datagram(from, seen);
        let socket = if f.foreign { &stranger } else { &robot };
        socket.send_to(&f.bytes, driver).unwrap();
        match expected {
            DatagramOutcome::Frame { ipoc, .. } => {
                newest = ipoc;
                let (len, src) = robot.recv_from(&mut buf).unwrap_or_else(|e| {
                    panic!("datagram {n} ({kind:?}): no answer to IPOC {ipoc}: {e}")
                });
                assert_eq!(src, driver);
                let reply = sen
                    .parse(&buf[..len])
                    .unwrap_or_else(|e| panic!("datagram {n}: answer does not parse: {e}"));
                assert_eq!(reply.ipoc, ipoc, "datagram {n} ({kind:?})");
                // Nothing is connected to `setpoint`: the driver holds the start position.
                assert!(reply.correction_deg.iter().all(|c| c.abs() < 1e-9));
                answers += 1;
                unanswered = 0;
            }
            _ => unanswered += 1,
        }
    }
    // A last valid frame: everything before it has been handled.
    newest += 12;
    let last = valid_rob(&mut rng, newest, actual, 0);
    assert!(matches!(
        oracle.handle_datagram(robot_addr, &last),
        DatagramOutcome::Frame { .. }
    ));
    robot.send_to(&last, driver).unwrap();
    let (len, _) = robot.recv_from(&mut buf).expect("final answer");
    assert_eq!(sen.parse(&buf[..len]).unwrap().ipoc, newest);
    answers += 1;
    // No datagram is answered that should not be.
    robot
        .set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    assert!(robot.recv_from(&mut buf).is_err(), "an unexpected answer");

    let stop = sb.run(&["stop", "rsi-fuzz"]);
    assert!(
        stop.status.success(),
        "{}",
        String::from_utf8_lossy(&stop.stderr)
    );
    let out = deployment.wait(Duration::from_secs(60));
    assert!(
        out.status.success(),
        "deployment failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_path).unwrap()).unwrap();
    let rsi = &report["components"]["rsi"];
    assert_eq!(rsi["restarts"], 0, "{rsi:#}");
    assert_eq!(rsi["exit_code"], 0, "{rsi:#}");

    let c = *oracle.counters();
    // Every kind was sent, and the oracle saw every outcome class.
    assert!(per_kind.iter().all(|&k| k > 1000), "{per_kind:?}");
    assert!(c.frames > 10_000 && c.dropped_foreign > 1000 && c.ignored_stale > 1000);
    for kind in [
        ParseErrorKind::Truncated,
        ParseErrorKind::NotUtf8,
        ParseErrorKind::Syntax,
        ParseErrorKind::WrongRoot,
        ParseErrorKind::Duplicate,
        ParseErrorKind::MissingIpoc,
        ParseErrorKind::NotFinite,
        ParseErrorKind::OutOfRange,
    ] {
        assert!(c.malformed.get(kind) > 100, "{kind:?}: {c:?}");
    }
    // The component answered exactly the valid frames and counted every other datagram.
    assert_eq!(
        answers + 1,
        c.frames,
        "the oracle also counted the first frame"
    );
    assert_eq!(sent(&report, "rsi", "state"), c.frames - 1 + warmup_answers);
    assert_eq!(sent(&report, "rsi", "malformed"), c.malformed.total());
    assert_eq!(sent(&report, "rsi", "foreign"), c.dropped_foreign);
    assert_eq!(sent(&report, "rsi", "stale"), c.ignored_stale);
    assert_eq!(sent(&report, "rsi", "setpoint_faults"), 0);

    // The summary the driver logs when it stops has the same counts, malformed ones by kind.
    let line = link_summary(&sb.run_dir("rsi-fuzz"));
    let line = line.as_str();
    assert_eq!(
        count_after(line, "malformed"),
        Some(c.malformed.total()),
        "{line}"
    );
    assert_eq!(
        count_after(line, "foreign"),
        Some(c.dropped_foreign),
        "{line}"
    );
    for kind in ParseErrorKind::ALL {
        let n = c.malformed.get(kind);
        if n > 0 {
            assert_eq!(
                count_after(line, kind.name()),
                Some(n),
                "{kind:?} in {line}"
            );
        }
    }
    assert_eq!(
        report["shm_left"].as_array().map(Vec::len),
        Some(0),
        "{report:#}"
    );
}
