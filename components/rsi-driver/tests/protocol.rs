//! Protocol properties: element/attribute order independence, unknown elements, configured
//! names, the short first frame, reply formatting round-trips, and the UDP loop on loopback.

mod common;

use common::{Rng, WireFrame, element_strings};
use kiste_rsi_driver::{
    DatagramOutcome, DigitalOutput, DriverConfig, DriverSocket, Received, RobElements, RobFrame,
    RobParser, RobWriter, RsiDriver, SenElements, SenParser,
};
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

fn permutations(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![vec![]];
    }
    let mut out = Vec::new();
    for p in permutations(n - 1) {
        for i in 0..=p.len() {
            let mut q = p.clone();
            q.insert(i, n - 1);
            out.push(q);
        }
    }
    out
}

fn close(a: &[f64; 6], b: &[f64; 6], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn every_element_order_gives_the_same_frame() {
    let parser = RobParser::new(&RobElements::default());
    let mut rng = Rng(42);
    let frame = WireFrame::random(&mut rng, 4_208_236);
    let (elements, actual_deg, setpoint_deg, cart) = element_strings(&mut rng, &frame);
    let mut reference: Option<RobFrame> = None;
    let perms = permutations(elements.len());
    assert!(perms.len() >= 120);
    for perm in perms {
        let body: String = perm.iter().map(|&i| elements[i].as_str()).collect();
        let datagram = format!("<Rob Type=\"KUKA\">{body}</Rob>");
        let parsed = parser
            .parse(datagram.as_bytes())
            .unwrap_or_else(|e| panic!("{datagram}: {e}"));
        match &reference {
            None => reference = Some(parsed),
            Some(r) => assert_eq!(&parsed, r, "{datagram}"),
        }
    }
    let r = reference.unwrap();
    assert_eq!(r.ipoc, 4_208_236);
    assert_eq!(r.delay, Some(frame.delay));
    assert!(close(&r.actual, &actual_deg.map(f64::to_radians), 1e-12));
    assert!(close(
        &r.setpoint.unwrap(),
        &setpoint_deg.map(f64::to_radians),
        1e-12
    ));
    let c = r.cartesian.unwrap();
    for i in 0..3 {
        assert!((c[i] - cart[i] * 1e-3).abs() < 1e-12);
        assert!((c[i + 3] - cart[i + 3].to_radians()).abs() < 1e-12);
    }
}

#[test]
fn attribute_order_and_quoting_do_not_matter() {
    let parser = RobParser::new(&RobElements::default());
    let mut rng = Rng(9);
    for _ in 0..500 {
        let frame = WireFrame::random(&mut rng, 77);
        let (d, a, s, _) = common::valid_rob(&mut rng, &frame);
        let parsed = parser.parse(&d).unwrap();
        assert!(close(&parsed.actual, &a.map(f64::to_radians), 1e-12));
        assert!(close(
            &parsed.setpoint.unwrap(),
            &s.map(f64::to_radians),
            1e-12
        ));
        assert_eq!(parsed.ipoc, 77);
    }
}

#[test]
fn unknown_elements_and_absurd_values_inside_them_are_ignored() {
    let parser = RobParser::new(&RobElements::default());
    let d = b"<?xml version=\"1.0\"?><!-- robot --><Rob Type=\"KUKA\" Extra=\"1\">\
        <RSol X=\"NaN\" A1=\"1e300\"/><Ext><AIPos A1=\"bogus\"/><IPOC>nonsense</IPOC></Ext>\
        <AIPos A1=\"1\" A2=\"2\" A3=\"3\" A4=\"4\" A5=\"5\" A6=\"6\" E1=\"garbage\"/>\
        <Digout o1=\"0\"/>text between<IPOC>12</IPOC><GearTorque>1 2 3</GearTorque></Rob>\n  ";
    let f = parser.parse(d).unwrap();
    assert_eq!(f.ipoc, 12);
    assert!(close(
        &f.actual,
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0].map(f64::to_radians),
        1e-12
    ));
}

#[test]
fn configured_names_are_used_on_both_sides() {
    let rob_names = RobElements {
        actual_axis: "AxisAct".into(),
        setpoint_axis: "AxisSet".into(),
        cartesian: "PosAct".into(),
        delay: "Late".into(),
        ipoc: "IPOC".into(),
        digital_input: None,
    };
    let mut config = DriverConfig::new("127.0.0.1".parse().unwrap());
    config.rob = rob_names.clone();
    config.sen = SenElements {
        sen_type: "KiSte".into(),
        correction: "AKorr".into(),
        digital_output: Some(DigitalOutput {
            element: "Digout".into(),
            vacuum_bit: 1,
        }),
    };
    let mut driver = RsiDriver::new(&config).unwrap();
    let frame = RobFrame {
        ipoc: 5,
        actual: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
        setpoint: Some([0.1; 6]),
        cartesian: Some([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]),
        delay: Some(2),
        digital_input: None,
    };
    let mut buf = [0u8; 1024];
    let n = RobWriter::new(&rob_names).write(&frame, &mut buf).unwrap();
    let text = std::str::from_utf8(&buf[..n]).unwrap();
    assert!(
        text.contains("<AxisAct ") && text.contains("<Late D=\"2\"/>"),
        "{text}"
    );
    // The default names do not find the actual axes in this datagram.
    assert!(
        RobParser::new(&RobElements::default())
            .parse(&buf[..n])
            .is_err()
    );

    let from: SocketAddr = "127.0.0.1:4000".parse().unwrap();
    assert!(matches!(
        driver.receive(from, &buf[..n]),
        DatagramOutcome::Frame { ipoc: 5, .. }
    ));
    assert_eq!(driver.latest_frame().unwrap().delay, Some(2));
    driver.set_vacuum(true);
    let mut target = frame.actual;
    target[2] += 0.1;
    driver.set_target(&target).unwrap();
    let reply = driver.compose_reply().unwrap().to_vec();
    let text = std::str::from_utf8(&reply).unwrap();
    assert!(text.starts_with("<Sen Type=\"KiSte\"><AKorr "), "{text}");
    assert!(text.contains("<Digout>2</Digout>"), "{text}");
    let sen = SenParser::new(&config.sen).parse(&reply).unwrap();
    assert_eq!(sen.ipoc, 5);
    assert_eq!(sen.digital_output, Some(2));
    assert!((sen.correction_deg[2] - 0.1f64.to_degrees()).abs() < 1e-4);
    assert!(
        sen.correction_deg
            .iter()
            .enumerate()
            .all(|(i, c)| i == 2 || c.abs() < 1e-4)
    );
    // A controller configured for another SENTYPE refuses the answer.
    assert!(
        SenParser::new(&SenElements::default())
            .parse(&reply)
            .is_err()
    );
}

#[test]
fn replies_round_trip_for_random_targets() {
    let robot: SocketAddr = "10.1.1.1:49152".parse().unwrap();
    let mut driver = RsiDriver::new(&DriverConfig::new(robot.ip())).unwrap();
    let sen = SenParser::new(&SenElements::default());
    let writer = RobWriter::new(&RobElements::default());
    let mut rng = Rng(3);
    let start = [0.3, -1.2, 1.1, -0.2, 0.9, 2.0];
    let mut buf = [0u8; 1024];
    for k in 0..2000u64 {
        let mut target = [0.0; 6];
        for (i, t) in target.iter_mut().enumerate() {
            *t = start[i] + rng.range(-3.0, 3.0);
        }
        driver.set_target(&target).unwrap();
        let n = writer
            .write(
                &RobFrame {
                    ipoc: 100 + 4 * k,
                    actual: start,
                    ..Default::default()
                },
                &mut buf,
            )
            .unwrap();
        assert!(matches!(
            driver.handle_datagram(robot, &buf[..n]),
            DatagramOutcome::Frame {
                ipoc_jump: false,
                ..
            }
        ));
        let reply = sen.parse(driver.reply().unwrap()).unwrap();
        assert_eq!(reply.ipoc, 100 + 4 * k);
        assert!(!reply.stop && reply.digital_output.is_none());
        let start_wire = driver.start_position().unwrap();
        for i in 0..6 {
            let applied = start_wire[i] + reply.correction_deg[i].to_radians();
            // 4 decimals of a degree: half a unit of the last place.
            assert!((applied - target[i]).abs() <= 0.5e-4f64.to_radians() + 1e-12);
        }
    }
}

#[test]
fn short_first_frame_then_normal_operation() {
    let robot: SocketAddr = "10.1.1.1:49152".parse().unwrap();
    let mut config = DriverConfig::new(robot.ip());
    config.short_frame_threshold = 100;
    let mut driver = RsiDriver::new(&config).unwrap();
    let short = b"<Rob Type=\"KUKA\"><IPOC>1</IPOC></Rob>";
    assert!(short.len() < 100);
    assert_eq!(
        driver.receive(robot, short),
        DatagramOutcome::SkippedShortFirst
    );
    let mut buf = [0u8; 1024];
    let n = RobWriter::new(&RobElements::default())
        .write(
            &RobFrame {
                ipoc: 13,
                ..Default::default()
            },
            &mut buf,
        )
        .unwrap();
    assert!(n >= 100);
    assert!(matches!(
        driver.receive(robot, &buf[..n]),
        DatagramOutcome::Frame { ipoc: 13, .. }
    ));
    // A foreign datagram first does not use up the robot's short-frame allowance.
    let mut other = RsiDriver::new(&config).unwrap();
    assert_eq!(
        other.receive("10.9.9.9:1".parse().unwrap(), short),
        DatagramOutcome::DroppedForeign
    );
    assert_eq!(
        other.receive(robot, short),
        DatagramOutcome::SkippedShortFirst
    );
}

#[test]
fn udp_loop_answers_the_robot_and_drops_strangers() {
    let robot_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    for s in [&robot_socket, &stranger] {
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    }
    let robot_addr = robot_socket.local_addr().unwrap();
    let mut config = DriverConfig::new(robot_addr.ip());
    config.robot_port = Some(robot_addr.port());
    config.listen_address = "127.0.0.1".parse().unwrap();
    config.listen_port = 0;
    config.receive_timeout = 0.02;
    let mut driver = RsiDriver::new(&config).unwrap();
    let mut socket = DriverSocket::bind(&config).unwrap();
    let driver_addr = socket.local_addr().unwrap();

    // Nothing sent yet: the receive times out.
    assert_eq!(
        socket.serve_once(&mut driver, |_| {}).unwrap(),
        Received::Timeout
    );

    let writer = RobWriter::new(&RobElements::default());
    let sen = SenParser::new(&SenElements::default());
    let mut buf = [0u8; 1024];
    let mut reply = [0u8; 2048];
    for k in 0..50u64 {
        let actual = [0.01 * k as f64, -1.0, 1.0, 0.0, 1.0, 0.0];
        let n = writer
            .write(
                &RobFrame {
                    ipoc: 1000 + 12 * k,
                    actual,
                    ..Default::default()
                },
                &mut buf,
            )
            .unwrap();
        stranger.send_to(&buf[..n], driver_addr).unwrap();
        robot_socket.send_to(&buf[..n], driver_addr).unwrap();
        let first = socket.serve_once(&mut driver, |_| {}).unwrap();
        assert!(matches!(
            first,
            Received::Datagram {
                outcome: DatagramOutcome::DroppedForeign,
                ..
            }
        ));
        let second = socket
            .serve_once(&mut driver, |d| {
                let mut target = d.latest_frame().unwrap().actual;
                target[0] += 0.001;
                d.set_target(&target).unwrap();
            })
            .unwrap();
        assert!(matches!(
            second,
            Received::Datagram {
                outcome: DatagramOutcome::Frame { .. },
                ..
            }
        ));
        let (len, from) = robot_socket.recv_from(&mut reply).unwrap();
        assert_eq!(from, driver_addr);
        let answer = sen.parse(&reply[..len]).unwrap();
        assert_eq!(answer.ipoc, 1000 + 12 * k);
        let expected = (0.01 * k as f64 + 0.001).to_degrees();
        assert!(
            (answer.correction_deg[0] - expected).abs() < 1e-4,
            "{answer:?}"
        );
    }
    // The stranger never got an answer.
    stranger
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    assert!(stranger.recv_from(&mut reply).is_err());
    let c = driver.counters();
    assert_eq!(
        (c.frames, c.dropped_foreign, c.accounted()),
        (50, 50, c.datagrams)
    );
    assert_eq!(socket.counters().replies_sent, 50);
}
