//! The per-datagram paths allocate nothing: checked with a counting global allocator.

use kiste_realtime::alloc_count::{CountingAllocator, count_allocations, thread_allocations};
use kiste_rsi_driver::{
    DatagramOutcome, DriverConfig, DriverSocket, RobElements, RobFrame, RobParser, RobWriter,
    RsiDriver, SenElements, SenFrame, SenParser, SenWriter,
};
use std::net::UdpSocket;
use std::time::Duration;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn codec_driver_and_socket_paths_do_not_allocate() {
    // Everything allocated up front.
    let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
    robot
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut config = DriverConfig::new("127.0.0.1".parse().unwrap());
    config.listen_address = "127.0.0.1".parse().unwrap();
    config.listen_port = 0;
    let mut driver = RsiDriver::new(&config).unwrap();
    let mut socket = DriverSocket::bind(&config).unwrap();
    let driver_addr = socket.local_addr().unwrap();
    let rob_writer = RobWriter::new(&RobElements::default());
    let rob_parser = RobParser::new(&RobElements::default());
    let sen_writer = SenWriter::new(&SenElements::default());
    let sen_parser = SenParser::new(&SenElements::default());
    let malformed: [&[u8]; 6] = [
        b"",
        b"<Rob><AIPos A1=\"NaN\"/></Rob>",
        b"<Rob>\xff</Rob>",
        b"<Sen/>",
        b"<Rob><AIPos A1=\"0\" A2=\"0\" A3=\"0\" A4=\"0\" A5=\"0\" A6=\"0\"/></Rob>",
        b"<Rob><IPOC>1</IPOC>",
    ];
    let mut rob = [0u8; 1024];
    let mut sen = [0u8; 1024];
    let mut rx = [0u8; 2048];
    let from = robot.local_addr().unwrap();
    // Warm up (first socket use may allocate inside the OS layer or std once).
    let n = rob_writer
        .write(
            &RobFrame {
                ipoc: 1,
                ..Default::default()
            },
            &mut rob,
        )
        .unwrap();
    robot.send_to(&rob[..n], driver_addr).unwrap();
    socket.serve_once(&mut driver, |_| {}).unwrap();
    robot.recv_from(&mut rx).unwrap();

    // The counting allocator is installed: a box is one allocation.
    assert_eq!(count_allocations(|| Box::new(1u64)).1, 1);
    let before = thread_allocations();
    let mut frames = 0;
    for k in 2..2000u64 {
        let frame = RobFrame {
            ipoc: k,
            actual: [0.001 * k as f64, -1.0, 1.0, 0.0, 1.0, 0.0],
            setpoint: Some([0.0; 6]),
            cartesian: Some([1.0, 0.0, 1.5, 0.0, 1.5, 0.0]),
            delay: Some(0),
            digital_input: None,
        };
        let n = rob_writer.write(&frame, &mut rob).unwrap();
        let parsed = rob_parser.parse(&rob[..n]).unwrap();
        let m = sen_writer
            .write(
                &SenFrame {
                    ipoc: parsed.ipoc,
                    correction_deg: [0.5; 6],
                    digital_output: None,
                    stop: false,
                },
                &mut sen,
            )
            .unwrap();
        assert_eq!(sen_parser.parse(&sen[..m]).unwrap().ipoc, k);
        for bad in malformed {
            assert!(rob_parser.parse(bad).is_err());
            assert!(matches!(
                driver.receive(from, bad),
                DatagramOutcome::Malformed(_)
            ));
        }
        driver.set_target(&frame.actual).unwrap();
        if k % 10 == 0 {
            robot.send_to(&rob[..n], driver_addr).unwrap();
            socket
                .serve_once(&mut driver, |d| d.set_vacuum(true))
                .unwrap();
            robot.recv_from(&mut rx).unwrap();
        } else if matches!(
            driver.handle_datagram(from, &rob[..n]),
            DatagramOutcome::Frame { .. }
        ) {
            frames += 1;
        }
    }
    let allocated = thread_allocations() - before;
    assert_eq!(
        allocated, 0,
        "the per-datagram paths allocated {allocated} times"
    );
    assert!(frames > 1700);
}
