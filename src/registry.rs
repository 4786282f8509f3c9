//! The built-in component types of the `kiste` binary and the catalog the deployer validates
//! against (built-in types in-process, external executables through `--describe` and
//! `--check-config`).

use kiste_deployer::catalog::TypeCatalog;
use kiste_realtime::runner::ComponentType;

/// Every built-in component type.
pub fn builtin_types() -> Vec<ComponentType> {
    vec![
        ComponentType::of::<kiste_basic::Ticker>(),
        ComponentType::of::<kiste_basic::Relay>(),
        ComponentType::of::<kiste_basic::TickSink>(),
        ComponentType::of::<kiste_basic::CloudSource>(),
        ComponentType::of::<kiste_basic::CloudSink>(),
        ComponentType::of::<kiste_scene::component::SceneComponent>(),
        ComponentType::of::<kiste_sensors::component::LaserScannerComponent>(),
        ComponentType::of::<kiste_sensors::component::PmdCameraComponent>(),
        ComponentType::of::<kiste_sensors::component_replay::CloudReplayComponent>(),
        ComponentType::of::<kiste_sensors::component_camera::RgbCameraComponent>(),
        ComponentType::of::<kiste_sensors::component_check::CloudCheckComponent>(),
        ComponentType::of::<kiste_vision::component::VisionComponent>(),
        ComponentType::of::<kiste_motion_generator::component::MotionGeneratorComponent>(),
        ComponentType::of::<kiste_path_source::PathSourceComponent>(),
        ComponentType::of::<kiste_robot_sim::component::RobotSimComponent>(),
        ComponentType::of::<kiste_rsi_driver::component::RsiDriverComponent>(),
        ComponentType::of::<kiste_planner::PlannerComponent>(),
        ComponentType::of::<kiste_strategy::StrategyComponent>(),
        ComponentType::of::<kiste_sequencer::SequencerComponent>(),
        ComponentType::of::<kiste_collision_model::component::CollisionModelComponent>(),
        ComponentType::of::<kiste_operator_sim::OperatorSimComponent>(),
    ]
}

/// Looks a built-in type up by name.
pub fn builtin(name: &str) -> Option<ComponentType> {
    builtin_types().into_iter().find(|t| t.name == name)
}

/// The catalog used by `kiste validate` and `kiste deploy`: every built-in type, plus external
/// executables.
pub fn catalog() -> TypeCatalog {
    TypeCatalog::new(builtin_types())
}
