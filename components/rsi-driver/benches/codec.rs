//! Timing of the RSI codec and driver step (prints numbers; no thresholds).
//! Run: `cargo bench -p kiste-rsi-driver`.

use kiste_rsi_driver::{
    DATAGRAM_CAPACITY, DriverConfig, RobElements, RobFrame, RobParser, RobWriter, RsiDriver,
};
use std::hint::black_box;
use std::time::Instant;

fn per_iteration(n: u32, mut f: impl FnMut(u32)) -> f64 {
    for i in 0..n / 10 {
        f(i);
    }
    let t = Instant::now();
    for i in 0..n {
        f(i);
    }
    t.elapsed().as_secs_f64() / f64::from(n) * 1e9
}

fn main() {
    let frame = RobFrame {
        ipoc: 4_208_236,
        actual: [0.1, -1.5, 1.4, 0.2, 1.1, -0.3],
        setpoint: Some([0.1, -1.5, 1.4, 0.2, 1.1, -0.3]),
        cartesian: Some([1.75, 0.1, 1.895, 0.1, 1.5, 0.0]),
        delay: Some(0),
        digital_input: None,
    };
    let mut buf = [0u8; DATAGRAM_CAPACITY];
    let writer = RobWriter::new(&RobElements::default());
    let n = writer.write(&frame, &mut buf).expect("frame fits");
    let parser = RobParser::new(&RobElements::default());
    let parse_ns = per_iteration(200_000, |_| {
        black_box(parser.parse(black_box(&buf[..n])).expect("valid"));
    });
    let mut out = [0u8; DATAGRAM_CAPACITY];
    let write_ns = per_iteration(200_000, |_| {
        black_box(writer.write(black_box(&frame), &mut out).expect("fits"));
    });
    let mut driver =
        RsiDriver::new(&DriverConfig::new("127.0.0.1".parse().expect("ip"))).expect("config");
    let from = "127.0.0.1:6008".parse().expect("addr");
    // One datagram whose 7-digit IPOC is rewritten in place, so IPOCs keep increasing.
    let base = RobFrame {
        ipoc: 1_000_000,
        ..frame
    };
    let mut datagram = [0u8; DATAGRAM_CAPACITY];
    let len = writer.write(&base, &mut datagram).expect("fits");
    let slot = datagram[..len]
        .windows(7)
        .position(|w| w == b"1000000")
        .expect("IPOC digits present");
    let mut next_ipoc = 1_000_000u64;
    let driver_ns = per_iteration(200_000, |_| {
        next_ipoc += 1;
        let mut ipoc = next_ipoc;
        for k in (0..7).rev() {
            datagram[slot + k] = b'0' + (ipoc % 10) as u8;
            ipoc /= 10;
        }
        black_box(driver.handle_datagram(from, &datagram[..len]));
    });
    println!("Rob datagram: {n} bytes");
    println!("RobParser::parse      {parse_ns:8.0} ns");
    println!("RobWriter::write      {write_ns:8.0} ns");
    println!("RsiDriver::handle     {driver_ns:8.0} ns (parse + checks + Sen write)");
    println!("counters: {:?}", driver.counters());
}
