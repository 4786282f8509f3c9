//! The `<Rob>` datagram (robot → computer): a zero-allocation parser (driver side) and
//! writer (robot side, used by the simulated controller).

use crate::config::RobElements;
use crate::error::{Element, ParseError, ParseErrorKind, WriteError};
use crate::units::{
    AXIS_ATTRIBUTES, AXIS_BOUND, AXIS_SCALE, CARTESIAN_ATTRIBUTES, CARTESIAN_BOUND,
    CARTESIAN_SCALE, MAX_AXIS_DEG, MAX_CARTESIAN_MM, MAX_ORIENTATION_DEG,
};
use crate::write::Cursor;
use crate::xml;

/// Name of the root element of robot-to-computer datagrams.
pub const ROB_ROOT: &str = "Rob";

/// The content of one `<Rob>` datagram, in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobFrame {
    /// The controller's interpolation-cycle counter, to be echoed in the answer.
    pub ipoc: u64,
    /// Actual axis positions, radians (`AIPos`).
    pub actual: [f64; 6],
    /// Commanded axis positions, radians (`ASPos`), if the controller sends them.
    pub setpoint: Option<[f64; 6]>,
    /// Actual Cartesian pose `[x, y, z, a, b, c]`, metres and radians (`RIst`), if sent.
    pub cartesian: Option<[f64; 6]>,
    /// The controller's late-answer counter (`Delay D=".."`), if sent.
    pub delay: Option<u64>,
    /// The digital input word (`DiI`, configured in [`RobElements::digital_input`]), if sent.
    pub digital_input: Option<u64>,
}

/// Parses `<Rob>` datagrams with configured element names. Holds only the names; parsing
/// allocates nothing.
#[derive(Debug, Clone)]
pub struct RobParser {
    names: RobElements,
}

impl RobParser {
    /// A parser for the given element names (validate them with [`RobElements::validate`]).
    pub fn new(names: &RobElements) -> Self {
        Self {
            names: names.clone(),
        }
    }

    /// Parses one datagram. Elements are looked up by name in any order; unknown elements and
    /// attributes are ignored; the actual-axis element and IPOC are required.
    pub fn parse(&self, datagram: &[u8]) -> Result<RobFrame, ParseError> {
        let mut scanner = xml::open_document(datagram)?;
        let root = xml::root(&mut scanner, ROB_ROOT.as_bytes())?;
        let names = &self.names;
        let mut frame = RobFrame::default();
        let (mut has_actual, mut has_ipoc) = (false, false);
        let (mut has_setpoint, mut has_cartesian, mut has_delay) = (false, false, false);
        let mut has_input = false;
        xml::walk_children(&mut scanner, &root, |scanner, child| {
            let name = child.name;
            if name == names.actual_axis.as_bytes() {
                xml::first_time(&mut has_actual, child.at, Element::ActualAxis)?;
                frame.actual = axes(&child, Element::ActualAxis)?;
            } else if name == names.setpoint_axis.as_bytes() {
                xml::first_time(&mut has_setpoint, child.at, Element::SetpointAxis)?;
                frame.setpoint = Some(axes(&child, Element::SetpointAxis)?);
            } else if name == names.cartesian.as_bytes() {
                xml::first_time(&mut has_cartesian, child.at, Element::Cartesian)?;
                frame.cartesian = Some(xml::six_attributes(
                    child.attrs,
                    child.at,
                    Element::Cartesian,
                    &CARTESIAN_ATTRIBUTES,
                    &CARTESIAN_BOUND,
                    &CARTESIAN_SCALE,
                )?);
            } else if name == names.delay.as_bytes() {
                xml::first_time(&mut has_delay, child.at, Element::Delay)?;
                frame.delay = Some(xml::u64_attribute(
                    child.attrs,
                    child.at,
                    Element::Delay,
                    "D",
                )?);
            } else if names
                .digital_input
                .as_ref()
                .is_some_and(|i| i.element.as_bytes() == name)
            {
                xml::first_time(&mut has_input, child.at, Element::DigitalInput)?;
                let (text, at) = xml::text_content(scanner, name, child.empty, child.at)
                    .map_err(|e| e.in_element(Element::DigitalInput))?;
                frame.digital_input = Some(
                    xml::parse_u64(text, at).map_err(|e| e.in_element(Element::DigitalInput))?,
                );
                return Ok(true);
            } else if name == names.ipoc.as_bytes() {
                xml::first_time(&mut has_ipoc, child.at, Element::Ipoc)?;
                let (text, at) = xml::text_content(scanner, name, child.empty, child.at)
                    .map_err(|e| e.in_element(Element::Ipoc))?;
                frame.ipoc = xml::parse_u64(text, at).map_err(|e| e.in_element(Element::Ipoc))?;
                return Ok(true);
            }
            Ok(false)
        })?;
        if !has_ipoc {
            return Err(
                ParseError::at(ParseErrorKind::MissingIpoc, root.at).in_element(Element::Ipoc)
            );
        }
        if !has_actual {
            return Err(ParseError::at(ParseErrorKind::MissingElement, root.at)
                .in_element(Element::ActualAxis));
        }
        Ok(frame)
    }
}

fn axes(child: &xml::Child<'_>, element: Element) -> Result<[f64; 6], ParseError> {
    xml::six_attributes(
        child.attrs,
        child.at,
        element,
        &AXIS_ATTRIBUTES,
        &AXIS_BOUND,
        &AXIS_SCALE,
    )
}

/// Writes `<Rob Type="KUKA">` datagrams (the controller's side) with configured element
/// names into a caller-owned buffer; allocates nothing.
#[derive(Debug, Clone)]
pub struct RobWriter {
    names: RobElements,
}

impl RobWriter {
    /// A writer for the given element names.
    pub fn new(names: &RobElements) -> Self {
        Self {
            names: names.clone(),
        }
    }

    /// Writes `frame` into `buf` and returns the datagram length. Angles are written in
    /// degrees and lengths in millimetres with fixed decimals; optional parts are written only
    /// when present.
    pub fn write(&self, frame: &RobFrame, buf: &mut [u8]) -> Result<usize, WriteError> {
        let mut out = Cursor::new(buf);
        out.str("<Rob Type=\"KUKA\">")?;
        if let Some(cart) = &frame.cartesian {
            out.bytes(b"<")?;
            out.str(&self.names.cartesian)?;
            for (i, name) in CARTESIAN_ATTRIBUTES.iter().enumerate() {
                let (value, bound) = if i < 3 {
                    (cart[i] * 1e3, MAX_CARTESIAN_MM)
                } else {
                    (cart[i].to_degrees(), MAX_ORIENTATION_DEG)
                };
                out.attr_fixed(name, value, bound, Element::Cartesian)?;
            }
            out.bytes(b"/>")?;
        }
        write_axes(
            &mut out,
            &self.names.actual_axis,
            &frame.actual,
            Element::ActualAxis,
        )?;
        if let Some(sp) = &frame.setpoint {
            write_axes(
                &mut out,
                &self.names.setpoint_axis,
                sp,
                Element::SetpointAxis,
            )?;
        }
        if let Some(delay) = frame.delay {
            out.bytes(b"<")?;
            out.str(&self.names.delay)?;
            out.bytes(b" D=\"")?;
            out.u64(delay)?;
            out.bytes(b"\"/>")?;
        }
        if let (Some(input), Some(word)) = (&self.names.digital_input, frame.digital_input) {
            out.bytes(b"<")?;
            out.str(&input.element)?;
            out.bytes(b">")?;
            out.u64(word)?;
            out.bytes(b"</")?;
            out.str(&input.element)?;
            out.bytes(b">")?;
        }
        out.bytes(b"<")?;
        out.str(&self.names.ipoc)?;
        out.bytes(b">")?;
        out.u64(frame.ipoc)?;
        out.bytes(b"</")?;
        out.str(&self.names.ipoc)?;
        out.bytes(b"></Rob>")?;
        Ok(out.len())
    }
}

fn write_axes(
    out: &mut Cursor<'_>,
    name: &str,
    radians: &[f64; 6],
    element: Element,
) -> Result<(), WriteError> {
    out.bytes(b"<")?;
    out.str(name)?;
    for (i, attr) in AXIS_ATTRIBUTES.iter().enumerate() {
        out.attr_fixed(attr, radians[i].to_degrees(), MAX_AXIS_DEG, element)?;
    }
    out.bytes(b"/>")
}

#[cfg(test)]
mod tests {
    use super::*;

    const KUKA_EXAMPLE: &[u8] = b"<Rob Type=\"KUKA\"><RIst X=\"1750.0\" Y=\"0.0\" Z=\"1895.0\" A=\"0.0\" B=\"90.0\" C=\"0.0\"/>\
<RSol X=\"1750.0\" Y=\"0.0\" Z=\"1895.0\" A=\"0.0\" B=\"90.0\" C=\"0.0\"/>\
<AIPos A1=\"0.0\" A2=\"-90.0\" A3=\"90.0\" A4=\"0.0\" A5=\"90.0\" A6=\"0.0\"/>\
<ASPos A1=\"0.5\" A2=\"-90.0\" A3=\"90.0\" A4=\"0.0\" A5=\"90.0\" A6=\"0.0\"/>\
<Delay D=\"3\"/><IPOC>4208236</IPOC></Rob>";

    fn parser() -> RobParser {
        RobParser::new(&RobElements::default())
    }

    #[test]
    fn parses_the_documented_example() {
        let f = parser().parse(KUKA_EXAMPLE).unwrap();
        assert_eq!(f.ipoc, 4_208_236);
        assert_eq!(f.delay, Some(3));
        assert!((f.actual[1] + core::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((f.setpoint.unwrap()[0] - 0.5f64.to_radians()).abs() < 1e-12);
        let c = f.cartesian.unwrap();
        assert!((c[0] - 1.75).abs() < 1e-12 && (c[2] - 1.895).abs() < 1e-12);
        assert!((c[4] - core::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn optional_elements_may_be_absent() {
        let f = parser()
            .parse(b"<Rob><AIPos A6=\"6\" A5=\"5\" A4=\"4\" A3=\"3\" A2=\"2\" A1=\"1\"/><IPOC>7</IPOC></Rob>")
            .unwrap();
        assert_eq!(f.ipoc, 7);
        assert_eq!((f.setpoint, f.cartesian, f.delay), (None, None, None));
        assert!((f.actual[5] - 6f64.to_radians()).abs() < 1e-12);
    }

    fn kind(datagram: &[u8]) -> ParseError {
        parser().parse(datagram).unwrap_err()
    }

    #[test]
    fn defects_are_classified() {
        let axes = "<AIPos A1=\"0\" A2=\"0\" A3=\"0\" A4=\"0\" A5=\"0\" A6=\"0\"/>";
        let cases: &[(String, ParseErrorKind, Option<Element>, Option<&str>)] = &[
            (String::new(), ParseErrorKind::Truncated, None, None),
            (
                format!("<Rob>{axes}<IPOC>1</IPOC>"),
                ParseErrorKind::Truncated,
                None,
                None,
            ),
            (
                format!("<Sen>{axes}<IPOC>1</IPOC></Sen>"),
                ParseErrorKind::WrongRoot,
                Some(Element::Root),
                None,
            ),
            (
                format!("<Rob>{axes}</Rob>"),
                ParseErrorKind::MissingIpoc,
                Some(Element::Ipoc),
                None,
            ),
            (
                "<Rob><IPOC>1</IPOC></Rob>".into(),
                ParseErrorKind::MissingElement,
                Some(Element::ActualAxis),
                None,
            ),
            (
                "<Rob><AIPos A1=\"0\" A2=\"0\" A4=\"0\" A5=\"0\" A6=\"0\"/><IPOC>1</IPOC></Rob>"
                    .into(),
                ParseErrorKind::MissingAttribute,
                Some(Element::ActualAxis),
                Some("A3"),
            ),
            (
                format!(
                    "<Rob>{}<IPOC>1</IPOC></Rob>",
                    axes.replace("A2=\"0\"", "A2=\"NaN\"")
                ),
                ParseErrorKind::NotFinite,
                Some(Element::ActualAxis),
                Some("A2"),
            ),
            (
                format!(
                    "<Rob>{}<IPOC>1</IPOC></Rob>",
                    axes.replace("A4=\"0\"", "A4=\"1e9\"")
                ),
                ParseErrorKind::OutOfRange,
                Some(Element::ActualAxis),
                Some("A4"),
            ),
            (
                format!(
                    "<Rob>{}<IPOC>1</IPOC></Rob>",
                    axes.replace("A5=\"0\"", "A5=\"x\"")
                ),
                ParseErrorKind::BadNumber,
                Some(Element::ActualAxis),
                Some("A5"),
            ),
            (
                format!("<Rob>{axes}<IPOC>-1</IPOC></Rob>"),
                ParseErrorKind::BadNumber,
                Some(Element::Ipoc),
                None,
            ),
            (
                format!("<Rob>{axes}{axes}<IPOC>1</IPOC></Rob>"),
                ParseErrorKind::Duplicate,
                Some(Element::ActualAxis),
                None,
            ),
            (
                format!("<Rob>{axes}<IPOC>1</IPOC><IPOC>2</IPOC></Rob>"),
                ParseErrorKind::Duplicate,
                Some(Element::Ipoc),
                None,
            ),
            (
                format!("<Rob>{axes}<IPOC>1</IPOC></Rob><Rob/>"),
                ParseErrorKind::Syntax,
                None,
                None,
            ),
            (
                format!("<Rob>{axes}<IPOC>1</IPOC></Bob>"),
                ParseErrorKind::Syntax,
                None,
                None,
            ),
            (
                format!("<Rob>{axes}<Delay/><IPOC>1</IPOC></Rob>"),
                ParseErrorKind::MissingAttribute,
                Some(Element::Delay),
                Some("D"),
            ),
            (
                format!("<Rob>{axes}{}<IPOC>1</IPOC></Rob>", "<a>".repeat(20)),
                ParseErrorKind::TooDeep,
                None,
                None,
            ),
        ];
        for (datagram, expected, element, attribute) in cases {
            let e = kind(datagram.as_bytes());
            assert_eq!(e.kind, *expected, "{datagram}: {e}");
            assert_eq!(e.element, *element, "{datagram}: {e}");
            assert_eq!(e.attribute, *attribute, "{datagram}: {e}");
        }
        let e = kind(b"<Rob>\xff</Rob>");
        assert_eq!((e.kind, e.offset), (ParseErrorKind::NotUtf8, 5));
    }

    #[test]
    fn error_messages_name_the_place() {
        let e =
            kind(b"<Rob><AIPos A1=\"0\" A2=\"0\" A4=\"0\" A5=\"0\" A6=\"0\"/><IPOC>1</IPOC></Rob>");
        let text = e.to_string();
        assert!(
            text.contains("A3") && text.contains("actual-axis"),
            "{text}"
        );
    }

    #[test]
    fn writer_output_parses_back() {
        let frame = RobFrame {
            ipoc: 99,
            actual: [0.1, -1.2, 1.3, -0.4, 0.5, -3.0],
            setpoint: Some([0.11, -1.21, 1.31, -0.41, 0.51, -3.01]),
            cartesian: Some([1.75, -0.25, 1.895, 0.1, 1.2, -3.1]),
            delay: Some(5),
            digital_input: None,
        };
        let mut buf = [0u8; 1024];
        let n = RobWriter::new(&RobElements::default())
            .write(&frame, &mut buf)
            .unwrap();
        let back = parser().parse(&buf[..n]).unwrap();
        assert_eq!((back.ipoc, back.delay), (99, Some(5)));
        let tol = 0.5e-4f64.to_radians() + 1e-12;
        for i in 0..6 {
            assert!((back.actual[i] - frame.actual[i]).abs() <= tol);
            assert!((back.setpoint.unwrap()[i] - frame.setpoint.unwrap()[i]).abs() <= tol);
            let ctol = if i < 3 { 0.5e-7 + 1e-12 } else { tol };
            assert!((back.cartesian.unwrap()[i] - frame.cartesian.unwrap()[i]).abs() <= ctol);
        }
    }

    #[test]
    fn the_digital_input_word_travels_only_when_configured() {
        let names = RobElements {
            digital_input: Some(crate::config::DigitalInput {
                element: "DiI".into(),
                vacuum_ok_bit: 1,
            }),
            ..RobElements::default()
        };
        let frame = RobFrame {
            ipoc: 3,
            digital_input: Some(names.digital_input.as_ref().unwrap().word(true)),
            ..RobFrame::default()
        };
        let mut buf = [0u8; 512];
        let n = RobWriter::new(&names).write(&frame, &mut buf).unwrap();
        let text = std::str::from_utf8(&buf[..n]).unwrap();
        assert!(text.contains("<DiI>2</DiI>"), "{text}");
        let back = RobParser::new(&names).parse(&buf[..n]).unwrap();
        assert_eq!(back.digital_input, Some(2));
        // a parser without the element configured ignores it
        assert_eq!(parser().parse(&buf[..n]).unwrap().digital_input, None);
        // a malformed word is an error naming the element
        let bad = text.replace("<DiI>2</DiI>", "<DiI>x</DiI>");
        let e = RobParser::new(&names).parse(bad.as_bytes()).unwrap_err();
        assert_eq!(e.element, Some(Element::DigitalInput), "{e}");
        // and a configured name that collides with another element is refused
        let clash = RobElements {
            digital_input: Some(crate::config::DigitalInput {
                element: "IPOC".into(),
                vacuum_ok_bit: 0,
            }),
            ..RobElements::default()
        };
        assert!(clash.validate("t.ron", "rob").is_err());
    }

    #[test]
    fn writer_rejects_bad_values_and_small_buffers() {
        let mut frame = RobFrame::default();
        let w = RobWriter::new(&RobElements::default());
        let mut small = [0u8; 20];
        assert!(matches!(
            w.write(&frame, &mut small),
            Err(WriteError::BufferTooSmall { .. })
        ));
        frame.actual[2] = f64::NAN;
        let mut buf = [0u8; 1024];
        assert_eq!(
            w.write(&frame, &mut buf),
            Err(WriteError::BadValue {
                element: Element::ActualAxis,
                attribute: Some("A3")
            })
        );
    }
}
