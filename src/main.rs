//! `kiste`: the deployer CLI and every built-in component in one multi-call binary.
//!
//! The deployer runs each component instance as its own process by calling this same binary
//! as `kiste component <type> --spec FILE`; `kiste --help` lists the commands.

mod args;
mod bench;
mod commands;
mod registry;

use std::process::ExitCode;

/// Real-time sections (the periodic and free-running loops of component processes) allocate
/// from a pre-allocated TLSF pool; everything else uses the system allocator.
#[global_allocator]
static ALLOC: kiste_realtime::alloc::RtAllocator = kiste_realtime::alloc::RtAllocator::new();

const USAGE: &str = "\
kiste — a real-time component system for robot unloading and bin-picking cells

usage:
  kiste validate FILE                       check a deployment; exit 0 or print every error
  kiste deploy FILE [--duration D] [--report FILE.json] [--name NAME] [--chaos SPEC] [--refill] [--quiet]
                                            run a deployment until Ctrl-C, `kiste stop` or D
  kiste status [DEPLOYMENT] [--json]        components, states, pids, restarts, loop statistics
  kiste stop DEPLOYMENT                     stop a running deployment
  kiste swap DEPLOYMENT COMPONENT --type TYPE [--config FILE] [--executable EXE]
                                            replace a running component, the rest keeps running
  kiste echo DEPLOYMENT COMPONENT.PORT [--count N]
                                            print every message on an output port
  kiste components [TYPE]                   built-in component types and their ports
  kiste component TYPE (--describe | --check-config FILE | --spec FILE)
                                            run one component instance (used by the deployer)
  kiste bench ipc [--samples N]             kiste ports vs raw iceoryx2, 64 B and 100k-point cloud
  kiste bench cell [--runs N]               laser scan, PMD frame and 40-parcel settling times
  kiste bench collision [--points N] [--checks N]  collision snapshot build time, checks/s (KR 150)
  kiste bench planner [--queries N] [--seed S] [--budget S] [--cell FILE] [--gripper TOOL.ron]
                                            pick planning: solved, time to first solution, path lengths
  kiste bench reach DEPLOYMENT.ron [--grid NXxNY] [--heights H,H] [--budget S]
                                            where the deployed planner can pick a lone parcel
  kiste bench loop [--duration D] [--plot FILE.svg]
                                            the 12 ms loop of motion-rsi beside cyclictest
  kiste bench trajectory [--cases N] [--seed S]
                                            trajectory calculation times and durations
  kiste scene generate CELL.ron -o SCENE.ron
                                            fill the container with physics, write the settled scene
  kiste scene capture DEPLOYMENT -o SCENE.ron [--component NAME] [--timeout D]
                                            a running cell's parcels where they are now, as a scene
  kiste scan --scene SCENE --sensor CONFIG -o OUT.ply [--truth TRUTH.ron]
             [--flange x,y,z,roll,pitch,yaw | --joints a1,...,a6]
                                            one simulated scan to PLY/PCD (and its ground truth)
  kiste render --scene SCENE --camera CONFIG -o VIEW.png
                                            one simulated camera image
  kiste locate --cloud SCAN.ply (--container FILE.ron | --model FRAME.ply)
               [--init x,y,z,roll,pitch,yaw] [--sensor x,y,z] [--json] [--clip-out FILE.ply]
                                            container pose in a scan (position, quaternion, rms)
  kiste grasps --cloud CLOUD.ply --gripper FILE.ron [--tries N] [--seed S] [--json]
               [--container FILE.ron [--init POSE]] [--sensor x,y,z]
                                            suction grasp candidates, sorted by fitting error
  kiste bench vision [--seed S] [--quick]   vision library benchmark (localisation, grasps)

durations: 500ms, 30s, 10m, 1h (a plain number is seconds)
environment: RUST_LOG filters component logs; KISTE_RUN_DIR (default /tmp/kiste) holds run state
";

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let Some(cmd) = argv.first() else {
        eprint!("{USAGE}");
        return ExitCode::from(2);
    };
    let rest = &argv[1..];
    let code = match cmd.as_str() {
        "validate" => commands::deploy::validate(rest),
        "deploy" => commands::deploy::deploy(rest),
        "status" => commands::inspect::status(rest),
        "stop" => commands::inspect::stop(rest),
        "swap" => commands::inspect::swap(rest),
        "components" => commands::inspect::components(rest),
        "component" => commands::inspect::component(rest),
        "echo" => commands::echo::echo(rest),
        "bench" => bench::run(rest),
        "scene" => commands::cell::scene(rest),
        "scan" => commands::cell::scan(rest),
        "render" => commands::cell::render(rest),
        "locate" => commands::vision::locate(rest),
        "grasps" => commands::vision::grasps(rest),
        "-h" | "--help" | "help" => {
            print!("{USAGE}");
            0
        }
        other => {
            eprintln!("kiste: unknown command '{other}'\n\n{USAGE}");
            2
        }
    };
    ExitCode::from(code.clamp(0, 255) as u8)
}
