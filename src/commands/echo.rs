//! `kiste echo DEPLOYMENT COMPONENT.PORT`: prints every message on an output port.
//!
//! The port's payload type comes from the deployment's run file; every payload type of
//! `kiste-interfaces` can be decoded (fixed payloads in full, slices as header, length and a
//! summary).

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use kiste_deployer::rundir::RunInfo;
use kiste_interfaces::picking::{
    CollisionBox, CollisionSnapshotHeader, GraspCandidate, GraspListHeader, HelpRequest,
    PickPlanHeader, PickReport, PlanRequest, PlanWaypoint, SequencerEvent,
};
use kiste_interfaces::{
    CloudCheck, GripperContact, ImageHeader, JointSetpoint, MotionCommand, ParcelPose, PathDone,
    PathHeader, PathRejection, PointCloudHeader, PointXYZ, RobotEvent, RobotState, ScanTrigger,
    SceneStateHeader, SensorFault, Tick, VacuumCommand, Waypoint,
};
use kiste_realtime::describe::{Direction, PayloadType, TypeInfo};
use kiste_realtime::ports::{FrameHeader, Ipc, Payload, SliceFrame};

use crate::args::Args;
use crate::commands::inspect::observer_node;

/// `kiste echo DEPLOYMENT COMPONENT.PORT [--count N]`.
pub fn echo(args: &[String]) -> i32 {
    let a = match Args::parse("echo", args, &["count", "timeout"], &[]) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    let (Ok(name), Ok(endpoint)) = (a.required(0, "DEPLOYMENT"), a.required(1, "COMPONENT.PORT"))
    else {
        eprintln!("usage: kiste echo DEPLOYMENT COMPONENT.PORT [--count N]");
        return 2;
    };
    let count: Option<u64> = match a.number("count") {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    let info = match RunInfo::load(name) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("kiste echo: {e}");
            return 1;
        }
    };
    let Some((component, port)) = endpoint.split_once('.') else {
        eprintln!("kiste echo: '{endpoint}' is not COMPONENT.PORT");
        return 2;
    };
    let Some(c) = info.components.iter().find(|c| c.instance == component) else {
        eprintln!("kiste echo: deployment '{name}' has no component '{component}'");
        return 1;
    };
    let Some(p) = c.ports.iter().find(|p| p.name == port) else {
        let names: Vec<&str> = c.ports.iter().map(|p| p.name.as_str()).collect();
        eprintln!(
            "kiste echo: '{component}' has no port '{port}' (ports: {})",
            names.join(", ")
        );
        return 1;
    };
    if p.direction != Direction::Output {
        eprintln!("kiste echo: '{endpoint}' is an input; echo an output port");
        return 1;
    }
    let node = match observer_node(&info) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("kiste echo: {e}");
            return 1;
        }
    };
    let service = format!("{component}/{port}");
    let result = decode(&node, &service, &p.payload, count);
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("kiste echo: {e}");
            1
        }
    }
}

/// Runs the decoder for `payload`: one line per listed type, so a new port type is echoed
/// by adding it here.
fn decode(
    node: &Node<Ipc>,
    service: &str,
    payload: &PayloadType,
    count: Option<u64>,
) -> Result<(), String> {
    macro_rules! fixed {
        ($($t:ty),* $(,)?) => {
            if let PayloadType::Fixed(t) = payload {
                $(if t.name == TypeInfo::of::<$t>().name {
                    return echo_fixed::<$t>(node, service, count);
                })*
            }
        };
    }
    macro_rules! slice {
        ($($h:ty, $e:ty => $summary:expr),* $(,)?) => {
            if let PayloadType::Slice { header, element } = payload {
                $(if header.name == TypeInfo::of::<$h>().name
                    && element.name == TypeInfo::of::<$e>().name
                {
                    return echo_slice::<$h, $e>(node, service, count, $summary);
                })*
            }
        };
    }
    fixed!(
        Tick,
        ScanTrigger,
        GripperContact,
        SensorFault,
        CloudCheck,
        JointSetpoint,
        RobotState,
        MotionCommand,
        VacuumCommand,
        RobotEvent,
        PathRejection,
        PathDone,
        PlanRequest,
        SequencerEvent,
        PickReport,
        HelpRequest,
        GraspCandidate,
    );
    slice!(
        PointCloudHeader, PointXYZ => cloud_summary,
        SceneStateHeader, ParcelPose => |p: &[ParcelPose]| format!("parcels={}", p.len()),
        ImageHeader, u8 => |b: &[u8]| format!("bytes={}", b.len()),
        PathHeader, Waypoint => |w: &[Waypoint]| format!("last={:?}", w.last().map(|w| w.position)),
        GraspListHeader, GraspCandidate => |g: &[GraspCandidate]| {
            format!("best={:?}", g.first().map(|g| (g.pose.x, g.pose.y, g.pose.z, g.mse_m2)))
        },
        CollisionSnapshotHeader, CollisionBox => |b: &[CollisionBox]| format!("boxes={}", b.len()),
        PickPlanHeader, PlanWaypoint => |w: &[PlanWaypoint]| format!("waypoints={}", w.len()),
    );
    Err(format!(
        "kiste echo cannot decode {} (not a kiste-interfaces type)",
        payload.summary()
    ))
}

fn echo_fixed<T: Payload>(
    node: &Node<Ipc>,
    service: &str,
    count: Option<u64>,
) -> Result<(), String> {
    let name: ServiceName = service.try_into().map_err(|e| format!("{e:?}"))?;
    let svc = node
        .service_builder(&name)
        .publish_subscribe::<T>()
        .user_header::<FrameHeader>()
        .open()
        .map_err(|e| format!("cannot open '{service}': {e:?}"))?;
    let sub = svc
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(|e| format!("cannot subscribe to '{service}': {e:?}"))?;
    let mut n = 0;
    let start = Instant::now();
    while count.is_none_or(|c| n < c) {
        match sub.receive() {
            Ok(Some(s)) => {
                n += 1;
                println!(
                    "#{} t={:.3}s {:?}",
                    s.user_header().seq,
                    start.elapsed().as_secs_f64(),
                    s.payload()
                );
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(1)),
            Err(e) => return Err(format!("receive: {e:?}")),
        }
    }
    Ok(())
}

fn echo_slice<H: Payload, E: Payload>(
    node: &Node<Ipc>,
    service: &str,
    count: Option<u64>,
    summary: impl Fn(&[E]) -> String,
) -> Result<(), String> {
    let name: ServiceName = service.try_into().map_err(|e| format!("{e:?}"))?;
    let svc = node
        .service_builder(&name)
        .publish_subscribe::<[E]>()
        .user_header::<SliceFrame<H>>()
        .open()
        .map_err(|e| format!("cannot open '{service}': {e:?}"))?;
    let sub = svc
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(|e| format!("cannot subscribe to '{service}': {e:?}"))?;
    let mut n = 0;
    while count.is_none_or(|c| n < c) {
        match sub.receive() {
            Ok(Some(s)) => {
                n += 1;
                println!(
                    "#{} {:?} len={} {}",
                    s.user_header().frame.seq,
                    s.user_header().header,
                    s.payload().len(),
                    summary(s.payload())
                );
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(1)),
            Err(e) => return Err(format!("receive: {e:?}")),
        }
    }
    Ok(())
}

fn cloud_summary(points: &[PointXYZ]) -> String {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    let mut finite = 0usize;
    for p in points.iter().filter(|p| p.is_finite()) {
        finite += 1;
        for (i, v) in [p.x, p.y, p.z].into_iter().enumerate() {
            lo[i] = lo[i].min(v);
            hi[i] = hi[i].max(v);
        }
    }
    if finite == 0 {
        return "no finite points".into();
    }
    format!(
        "finite={finite} bounds=[{:.3},{:.3},{:.3}]..[{:.3},{:.3},{:.3}]",
        lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
    )
}
