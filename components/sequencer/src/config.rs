//! The sequencer's configuration (RON), checked by [`SequencerConfig::validate`] with errors
//! that name the field.

use kiste_interfaces::robot_faults;
use kiste_realtime::ConfigError;
use serde::{Deserialize, Serialize};

/// Everything the cycle needs to know besides its inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SequencerConfig {
    /// Where the robot scans from and where every pick starts (rad). The planner's retreat
    /// ends there too (configure the planner with the same pose).
    pub scan_pose: [f64; 6],
    /// Further poses a scan takes a frame at, in order, after the one at `scan_pose` (rad);
    /// the plan then starts at the last. For a sensor on the flange whose frames are fused
    /// into one cloud (reference 3.1: the PMD camera's low resolution is made up for by
    /// fusing frames from several poses; configure it to fuse `1 + scan_sweep.len()`
    /// frames). Each move is checked by the planner like every move to the scan pose.
    /// Empty (the default): one scan at `scan_pose`.
    pub scan_sweep: Vec<[f64; 6]>,
    /// Largest joint difference (rad) at which the robot counts as at the scan pose.
    pub scan_pose_tolerance: f64,
    /// Speed scale of the paths to the scan pose, (0, 1]; a plan's paths run at the speed
    /// scale the planner checked them at (its header's).
    pub speed_scale: f64,
    /// Failed attempts in a row after which the operator's help is requested.
    pub max_failures: u32,
    /// Stop (Done) after this many successful picks.
    pub max_picks: Option<u64>,
    /// An empty container ends the job (Done); otherwise the sequencer scans again every
    /// `empty_rescan_period` (a new container may be brought in).
    pub end_on_empty: bool,
    /// Wait between scans of an empty container when `end_on_empty` is false, s.
    pub empty_rescan_period: f64,
    /// With `end_on_empty`: how long an empty-looking container waits for the operator's
    /// answer to "is anything left?" (a help request `NoGrasp` with no failures) before the
    /// job ends, s. A parcel the sensors cannot see (in a wall's shadow) is pointed at
    /// meanwhile and picked. 0: the job ends at once, nobody is asked.
    pub empty_confirm: f64,
    /// Rest at the scan pose before triggering a scan (the arm stops swinging), s.
    pub settle_time: f64,
    /// Longest wait for vacuum-ok after switching the vacuum on at the grasp, s.
    pub vacuum_build_up: f64,
    /// vacuum-ok must be missing this long while carrying before the parcel counts as
    /// lost, s (filters single missed samples).
    pub vacuum_loss_confirm: f64,
    /// Wait after switching the vacuum off at the drop-off before retreating, s.
    pub release_time: f64,
    /// Planning budget sent with every plan request, s.
    pub plan_budget: f64,
    /// How long each stage may take.
    pub timeouts: Timeouts,
    /// A path not taken up by the motion generator (or lost by a restart of it) is sent
    /// again after this long, s.
    pub resend_after: f64,
    /// Paths lost or refused as not ready more often than this in one motion: the motion
    /// fails.
    pub max_resends: u32,
    /// Robot fault bits that stop the cycle (state Failed); the others are logged.
    pub fatal_faults: Vec<FaultBit>,
    /// Longest path the motion generator takes (its `max_waypoints`); longer pieces of a
    /// plan are sent as several paths.
    pub max_path_waypoints: usize,
}

impl Default for SequencerConfig {
    fn default() -> Self {
        SequencerConfig {
            scan_pose: [0.0, -1.3, 1.6, 0.0, 1.3, 0.0],
            scan_sweep: Vec::new(),
            scan_pose_tolerance: 0.01,
            speed_scale: 1.0,
            max_failures: 3,
            max_picks: None,
            end_on_empty: true,
            empty_rescan_period: 10.0,
            empty_confirm: 10.0,
            settle_time: 0.3,
            vacuum_build_up: 1.5,
            vacuum_loss_confirm: 0.1,
            release_time: 0.5,
            plan_budget: 5.0,
            timeouts: Timeouts::default(),
            resend_after: 1.0,
            max_resends: 3,
            fatal_faults: vec![FaultBit::Collision, FaultBit::RsiTimeout],
            max_path_waypoints: 64,
        }
    }
}

/// Stage time-outs, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Timeouts {
    /// From the scan trigger to vision's grasp list.
    pub scan: f64,
    /// From vision's grasp list to the strategy's ranked list.
    pub rank: f64,
    /// From the plan request to the planner's answer (should exceed `plan_budget`).
    pub plan: f64,
    /// Per path sent to the motion generator, until it is done.
    pub motion: f64,
    /// Repeat the help request after this long without an operator's answer (`None`:
    /// ask once and wait).
    pub operator: Option<f64>,
}

impl Default for Timeouts {
    fn default() -> Self {
        Timeouts {
            scan: 20.0,
            rank: 10.0,
            plan: 15.0,
            motion: 60.0,
            operator: None,
        }
    }
}

/// A [`robot_faults`] bit by name, for configs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FaultBit {
    /// `POSITION_LIMIT`.
    PositionLimit,
    /// `VELOCITY_LIMIT`.
    VelocityLimit,
    /// `ACCELERATION_LIMIT`.
    AccelerationLimit,
    /// `DISCONTINUITY`.
    Discontinuity,
    /// `SETPOINT_TIMEOUT`.
    SetpointTimeout,
    /// `RSI_TIMEOUT`.
    RsiTimeout,
    /// `COLLISION`.
    Collision,
    /// `NOT_FOLLOWING`.
    NotFollowing,
}

impl FaultBit {
    /// The bit's value in [`kiste_interfaces::RobotState::faults`].
    pub fn mask(self) -> u32 {
        match self {
            FaultBit::PositionLimit => robot_faults::POSITION_LIMIT,
            FaultBit::VelocityLimit => robot_faults::VELOCITY_LIMIT,
            FaultBit::AccelerationLimit => robot_faults::ACCELERATION_LIMIT,
            FaultBit::Discontinuity => robot_faults::DISCONTINUITY,
            FaultBit::SetpointTimeout => robot_faults::SETPOINT_TIMEOUT,
            FaultBit::RsiTimeout => robot_faults::RSI_TIMEOUT,
            FaultBit::Collision => robot_faults::COLLISION,
            FaultBit::NotFollowing => robot_faults::NOT_FOLLOWING,
        }
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be finite and >= 0, not {v}"),
        ))
    }
}

fn positive(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be finite and > 0, not {v}"),
        ))
    }
}

impl SequencerConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (i, v) in self.scan_pose.iter().enumerate() {
            if !v.is_finite() {
                return Err(ConfigError::new(
                    format!("scan_pose[{i}]"),
                    "must be finite",
                ));
            }
        }
        for (k, pose) in self.scan_sweep.iter().enumerate() {
            if let Some(i) = pose.iter().position(|v| !v.is_finite()) {
                return Err(ConfigError::new(
                    format!("scan_sweep[{k}][{i}]"),
                    "must be finite",
                ));
            }
        }
        positive("scan_pose_tolerance", self.scan_pose_tolerance)?;
        positive("speed_scale", self.speed_scale)?;
        if self.speed_scale > 1.0 {
            return Err(ConfigError::new("speed_scale", "must be <= 1"));
        }
        if self.max_failures == 0 {
            return Err(ConfigError::new("max_failures", "must be >= 1"));
        }
        if self.max_picks == Some(0) {
            return Err(ConfigError::new("max_picks", "must be >= 1 (or None)"));
        }
        positive("empty_rescan_period", self.empty_rescan_period)?;
        non_negative("empty_confirm", self.empty_confirm)?;
        non_negative("settle_time", self.settle_time)?;
        positive("vacuum_build_up", self.vacuum_build_up)?;
        non_negative("vacuum_loss_confirm", self.vacuum_loss_confirm)?;
        non_negative("release_time", self.release_time)?;
        positive("plan_budget", self.plan_budget)?;
        let t = &self.timeouts;
        positive("timeouts.scan", t.scan)?;
        positive("timeouts.rank", t.rank)?;
        positive("timeouts.plan", t.plan)?;
        positive("timeouts.motion", t.motion)?;
        if let Some(o) = t.operator {
            positive("timeouts.operator", o)?;
        }
        if t.plan <= self.plan_budget {
            return Err(ConfigError::new(
                "timeouts.plan",
                format!(
                    "must exceed plan_budget ({} s): the planner may use all of it",
                    self.plan_budget
                ),
            ));
        }
        positive("resend_after", self.resend_after)?;
        if !(1..=100_000).contains(&self.max_path_waypoints) {
            return Err(ConfigError::new(
                "max_path_waypoints",
                "must be in 1..=100000",
            ));
        }
        Ok(())
    }

    /// The fatal fault bits as one mask.
    pub fn fatal_mask(&self) -> u32 {
        self.fatal_faults.iter().fold(0, |m, f| m | f.mask())
    }
}
