//! Helpers of the motion-loop integration tests: an observer that joins a running
//! deployment's iceoryx2 domain and records the generator's set-points and the robot's
//! states and incidents, and checks over such recordings.

#![allow(dead_code)]

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use kiste_deployer::rundir::RunInfo;
use kiste_interfaces::{JointSetpoint, RobotEvent, RobotState};
use kiste_realtime::ports::{FrameHeader, Ipc, Payload};
use kiste_realtime::runner::domain_config;

/// KR 150 velocity and acceleration limits (rad/s, rad/s²).
pub const VMAX: [f64; 6] = [1.8326, 1.8675, 1.9897, 3.3161, std::f64::consts::PI, 4.5379];
/// See [`VMAX`].
pub const AMAX: [f64; 6] = [3.0, 3.0, 3.5, 6.0, 6.0, 8.0];

/// Everything the observer saw.
#[derive(Debug, Default, Clone)]
pub struct Recording {
    /// Generator set-points with their frame headers (seq restarts at 1 per incarnation).
    pub setpoints: Vec<(FrameHeader, JointSetpoint)>,
    /// Robot states.
    pub states: Vec<RobotState>,
    /// Robot incidents (`violations` and `timeouts` ports).
    pub events: Vec<RobotEvent>,
}

/// A background thread recording a deployment's motion ports.
pub struct Observer {
    stop: Arc<AtomicBool>,
    latest: Arc<Mutex<(Option<JointSetpoint>, Option<RobotState>)>>,
    /// Every robot state received so far (a state that held for one cycle is not missed when
    /// the test thread polls late).
    states: Arc<Mutex<Vec<RobotState>>>,
    handle: Option<JoinHandle<Result<Recording, String>>>,
}

fn subscriber<T: Payload>(
    node: &Node<Ipc>,
    service: &str,
    buffer: usize,
    until: Instant,
) -> Result<iceoryx2::port::subscriber::Subscriber<Ipc, T, FrameHeader>, String> {
    let name: ServiceName = service.try_into().map_err(|e| format!("{e:?}"))?;
    loop {
        match node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .user_header::<FrameHeader>()
            .open()
        {
            Ok(svc) => {
                return svc
                    .subscriber_builder()
                    .buffer_size(buffer)
                    .create()
                    .map_err(|e| format!("subscribe to {service}: {e:?}"));
            }
            Err(e) if Instant::now() > until => return Err(format!("open {service}: {e:?}")),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

impl Observer {
    /// Waits for deployment `name` in run directory `run_dir` and records `generator/setpoint`,
    /// `robot/state`, `robot/violations` and `robot/timeouts` until [`finish`](Self::finish).
    pub fn start(run_dir: &Path, generator: &str, robot: &str) -> Observer {
        let stop = Arc::new(AtomicBool::new(false));
        let latest = Arc::new(Mutex::new((None, None)));
        let states = Arc::new(Mutex::new(Vec::new()));
        let info_path = RunInfo::path(run_dir);
        let (stop2, latest2, states2) = (stop.clone(), latest.clone(), states.clone());
        let (generator, robot) = (generator.to_string(), robot.to_string());
        let handle = std::thread::spawn(move || -> Result<Recording, String> {
            let until = Instant::now() + Duration::from_secs(60);
            let info: RunInfo = loop {
                if let Ok(text) = std::fs::read_to_string(&info_path)
                    && let Ok(info) = ron::from_str(&text)
                {
                    break info;
                }
                if Instant::now() > until {
                    return Err(format!("{} never appeared", info_path.display()));
                }
                std::thread::sleep(Duration::from_millis(20));
            };
            let config = domain_config(&info.domain)?;
            let node = NodeBuilder::new()
                .name(&NodeName::new("_motion_test").map_err(|e| format!("{e:?}"))?)
                .config(&config)
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<Ipc>()
                .map_err(|e| format!("node: {e:?}"))?;
            let sp =
                subscriber::<JointSetpoint>(&node, &format!("{generator}/setpoint"), 4, until)?;
            let st = subscriber::<RobotState>(&node, &format!("{robot}/state"), 1, until)?;
            let vi = subscriber::<RobotEvent>(&node, &format!("{robot}/violations"), 1, until)?;
            let to = subscriber::<RobotEvent>(&node, &format!("{robot}/timeouts"), 1, until)?;
            let mut rec = Recording::default();
            while !stop2.load(Ordering::Relaxed) {
                while let Ok(Some(s)) = sp.receive() {
                    rec.setpoints.push((*s.user_header(), *s.payload()));
                    latest2.lock().unwrap().0 = Some(*s.payload());
                }
                while let Ok(Some(s)) = st.receive() {
                    rec.states.push(*s.payload());
                    states2.lock().unwrap().push(*s.payload());
                    latest2.lock().unwrap().1 = Some(*s.payload());
                }
                for sub in [&vi, &to] {
                    while let Ok(Some(s)) = sub.receive() {
                        rec.events.push(*s.payload());
                    }
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(rec)
        });
        Observer {
            stop,
            latest,
            states,
            handle: Some(handle),
        }
    }

    /// The latest set-point and robot state seen.
    pub fn latest(&self) -> (Option<JointSetpoint>, Option<RobotState>) {
        *self.latest.lock().unwrap()
    }

    /// Waits until `pred` holds for any robot state received since the call (panics after
    /// `timeout`); returns the first such state.
    pub fn wait_for_state(
        &self,
        timeout: Duration,
        what: &str,
        pred: impl Fn(&RobotState) -> bool,
    ) -> RobotState {
        let end = Instant::now() + timeout;
        let mut seen = self.states.lock().unwrap().len();
        loop {
            {
                let states = self.states.lock().unwrap();
                if let Some(s) = states[seen..].iter().find(|s| pred(s)) {
                    return *s;
                }
                seen = states.len();
            }
            assert!(
                Instant::now() < end,
                "timed out waiting for {what}: {:?}",
                self.latest()
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Waits until `pred` holds for the latest samples (panics after `timeout`).
    pub fn wait_for(
        &self,
        timeout: Duration,
        what: &str,
        pred: impl Fn(&JointSetpoint, &RobotState) -> bool,
    ) -> (JointSetpoint, RobotState) {
        let end = Instant::now() + timeout;
        loop {
            if let (Some(s), Some(r)) = self.latest()
                && pred(&s, &r)
            {
                return (s, r);
            }
            assert!(
                Instant::now() < end,
                "timed out waiting for {what}: {:?}",
                self.latest()
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Stops recording and returns what was seen.
    pub fn finish(mut self) -> Recording {
        self.stop.store(true, Ordering::Relaxed);
        match self.handle.take().unwrap().join() {
            Ok(Ok(r)) => r,
            Ok(Err(e)) => panic!("observer failed: {e}"),
            Err(_) => panic!("observer panicked"),
        }
    }
}

impl Drop for Observer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// What the continuity check found in a set-point stream.
#[derive(Debug, Default, Clone, Copy)]
pub struct Continuity {
    /// Consecutive pairs checked (same incarnation, no lost sample in between).
    pub pairs: usize,
    /// Largest position error of the Taylor prediction over one cycle (rad).
    pub max_position_error: f64,
    /// Largest velocity error of the prediction over one cycle (rad/s).
    pub max_velocity_error: f64,
    /// Pairs whose stamps were not one period apart (schedule re-anchored after a stall).
    pub irregular_stamps: usize,
}

/// Checks that consecutive set-points continue each other: position and velocity predicted
/// from one sample by its Taylor expansion match the next within the jerk term.
pub fn continuity(setpoints: &[(FrameHeader, JointSetpoint)], period_ns: u64) -> Continuity {
    let mut c = Continuity::default();
    for w in setpoints.windows(2) {
        let ((h0, s0), (h1, s1)) = (&w[0], &w[1]);
        if h1.seq != h0.seq + 1 {
            continue;
        }
        if s1.stamp_ns - s0.stamp_ns != period_ns {
            c.irregular_stamps += 1;
            continue;
        }
        c.pairs += 1;
        let dt = period_ns as f64 * 1e-9;
        for i in 0..6 {
            let p = s0.position[i] + s0.velocity[i] * dt + 0.5 * s0.acceleration[i] * dt * dt;
            let v = s0.velocity[i] + s0.acceleration[i] * dt;
            c.max_position_error = c.max_position_error.max((p - s1.position[i]).abs());
            c.max_velocity_error = c.max_velocity_error.max((v - s1.velocity[i]).abs());
        }
    }
    c
}

/// Largest |velocity| / limit and |acceleration| / limit over the robot's states.
pub fn robot_limit_ratios(states: &[RobotState]) -> (f64, f64) {
    let mut rv: f64 = 0.0;
    let mut ra: f64 = 0.0;
    for s in states {
        for i in 0..6 {
            rv = rv.max(s.velocity[i].abs() / VMAX[i]);
            ra = ra.max(s.acceleration[i].abs() / AMAX[i]);
        }
    }
    (rv, ra)
}

/// Largest |velocity| of a set-point (rad/s).
pub fn speed(s: &JointSetpoint) -> f64 {
    s.velocity.iter().fold(0.0, |m, v| m.max(v.abs()))
}
