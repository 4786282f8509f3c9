//! Zero allocations in the cycle paths of all three motion components' cores: the path
//! source's scheduler, the motion generator's core (robot states, paths, commands, cycles)
//! and the Ports-mode simulated robot, run as a closed loop with interruptions. The counting
//! global allocator ([`kiste_realtime::alloc_count`]) counts only the core calls (each is
//! counted on its own, so the test's own plumbing does not count).

use kiste_realtime::alloc_count::{CountingAllocator, count_allocations};

use kiste_interfaces::{JointSetpoint, MotionCommand, PathHeader, RobotState, Waypoint};
use kiste_motion_generator::component::{GeneratorCore, MotionGeneratorConfig};
use kiste_path_source::config::{Interrupt, PathSourceConfig, Targets};
use kiste_path_source::scheduler::{Action, Feedback, Scheduler};
use kiste_robot_sim::component::{PortsRobot, RobotSimConfig};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Runs `f`, adding the allocations it made on this thread to `made`.
fn counted<R>(made: &mut u64, f: impl FnOnce() -> R) -> R {
    let (r, n) = count_allocations(f);
    *made += n;
    r
}

#[test]
fn counting_allocator_sees_allocations() {
    let mut made = 0;
    let v = counted(&mut made, || vec![1u8; 64]);
    assert_eq!(v.len(), 64);
    assert!(made > 0);
}

#[test]
fn the_cores_do_not_allocate_in_their_cycles() {
    const P: u64 = 12_000_000;
    const T0: u64 = 10_000_000_000;
    let config = PathSourceConfig {
        targets: Targets::Random {
            seed: 5,
            margin: 0.2,
            max_step: Some(1.0),
        },
        waypoints_per_path: 4,
        interrupts: vec![Interrupt::Abort, Interrupt::Replace, Interrupt::StopResume],
        interrupt_every: 1,
        interrupt_at: 0.3,
        ..PathSourceConfig::default()
    };
    let limits = config.validate().unwrap();
    let mut source = Scheduler::new(&config, &limits, 1);
    let mut generator = GeneratorCore::new(&MotionGeneratorConfig::default(), P).unwrap();
    generator.start(T0, true);
    let mut robot = PortsRobot::new(&RobotSimConfig::default(), P).unwrap();

    // preallocated plumbing
    let mut waypoints = [Waypoint::default(); 4];
    let mut pending_path: Option<(PathHeader, u64)> = None;
    let mut pending_command: Option<(MotionCommand, u64)> = None;
    let mut to_robot = [JointSetpoint::default(); 32];
    let mut queued = 0usize;
    let mut last_sp: Option<JointSetpoint> = None;
    let mut last_state: Option<RobotState> = None;
    let mut events = 0u64;
    let mut completed = 0u64;

    let mut made = 0;
    for k in 0..6000u64 {
        let t = T0 + k * P;
        // generator
        counted(&mut made, || {
            if let Some(s) = &last_state {
                generator.on_robot_state(s, t + 10_000);
            }
            if let Some((c, w)) = pending_command.take() {
                let _ = generator.on_command(&c, w, t + 10_000);
            }
            if let Some((h, w)) = pending_path.take() {
                let _ = generator.on_path(&h, &waypoints, w, t + 10_000);
            }
            generator.cycle(t + 10_000, |s| {
                if queued < to_robot.len() {
                    to_robot[queued] = *s;
                    queued += 1;
                }
                last_sp = Some(*s);
            });
        });
        // robot, 5 ms later
        counted(&mut made, || {
            for s in &to_robot[..queued] {
                robot.push_setpoint(s);
            }
            queued = 0;
            robot.advance(t + 5_000_000, |_, _| events += 1);
            last_state = Some(robot.message());
        });
        // source, 9 ms later
        let action = counted(&mut made, || {
            source.poll(t + 9_000_000, last_sp.as_ref().map(Feedback::Setpoint))
        });
        match action {
            Action::Path(h) => {
                waypoints.copy_from_slice(source.waypoints());
                pending_path = Some((h, t + 9_000_000));
            }
            Action::Command(kind) => {
                pending_command = Some((
                    MotionCommand {
                        kind: kind as u32,
                        reserved: 0,
                    },
                    t + 9_000_000,
                ))
            }
            Action::Done(_) => completed += 1,
            Action::None => {}
        }
    }
    let c = *source.counters();
    assert_eq!(made, 0, "the cycle paths allocated {made} times");
    assert_eq!(events, 0, "robot incidents");
    assert!(c.completed + c.aborted + c.replaced >= 10, "{c:?}");
    assert!(
        c.aborted > 0 && c.replaced > 0 && c.stop_resumed > 0,
        "{c:?}"
    );
    assert_eq!(completed, c.completed);
}
