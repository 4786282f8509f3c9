//! `kiste bench vision --quick` on cell scenes: the JSON carries every section, the scenes
//! are what the issue asks for (20 parcels, 10–15k clipped points at 1 mm noise), and the
//! quality numbers (not the timings: the machine is shared) hold on this seed.

use std::process::Command;

use serde_json::Value;

#[test]
fn quick_cell_benchmark_reports_every_section() {
    let out = Command::new(env!("CARGO_BIN_EXE_kiste"))
        .args(["bench", "vision", "--quick"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run kiste bench vision");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(r["source"], "cell");
    assert_eq!(r["scanner"]["noise_m"], 0.001);
    let scene = &r["scenes"][0];
    assert_eq!(scene["parcels"], 20, "{scene}");
    let clipped = scene["clipped_points"].as_u64().unwrap();
    assert!(
        (10_000..=15_000).contains(&clipped),
        "{clipped} clipped points"
    );
    let noise = scene["noise_mm"].as_f64().unwrap();
    assert!((0.5..1.5).contains(&noise), "estimated noise {noise} mm");
    // Suction: both methods ran, the accepted fast fits lie on single faces.
    let speed = &r["suction_speed"];
    assert!(speed["reference_ms"].as_f64().unwrap() > 0.0);
    assert!(speed["speedup"].as_f64().unwrap() > 1.0, "{speed}");
    let precision = &r["suction_precision"];
    assert!(precision["accepted"].as_u64().unwrap() > 10, "{precision}");
    assert!(
        precision["precision"].as_f64().unwrap() >= 0.95,
        "{precision}"
    );
    // Localisation from guesses and without: the quick trials land within 1 mm / 0.05°.
    for mode in ["with_guess", "without_guess"] {
        let m = &r["localisation"][mode];
        assert_eq!(m["trials"], 2, "{m}");
        assert_eq!(m["successes"], 2, "{mode}: {m}");
    }
    let c = &r["component"];
    assert!(c["mean_candidates"].as_f64().unwrap() > 0.0, "{c}");
    assert!(c["candidate_precision"].as_f64().unwrap() >= 0.95, "{c}");
    assert_eq!(r["requirements"]["degenerate_inputs"], true);
}
