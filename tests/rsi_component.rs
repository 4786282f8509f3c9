//! The `rsi-driver` component in-process (ports in describe mode, real UDP socket on
//! loopback), driven in lockstep by a fake robot on a 4 ms schedule: it follows a smooth
//! set-point stream, brakes on its own ramp when the stream stops, refuses a jump, counts bad
//! datagrams — and its `update` allocates nothing (a counting allocator on this thread).

mod rsi_support;

use std::net::UdpSocket;
use std::time::Duration;

use kiste_interfaces::JointSetpoint;
use kiste_realtime::alloc_count::{CountingAllocator, thread_allocations};
use kiste_realtime::time::{monotonic_ns, sleep_until_ns};
use kiste_realtime::{Component, Context, Ports};
use kiste_rsi_driver::component::shaper::ShaperMode;
use kiste_rsi_driver::component::{RsiComponentConfig, RsiDriverComponent};
use kiste_rsi_driver::{DigitalOutput, SenElements, SenParser};
use rsi_support::{Rng, valid_rob_at};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

const CYCLE_NS: u64 = 4_000_000;

/// The robot's position in degrees after the A1 correction `a1` (radians) was applied.
fn commanded_deg(start_deg: &[f64; 6], a1: Option<&f64>) -> [f64; 6] {
    let mut q = *start_deg;
    q[0] += a1.map_or(0.0, |c| c.to_degrees());
    q
}

/// Axis A1 of the set-point stream: a smooth 0.3 rad cosine step over 1.2 s from `start`.
fn stream(start: f64, t: f64) -> (f64, f64, f64) {
    let (amp, dur) = (0.3, 1.2);
    let w = std::f64::consts::PI / dur;
    if t <= 0.0 {
        (start, 0.0, 0.0)
    } else if t >= dur {
        (start + amp, 0.0, 0.0)
    } else {
        let p = start + amp * (1.0 - (w * t).cos()) / 2.0;
        let v = amp * w * (w * t).sin() / 2.0;
        let a = amp * w * w * (w * t).cos() / 2.0;
        (p, v, a)
    }
}

#[test]
fn follows_brakes_refuses_and_allocates_nothing_per_datagram() {
    let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
    robot
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let stranger = UdpSocket::bind("127.0.0.2:0").unwrap();
    let mut config: RsiComponentConfig = ron::from_str(
        r#"(rsi: (listen_address: "127.0.0.1", listen_port: 0, robot_address: "127.0.0.1",
                  receive_timeout: 0.05,
                  sen: (digital_output: Some((element: "DiO", vacuum_bit: 3)))),
            cycle: 0.004, lookahead: 0.002, setpoint_timeout: 0.02)"#,
    )
    .unwrap();
    config.brake_deceleration = [1.5; 6];
    RsiDriverComponent::check_config(&config).unwrap();
    let mut ports = Ports::describe();
    let brake_jerk = config.brake_jerk[0];
    let mut driver = RsiDriverComponent::new(&mut ports, config).unwrap();
    let mut cx = Context {
        deployment: "test".into(),
        instance: "rsi".into(),
        incarnation: 0,
        cycle: 0,
        now_ns: monotonic_ns(),
        period: None,
    };
    driver.configure(&cx).unwrap();
    driver.start(&cx).unwrap();
    let to = driver.local_addr().unwrap();
    let sen = SenParser::new(&SenElements {
        digital_output: Some(DigitalOutput {
            element: "DiO".into(),
            vacuum_bit: 3,
        }),
        ..SenElements::default()
    });
    let mut rng = Rng(77);
    let start_deg = [20.0, -60.0, 70.0, 0.0, 45.0, 10.0];
    let start = start_deg.map(f64::to_radians);
    let mut buf = [0u8; 2048];
    let mut corrections: Vec<f64> = Vec::new();
    let mut modes = Vec::new();
    // The motion starts 0.2 s in; the stream stops in the middle of it, at full speed.
    let stream_start = monotonic_ns() + 200_000_000;
    let stream_end = stream_start + 600_000_000;
    let mut next = monotonic_ns() + CYCLE_NS;
    let mut measured_allocs = 0u64;
    let cycles = 900u64;
    for k in 0..cycles {
        sleep_until_ns(next);
        next += CYCLE_NS;
        let now = monotonic_ns();
        // The generator's set-point for this moment (outside the measured section).
        let mut sp = JointSetpoint {
            stamp_ns: now,
            position: start,
            ..JointSetpoint::default()
        };
        let (p, v, a) = stream(start[0], (now as f64 - stream_start as f64) * 1e-9);
        sp.position[0] = p;
        sp.velocity[0] = v;
        sp.acceleration[0] = a;
        // A perfect robot: it is where it was sent last cycle, and reports that as commanded.
        let at = commanded_deg(&start_deg, corrections.last());
        let rob = valid_rob_at(&mut rng, 100_000 + 4 * k, at, at);
        // Every 10th cycle, a malformed datagram and a foreign one first.
        let junk = k % 10 == 5;
        if junk {
            robot
                .send_to(b"<Rob><AIPos A1=\"NaN\"/></Rob>", to)
                .unwrap();
            stranger.send_to(&rob, to).unwrap();
        }
        robot.send_to(&rob, to).unwrap();
        let before = thread_allocations();
        if now < stream_end {
            driver.offer_setpoint(&sp);
        }
        // The vacuum goes on for cycles 300..600.
        driver.command_vacuum((300..600).contains(&k));
        if junk {
            cx.now_ns = monotonic_ns();
            driver.update(&cx).unwrap();
            driver.update(&cx).unwrap();
        }
        cx.now_ns = monotonic_ns();
        driver.update(&cx).unwrap();
        let used = thread_allocations() - before;
        if k >= 5 {
            measured_allocs += used;
        }
        let (n, _) = robot.recv_from(&mut buf).expect("an answer to every frame");
        let reply = sen.parse(&buf[..n]).unwrap();
        assert_eq!(reply.ipoc, 100_000 + 4 * k);
        corrections.push(reply.correction_deg[0].to_radians());
        let vacuum_word = if (300..600).contains(&k) { 8 } else { 0 };
        assert_eq!(reply.digital_output, Some(vacuum_word), "cycle {k}");
        modes.push(driver.link_status().mode());
        assert!(reply.correction_deg[1..].iter().all(|c| c.abs() < 1e-3));
    }
    assert_eq!(measured_allocs, 0, "update() allocated");

    let status = *driver.link_status();
    assert_eq!(status.frames, cycles);
    assert_eq!(status.replies_sent, cycles);
    assert_eq!(status.malformed, cycles / 10);
    assert_eq!(status.dropped_foreign, cycles / 10);
    assert_eq!(
        status.malformed_by_kind[kiste_rsi_driver::ParseErrorKind::NotFinite.index()],
        cycles / 10
    );
    // It tracked the stream, lost it once mid-motion, braked on its ramp and stopped.
    assert!(modes.contains(&ShaperMode::Tracking));
    assert!(modes.contains(&ShaperMode::Braking));
    assert_eq!(*modes.last().unwrap(), ShaperMode::Stopped, "{modes:?}");
    assert_eq!(status.setpoint_losses, 1);
    assert_eq!(status.rejected_setpoints, 0);
    // The ramp: a jerk-limited stop from the last tracked velocity v (the robot's cycles,
    // counted by IPOC, not wall time) — the deceleration builds up to D = 1.5 rad/s² at the
    // jerk J = brake_jerk, holds, and is released to reach rest: v²/2D + v·D/2J further on.
    // The corrections carry 4 decimals of a degree (the velocity read back from them is known
    // to ±4e-4 rad/s), and the ramp, stepped per robot cycle, releases its deceleration on a
    // discrete curve: up to one cycle's travel off the continuous profile.
    let dt = CYCLE_NS as f64 * 1e-9;
    let b = modes
        .iter()
        .position(|m| *m == ShaperMode::Braking)
        .unwrap();
    let v = (corrections[b - 1] - corrections[b - 2]) / dt;
    assert!(v > 0.05, "the stream stopped while moving ({v} rad/s)");
    let (d, j) = (1.5, brake_jerk);
    assert!(v > d * d / j, "the ramp reaches its full deceleration");
    let expected = corrections[b - 1] + v * v / (2.0 * d) + v * d / (2.0 * j);
    let tolerance = v * dt + 5e-4;
    let held = *corrections.last().unwrap();
    assert!(
        (held - expected).abs() < tolerance,
        "held at {held}, ramp ends at {expected} ± {tolerance}"
    );
    assert!(
        corrections.iter().all(|c| *c <= held + 1e-9),
        "no overshoot"
    );
    // The corrections the robot received are smooth: bounded second differences (the stream's
    // own acceleration is at most 0.3·(π/1.2)²/2 ≈ 10 rad/s²; braking is 1.5 rad/s²).
    for (i, w) in corrections.windows(3).enumerate() {
        let acc = (w[2] - 2.0 * w[1] + w[0]) / (dt * dt);
        assert!(acc.abs() < 12.0, "cycle {i}: acceleration {acc} rad/s²");
    }
    // At rest after braking: constant corrections.
    let tail = &corrections[corrections.len() - 20..];
    assert!(tail.iter().all(|c| (c - tail[0]).abs() < 1e-6));

    // A set-point far away from the held position is refused, not followed.
    let before = driver.link_status().rejected_setpoints;
    let mut far = JointSetpoint {
        stamp_ns: monotonic_ns(),
        position: start,
        ..JointSetpoint::default()
    };
    far.position[0] = start[0] + held + 0.1;
    driver.offer_setpoint(&far);
    let at = commanded_deg(&start_deg, corrections.last());
    let rob = valid_rob_at(&mut rng, 100_000 + 4 * cycles, at, at);
    robot.send_to(&rob, to).unwrap();
    cx.now_ns = monotonic_ns();
    driver.update(&cx).unwrap();
    let (n, _) = robot.recv_from(&mut buf).unwrap();
    let reply = sen.parse(&buf[..n]).unwrap();
    assert!((reply.correction_deg[0].to_radians() - held).abs() < 1e-6);
    assert_eq!(driver.link_status().rejected_setpoints, before + 1);
    driver.stop(&cx);
    driver.cleanup(&cx);
    assert!(
        thread_allocations() > 1000,
        "the counting allocator counts (the test itself allocates)"
    );
}
