//! Zero allocations in the real-time path: a counting global allocator observes thousands
//! of cycles of the path follower, including new paths, stops, resumes, aborts and resets
//! mid-motion, and the plain point-to-point generator's plan/update.
//!
//! Counter and switch are thread-local: only allocations made by the counting thread while
//! counting is on are counted, so the harness and tests running in parallel do not interfere.

use kiste_motion_generator::config::GeneratorConfig;
use kiste_motion_generator::follower::{MotionState, Path, PathFollower, PathMode};
use kiste_motion_generator::limits::{JointLimits, Joints};
use kiste_motion_generator::ptp::{PtpGenerator, Synchronization, Target};
use kiste_motion_generator::sampling::{random_position, random_state, random_target};
use kiste_motion_generator::state::JointState;
use kiste_realtime::alloc_count::{CountingAllocator, count_allocations};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn counting_allocator_sees_allocations() {
    let (v, n) = count_allocations(|| vec![1u8; 100]);
    assert_eq!(v.len(), 100);
    assert!(n >= 1);
}

#[test]
fn follower_and_generator_do_not_allocate_in_the_loop() {
    let hw = JointLimits::kr150();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    // All inputs are prepared up front (outside counting): 200 paths of 1..=64 waypoints.
    let paths: Vec<Vec<Joints>> = (0..200)
        .map(|_| {
            let n = rng.random_range(1..=64);
            (0..n).map(|_| random_position(&mut rng, &hw)).collect()
        })
        .collect();
    let commands: Vec<(usize, u32, f64)> = (0..4000)
        .map(|_| {
            (
                rng.random_range(0..10),
                rng.random_range(0..400),
                rng.random_range(0.1..=1.0),
            )
        })
        .collect();
    let measured: Vec<JointState> = (0..100).map(|_| random_state(&mut rng, &hw)).collect();

    let home = JointState::at_rest([0.0, -1.5, 1.5, 0.0, 1.5, 0.0]);
    let mut f = PathFollower::new(&GeneratorConfig::kr150(), &home).unwrap();

    let ((cycles, issued, states_seen), allocations) = count_allocations(|| {
        let mut cycles = 0usize;
        let mut issued = [0usize; 5];
        let mut seen = [false; 5];
        for (i, &(kind, wait, scale)) in commands.iter().enumerate() {
            match kind {
                0..=3 => {
                    let wps = &paths[i % paths.len()];
                    let mode = if i % 2 == 0 {
                        PathMode::Blend
                    } else {
                        PathMode::StopAtEach
                    };
                    f.set_path(&Path {
                        id: i as u64,
                        waypoints: wps,
                        speed_scale: scale,
                        mode,
                    })
                    .unwrap();
                    issued[0] += 1;
                }
                4 | 5 => {
                    f.stop().unwrap();
                    issued[1] += 1;
                }
                6 => {
                    let _ = f.resume();
                    issued[2] += 1;
                }
                7 => {
                    f.abort().unwrap();
                    issued[3] += 1;
                }
                8 => {
                    f.reset_to(&measured[i % measured.len()]).unwrap();
                    issued[4] += 1;
                }
                _ => {}
            }
            for _ in 0..wait {
                let s = f.update();
                seen[s.state as usize] = true;
                cycles += 1;
            }
        }
        (cycles, issued, seen)
    });
    assert!(cycles > 100_000, "{cycles} cycles");
    assert!(issued.iter().all(|&n| n > 100), "{issued:?}");
    // Every state was visited while counting.
    for state in [
        MotionState::Idle,
        MotionState::Moving,
        MotionState::Stopping,
        MotionState::Done,
        MotionState::Aborted,
    ] {
        assert!(states_seen[state as usize], "{state:?} never seen");
    }
    assert_eq!(
        allocations, 0,
        "allocations in {cycles} cycles with {issued:?} commands"
    );

    // The bare point-to-point generator: plan + run to the end, 1000 times.
    let cases: Vec<(JointState, Target)> = (0..1000)
        .map(|i| {
            (
                random_state(&mut rng, &hw),
                random_target(&mut rng, &hw, i % 3 == 0),
            )
        })
        .collect();
    let mut g = PtpGenerator::new(hw, 0.012, home).unwrap();
    let ((planned, refused), allocations) = count_allocations(|| {
        let (mut planned, mut refused) = (0, 0);
        for (from, target) in &cases {
            match g.plan(from, target, &hw, Synchronization::Time) {
                Ok(_) => {
                    planned += 1;
                    while g.update().is_none() {}
                }
                Err(_) => refused += 1,
            }
        }
        (planned, refused)
    });
    assert!(planned > 800, "{planned} planned, {refused} refused");
    assert_eq!(
        allocations, 0,
        "allocations in {planned} plans ({refused} refused)"
    );
}
