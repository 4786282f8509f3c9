//! The per-cycle paths of the simulator allocate nothing: robot step, the RSI controller
//! state machine, and the UDP endpoint cycle (checked with a counting allocator on the
//! controller's thread).

use kiste_realtime::alloc_count::{CountingAllocator, count_allocations, thread_allocations};
use kiste_robot_sim::{RobotConfig, RsiController, RsiControllerConfig, RsiEndpoint, SimRobot};
use kiste_rsi_driver::{DATAGRAM_CAPACITY, DriverConfig, DriverSocket, RsiDriver};
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn robot_controller_and_endpoint_cycles_do_not_allocate() {
    // Pure paths: robot + controller + driver state machines in lockstep.
    let from = "127.0.0.1:6008".parse().unwrap();
    let mut robot = SimRobot::new(&RobotConfig::default()).unwrap();
    let mut controller =
        RsiController::new(&RsiControllerConfig::new("127.0.0.1:1".parse().unwrap())).unwrap();
    let mut driver = RsiDriver::new(&DriverConfig::new("127.0.0.1".parse().unwrap())).unwrap();
    controller.start(robot.state());
    let mut rob = [0u8; DATAGRAM_CAPACITY];
    let mut reply = [0u8; DATAGRAM_CAPACITY];
    let start = robot.state().position;
    // The counting allocator is installed: a box is one allocation.
    assert_eq!(count_allocations(|| Box::new(1u64)).1, 1);
    let before = thread_allocations();
    for k in 0..500 {
        let n = controller.begin_cycle(robot.state(), &mut rob).unwrap();
        driver.handle_datagram(from, &rob[..n]);
        let mut t = start;
        t[0] += 1e-6 * (k * k) as f64;
        driver.set_target(&t).unwrap();
        let m = {
            let r = driver.compose_reply().unwrap();
            reply[..r.len()].copy_from_slice(r);
            r.len()
        };
        if k % 7 != 0 {
            controller.on_datagram(&reply[..m]);
        }
        controller.finish_cycle(&mut robot);
    }
    assert_eq!(
        thread_allocations() - before,
        0,
        "pure cycle paths allocated"
    );
    assert_eq!(robot.state().counters.violations.total(), 0);

    // The UDP endpoint against a driver thread.
    let driver_udp = UdpSocket::bind("127.0.0.1:0").unwrap();
    let robot_udp = UdpSocket::bind("127.0.0.1:0").unwrap();
    let driver_addr = driver_udp.local_addr().unwrap();
    let mut robot = SimRobot::new(&RobotConfig::default()).unwrap();
    let mut rsi = RsiControllerConfig::new(driver_addr);
    rsi.reply_window = 0.1;
    let mut controller = RsiController::new(&rsi).unwrap();
    controller.start(robot.state());
    let mut endpoint = RsiEndpoint::from_socket(robot_udp, driver_addr, Duration::from_millis(100));
    let mut driver = RsiDriver::new(&DriverConfig::new("127.0.0.1".parse().unwrap())).unwrap();
    let mut socket = DriverSocket::from_socket(driver_udp, Duration::from_millis(10)).unwrap();
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| socket.serve(&mut driver, &stop, |_| {}).unwrap());
        // Warm-up cycles (first use of the socket paths).
        for _ in 0..3 {
            endpoint
                .run_cycle(&mut controller, &mut robot, Instant::now())
                .unwrap();
        }
        let before = thread_allocations();
        for _ in 0..100 {
            endpoint
                .run_cycle(&mut controller, &mut robot, Instant::now())
                .unwrap();
        }
        let allocated = thread_allocations() - before;
        stop.store(true, Ordering::Relaxed);
        assert_eq!(allocated, 0, "endpoint cycles allocated {allocated} times");
    });
    let c = controller.counters();
    assert_eq!((c.cycles, c.answered + c.late), (103, 103));
}
