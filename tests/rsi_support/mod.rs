//! Helpers of the RSI integration tests: a deterministic generator of valid, fuzzed and
//! malformed `<Rob>` datagrams, and small deployment-file and report helpers.

#![allow(dead_code)]

use std::fmt::Write as _;

/// SplitMix64: a tiny deterministic generator, good enough to fuzz with.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n.max(1)
    }
    pub fn index(&mut self, n: usize) -> usize {
        self.below(n as u64) as usize
    }
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.index(i + 1);
            v.swap(i, j);
        }
    }
}

fn blank(rng: &mut Rng) -> &'static str {
    ["", "", " ", "\n", "\r\n  ", "\t"][rng.index(6)]
}

/// Six attributes in random order and quoting, with `decimals` (random 0..=5 if `None`).
fn six(rng: &mut Rng, names: [&str; 6], values: [f64; 6], decimals: Option<usize>) -> String {
    let mut order = [0usize, 1, 2, 3, 4, 5];
    rng.shuffle(&mut order);
    let mut s = String::new();
    for i in order {
        let q = if rng.chance(0.2) { '\'' } else { '"' };
        let decimals = decimals.unwrap_or_else(|| rng.index(6));
        write!(s, " {}={q}{:.decimals$}{q}", names[i], values[i]).unwrap();
    }
    s
}

const AXES: [&str; 6] = ["A1", "A2", "A3", "A4", "A5", "A6"];
const CART: [&str; 6] = ["X", "Y", "Z", "A", "B", "C"];

/// A valid `<Rob>` datagram with `ipoc` of a robot at rest at `actual_deg` (its commanded
/// position, `ASPos`, is the same), elements in random order with random spacing and quoting,
/// unknown elements mixed in.
pub fn valid_rob(rng: &mut Rng, ipoc: u64, actual_deg: [f64; 6], delay: u64) -> Vec<u8> {
    rob_frame(rng, ipoc, actual_deg, actual_deg, None, delay)
}

/// A valid `<Rob>` datagram with actual axes `actual_deg` and commanded axes `setpoint_deg`,
/// both written with six decimals (a robot that reports what it was sent).
pub fn valid_rob_at(
    rng: &mut Rng,
    ipoc: u64,
    actual_deg: [f64; 6],
    setpoint_deg: [f64; 6],
) -> Vec<u8> {
    rob_frame(rng, ipoc, actual_deg, setpoint_deg, Some(6), 0)
}

fn rob_frame(
    rng: &mut Rng,
    ipoc: u64,
    actual_deg: [f64; 6],
    setpoint: [f64; 6],
    decimals: Option<usize>,
    delay: u64,
) -> Vec<u8> {
    let cart = [
        rng.range(-3000.0, 3000.0),
        rng.range(-3000.0, 3000.0),
        rng.range(0.0, 3000.0),
        rng.range(-180.0, 180.0),
        rng.range(-90.0, 90.0),
        rng.range(-180.0, 180.0),
    ];
    let mut elements = vec![
        format!("<RIst{}/>", six(rng, CART, cart, None)),
        format!("<AIPos{}/>", six(rng, AXES, actual_deg, decimals)),
        format!(
            "<ASPos{}{}/>",
            six(rng, AXES, setpoint, decimals),
            blank(rng)
        ),
        format!("<Delay D=\"{delay}\"/>"),
        format!("<IPOC>{}{ipoc}{}</IPOC>", blank(rng), blank(rng)),
    ];
    let unknown = [
        "<RSol X=\"1e99\" Y=\"NaN\" Z=\"0\" A=\"0\" B=\"0\" C=\"0\"/>",
        "<Digout o1=\"0\" o2=\"1\" o3=\"0\"/>",
        "<Tech C11=\"0\" C12=\"0\"/>",
        "<Ext><E1 v=\"1\">text<Deeper/></E1></Ext>",
        "<!-- <IPOC>1</IPOC> -->",
    ];
    for _ in 0..rng.index(3) {
        elements.push(unknown[rng.index(unknown.len())].to_string());
    }
    rng.shuffle(&mut elements);
    let mut out = String::new();
    if rng.chance(0.1) {
        out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    }
    out.push_str("<Rob Type=\"KUKA\">");
    for e in &elements {
        out.push_str(blank(rng));
        out.push_str(e);
    }
    out.push_str("</Rob>");
    out.into_bytes()
}

/// The kinds of datagram the fuzzer sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fuzz {
    Valid,
    IpocJump,
    RandomBytes,
    Truncated,
    Mutated,
    OldIpoc,
    Huge,
    NotFinite,
    NotUtf8,
    Foreign,
    MissingIpoc,
    WrongRoot,
    Empty,
    Oversize,
    Duplicate,
}

pub const FUZZ_KINDS: [Fuzz; 15] = [
    Fuzz::Valid,
    Fuzz::IpocJump,
    Fuzz::RandomBytes,
    Fuzz::Truncated,
    Fuzz::Mutated,
    Fuzz::OldIpoc,
    Fuzz::Huge,
    Fuzz::NotFinite,
    Fuzz::NotUtf8,
    Fuzz::Foreign,
    Fuzz::MissingIpoc,
    Fuzz::WrongRoot,
    Fuzz::Empty,
    Fuzz::Oversize,
    Fuzz::Duplicate,
];

/// One fuzzed datagram: its bytes, whether it comes from a foreign host, and its kind.
pub struct Fuzzed {
    pub bytes: Vec<u8>,
    pub foreign: bool,
    pub kind: Fuzz,
}

/// A datagram of `kind`; `newest` is the newest IPOC the driver accepted, `actual_deg` the
/// robot's position.
pub fn fuzzed(rng: &mut Rng, kind: Fuzz, newest: u64, actual_deg: [f64; 6]) -> Fuzzed {
    let next = newest + 12;
    let valid = valid_rob(rng, next, actual_deg, 0);
    let text = || String::from_utf8(valid.clone()).unwrap();
    let bytes = match kind {
        Fuzz::Valid | Fuzz::Foreign => valid.clone(),
        Fuzz::IpocJump => {
            let ipoc = next + 12 * (1 + rng.below(5));
            valid_rob(rng, ipoc, actual_deg, 1)
        }
        Fuzz::RandomBytes => (0..rng.index(600)).map(|_| rng.below(256) as u8).collect(),
        Fuzz::Truncated => valid[..rng.index(valid.len())].to_vec(),
        Fuzz::Mutated => {
            let mut m = valid.clone();
            for _ in 0..1 + rng.index(4) {
                let p = rng.index(m.len());
                match rng.below(3) {
                    0 => m[p] = rng.below(128) as u8,
                    1 => {
                        m.remove(p);
                    }
                    _ => m.insert(p, b"<>/=\"' 0123456789.-eE"[rng.index(21)]),
                }
            }
            m
        }
        Fuzz::OldIpoc => {
            let ipoc = newest - rng.below(newest.min(5000) + 1);
            valid_rob(rng, ipoc, actual_deg, 0)
        }
        Fuzz::Huge => {
            let v = ["1e6", "-720.5", "1e308", "99999999999"][rng.index(4)];
            text()
                .replacen("A3=\"", &format!("A3=\"{v}\" B3=\""), 1)
                .into_bytes()
        }
        Fuzz::NotFinite => {
            let v = ["NaN", "inf", "-inf", "nan"][rng.index(4)];
            let t = text();
            // the actual-axis element's A1, whatever its quoting
            let at = t.find("<AIPos").unwrap();
            let a1 = at + t[at..].find("A1=").unwrap() + 3;
            let q = t.as_bytes()[a1] as char;
            let end = a1 + 1 + t[a1 + 1..].find(q).unwrap();
            format!("{}{q}{v}{}", &t[..a1], &t[end..]).into_bytes()
        }
        Fuzz::NotUtf8 => {
            let mut d = valid.clone();
            let p = rng.index(d.len());
            d[p] = 0x80 + rng.below(64) as u8;
            d
        }
        Fuzz::MissingIpoc => {
            let t = text();
            let start = t.find("<IPOC>").unwrap();
            let end = start + t[start..].find("</IPOC>").unwrap() + "</IPOC>".len();
            format!("{}{}", &t[..start], &t[end..]).into_bytes()
        }
        Fuzz::WrongRoot => {
            let root = ["Sen", "Robot", "rob"][rng.index(3)];
            text()
                .replace("<Rob ", &format!("<{root} "))
                .replace("</Rob>", &format!("</{root}>"))
                .into_bytes()
        }
        Fuzz::Empty => Vec::new(),
        Fuzz::Oversize => {
            let mut t = text();
            t.insert_str(
                t.len() - "</Rob>".len(),
                &"<Pad v=\"0123456789\"/>".repeat(250),
            );
            t.into_bytes()
        }
        Fuzz::Duplicate => {
            let t = text();
            let at = t.find("<AIPos").unwrap();
            let end = at + t[at..].find("/>").unwrap() + 2;
            let dup = t[at..end].to_string();
            format!("{}{dup}{}", &t[..end], &t[end..]).into_bytes()
        }
    };
    Fuzzed {
        bytes,
        foreign: kind == Fuzz::Foreign,
        kind,
    }
}

/// A free UDP port on loopback.
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The `sent` counter of `component.port` in a report.
pub fn sent(report: &serde_json::Value, component: &str, port: &str) -> u64 {
    report["components"][component]["ports"][port]["sent"]
        .as_u64()
        .unwrap_or_else(|| panic!("report has no {component}.{port}.sent: {report:#}"))
}

/// The link summary the RSI driver `rsi` of a deployment logged when it stopped (the line
/// after `RSI link:`), from the deployment's run directory.
pub fn link_summary(run_dir: &std::path::Path) -> String {
    let path = run_dir.join("logs").join("rsi.log");
    let log = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    log.lines()
        .find(|l| l.contains("RSI link:"))
        .unwrap_or_else(|| panic!("no link summary in {}:\n{log}", path.display()))
        .to_string()
}

/// `name N` in a log line, e.g. the count after `truncated` in the driver's summary.
pub fn count_after(line: &str, name: &str) -> Option<u64> {
    let i = line.find(&format!("{name} "))? + name.len() + 1;
    line[i..]
        .split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}
