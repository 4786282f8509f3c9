//! The path mode rule: blend only through waypoints close together.

use kiste_interfaces::PathMode;
use kiste_sequencer::machine::path_mode;

#[test]
fn only_dense_paths_are_blended() {
    let a = [0.0, -1.5, 1.5, 0.0, 1.5, 0.0];
    // A straight Cartesian motion: 3 cm steps, a few hundredths of a radian per joint.
    let dense: Vec<[f64; 6]> = (0..6)
        .map(|k| {
            let mut q = a;
            q[1] += 0.02 * k as f64;
            q[2] -= 0.03 * k as f64;
            q
        })
        .collect();
    assert_eq!(path_mode(Some(&a), &dense, 0.1), PathMode::Blend);
    // The same from a robot far from the first waypoint: not blended.
    let mut far = a;
    far[0] += 0.5;
    assert_eq!(path_mode(Some(&far), &dense, 0.1), PathMode::StopAtEach);
    // A free-space path with a long segment in it.
    let mut sparse = dense.clone();
    let mut q = *sparse.last().unwrap();
    q[0] += 1.2;
    sparse.push(q);
    assert_eq!(path_mode(Some(&a), &sparse, 0.1), PathMode::StopAtEach);
    // Unknown robot position: the waypoints alone decide; 0 never blends.
    assert_eq!(path_mode(None, &dense, 0.1), PathMode::Blend);
    assert_eq!(path_mode(Some(&a), &dense, 0.0), PathMode::StopAtEach);
}
