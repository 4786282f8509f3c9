//! # kiste-interfaces
//!
//! The cell's vocabulary: the `#[repr(C)]` payload types that travel on kiste ports. Every type
//! derives iceoryx2's `ZeroCopySend` with a stable `#[type_name("kiste::...")]`, so processes
//! built from different crates (or languages) agree on it, and the deployer can type-check
//! connections by name, size and alignment.
//!
//! Units are SI (metres, radians, seconds); time stamps are `CLOCK_MONOTONIC` nanoseconds.
//!
//! ```
//! use kiste_interfaces::{PointXYZ, Pose};
//! let p = PointXYZ::new(1.0, 2.0, 3.0);
//! assert_eq!(p.x, 1.0);
//! assert_eq!(Pose::IDENTITY.qw, 1.0);
//! ```

use iceoryx2::prelude::*;

/// Declares a `#[repr(u32)]` wire enum with a checked decoder `from_u32`.
macro_rules! wire_enum {
    ($(#[$meta:meta])* pub enum $name:ident { $($(#[$vmeta:meta])* $variant:ident = $value:literal,)+ }) => {
        $(#[$meta])*
        #[repr(u32)]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vmeta])* $variant = $value,)+
        }

        impl $name {
            /// Decodes the wire value (`None` for an unknown one: data from outside).
            pub fn from_u32(v: u32) -> Option<Self> {
                match v {
                    $($value => Some($name::$variant),)+
                    _ => None,
                }
            }

            /// The variant's name, for logs and reports.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($name::$variant => stringify!($variant),)+
                }
            }
        }
    };
}

pub mod picking;

/// A scalar signal sample, used by the basic demo and test components.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::Tick")]
pub struct Tick {
    /// Counts up by one per sample at the source.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` time the source produced it (ns).
    pub stamp_ns: u64,
    /// The signal value.
    pub value: f64,
}

/// A rigid transform: translation (m) and unit quaternion (x, y, z, w).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::Pose")]
pub struct Pose {
    /// Translation x (m).
    pub x: f64,
    /// Translation y (m).
    pub y: f64,
    /// Translation z (m).
    pub z: f64,
    /// Quaternion x.
    pub qx: f64,
    /// Quaternion y.
    pub qy: f64,
    /// Quaternion z.
    pub qz: f64,
    /// Quaternion w.
    pub qw: f64,
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        qx: 0.0,
        qy: 0.0,
        qz: 0.0,
        qw: 1.0,
    };
}

impl Default for Pose {
    fn default() -> Self {
        Pose::IDENTITY
    }
}

/// One point of a cloud, in the frame named by the cloud's header (metres).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::PointXYZ")]
pub struct PointXYZ {
    /// x (m).
    pub x: f32,
    /// y (m).
    pub y: f32,
    /// z (m).
    pub z: f32,
}

impl PointXYZ {
    /// A point from coordinates.
    pub const fn new(x: f32, y: f32, z: f32) -> Self {
        PointXYZ { x, y, z }
    }

    /// `true` if all coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
}

/// Reference frame of a point cloud.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// The world frame W (robot base unless the cell says otherwise).
    World = 0,
    /// The sensor's own frame.
    Sensor = 1,
}

/// Header of a `PointCloud` sample (slice payload `[PointXYZ]`). Every 3D sensor publishes
/// this same type, so sensors can be swapped by one line of a deployment.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::PointCloudHeader")]
pub struct PointCloudHeader {
    /// When the acquisition ended (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// Scan counter of the sensor.
    pub sequence: u64,
    /// Sensor identifier (a hash of the instance name, or configured).
    pub sensor_id: u32,
    /// A [`Frame`] as `u32`.
    pub frame: u32,
    /// Pose of the sensor in the world frame at acquisition.
    pub sensor_pose: Pose,
    /// Points that were dropped as invalid (NaN, out of range) before publishing.
    pub dropped_points: u64,
}

impl Default for PointCloudHeader {
    fn default() -> Self {
        PointCloudHeader {
            stamp_ns: 0,
            sequence: 0,
            sensor_id: 0,
            frame: Frame::World as u32,
            sensor_pose: Pose::IDENTITY,
            dropped_points: 0,
        }
    }
}

/// Pixel layout of an image sample (see [`ImageHeader::encoding`]).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageEncoding {
    /// Three bytes per pixel, R, G, B, rows top to bottom.
    Rgb8 = 1,
}

/// Header of an `Image` sample (slice payload `[u8]`): the colour camera's frame, row-major,
/// `stride` bytes per row (at least `3 × width` for [`ImageEncoding::Rgb8`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::ImageHeader")]
pub struct ImageHeader {
    /// When the exposure ended (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// Frame counter of the camera.
    pub sequence: u64,
    /// Camera identifier (a hash of its configured id).
    pub camera_id: u32,
    /// An [`ImageEncoding`] as `u32`.
    pub encoding: u32,
    /// Pixels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Bytes per row in the slice.
    pub stride: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Pose T_WK of the camera frame (z optical axis, x right, y down) in the world.
    pub camera_pose: Pose,
}

impl Default for ImageHeader {
    fn default() -> Self {
        ImageHeader {
            stamp_ns: 0,
            sequence: 0,
            camera_id: 0,
            encoding: ImageEncoding::Rgb8 as u32,
            width: 0,
            height: 0,
            stride: 0,
            reserved: 0,
            camera_pose: Pose::IDENTITY,
        }
    }
}

/// A request for one acquisition (a laser scan, a PMD frame series, a camera image, the next
/// replayed file). Sensors whose `trigger` input is connected acquire only on request.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::ScanTrigger")]
pub struct ScanTrigger {
    /// When the request was made (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// Chosen by the requester, for matching requests and results in logs.
    pub request_id: u64,
}

/// [`SceneStateHeader::attached`] when the gripper holds nothing.
pub const NO_PARCEL: u32 = u32::MAX;

/// Header of a `SceneState` sample (slice payload `[ParcelPose]`): the simulated cell's world
/// state as owned by the `scene` component. Simulated sensors apply it to their own copy of
/// the cell before each acquisition. It is ground truth: never wire it to the vision pipeline.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::SceneStateHeader")]
pub struct SceneStateHeader {
    /// When this state was reached (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// Increments by one on every change of the world (parcel moved, attached, released,
    /// settled); a republished unchanged state keeps its version.
    pub version: u64,
    /// Parcels in the slice.
    pub parcels: u32,
    /// Parcels removed from the cell so far (put down at the drop-off).
    pub removed: u32,
    /// Id of the parcel the gripper holds, or [`NO_PARCEL`].
    pub attached: u32,
    /// Parcels an operator took out by hand so far (`picking::HandRemoval`; not in `removed`).
    pub removed_by_hand: u32,
    /// Pose of the gripper's TCP in the world (identity before the robot was seen).
    pub gripper_pose: Pose,
    /// Pose of the container frame (centre of its outer bottom face) in the world.
    pub container_pose: Pose,
}

impl Default for SceneStateHeader {
    fn default() -> Self {
        SceneStateHeader {
            stamp_ns: 0,
            version: 0,
            parcels: 0,
            removed: 0,
            attached: NO_PARCEL,
            removed_by_hand: 0,
            gripper_pose: Pose::IDENTITY,
            container_pose: Pose::IDENTITY,
        }
    }
}

/// Bits of [`ParcelPose::flags`].
pub mod parcel_flags {
    /// The gripper holds this parcel.
    pub const ATTACHED: u32 = 1 << 0;
}

/// One box-shaped parcel of a [`SceneStateHeader`] sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::ParcelPose")]
pub struct ParcelPose {
    /// Stable parcel id (unique in the scene, never reused).
    pub id: u32,
    /// [`parcel_flags`] bits.
    pub flags: u32,
    /// Full edge lengths (x, y, z), metres.
    pub size: [f64; 3],
    /// Mass, kilograms.
    pub mass: f64,
    /// Pose of the parcel's centre in the world.
    pub pose: Pose,
}

/// What the vacuum gripper's cup touches, as the `scene` component sees it: the simulated
/// robot's vacuum seals only when `sealed` is 1.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::GripperContact")]
pub struct GripperContact {
    /// Time of the robot state this contact was computed from (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// 1 when the cup lies on a parcel's top face (or holds a parcel).
    pub sealed: u32,
    /// The parcel under the cup (or held), or [`NO_PARCEL`].
    pub parcel_id: u32,
    /// 1 while the parcel is attached to the gripper.
    pub attached: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Pose of the gripper's TCP (the cup's contact point) in the world.
    pub tcp_pose: Pose,
}

impl Default for GripperContact {
    fn default() -> Self {
        GripperContact {
            stamp_ns: 0,
            sealed: 0,
            parcel_id: NO_PARCEL,
            attached: 0,
            reserved: 0,
            tcp_pose: Pose::IDENTITY,
        }
    }
}

wire_enum! {
    /// What a [`SensorFault`] reports.
    pub enum SensorFaultKind {
        /// A recorded cloud file could not be read; it was skipped.
        CorruptFile = 1,
        /// A simulated acquisition failed (e.g. a flange-mounted sensor without a flange pose).
        AcquisitionFailed = 2,
        /// A scene-state message was inconsistent and was not applied.
        BadWorldState = 3,
        /// A cloud larger than the configured maximum was skipped.
        TooManyPoints = 4,
    }
}

/// Bytes of text a [`SensorFault`] carries.
pub const SENSOR_FAULT_TEXT: usize = 120;

/// A problem a sensor met and survived (the acquisition was skipped), written when it happens
/// so the deployer's port counters count every one.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::SensorFault")]
pub struct SensorFault {
    /// When it happened (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// Faults of this sensor so far, this one included.
    pub total: u64,
    /// A [`SensorFaultKind`] as `u32`.
    pub kind: u32,
    /// Index of the file (replay) or frame concerned, `u32::MAX` if none.
    pub index: u32,
    /// Valid bytes of `text`.
    pub text_len: u32,
    /// The message (UTF-8, truncated), e.g. the file name and the reader's error.
    pub text: [u8; SENSOR_FAULT_TEXT],
}

impl SensorFault {
    /// A fault with `text` truncated on a character boundary to [`SENSOR_FAULT_TEXT`] bytes.
    ///
    /// ```
    /// use kiste_interfaces::{SensorFault, SensorFaultKind};
    /// let f = SensorFault::new(SensorFaultKind::CorruptFile, 2, "scan_03.ply: truncated");
    /// assert_eq!(f.message(), "scan_03.ply: truncated");
    /// ```
    pub fn new(kind: SensorFaultKind, index: u32, text: &str) -> Self {
        let mut end = text.len().min(SENSOR_FAULT_TEXT);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0u8; SENSOR_FAULT_TEXT];
        bytes[..end].copy_from_slice(&text.as_bytes()[..end]);
        SensorFault {
            stamp_ns: 0,
            total: 0,
            kind: kind as u32,
            index,
            text_len: end as u32,
            text: bytes,
        }
    }

    /// The message text (empty if the bytes are not valid UTF-8).
    pub fn message(&self) -> &str {
        let len = (self.text_len as usize).min(SENSOR_FAULT_TEXT);
        std::str::from_utf8(&self.text[..len]).unwrap_or("")
    }
}

impl Default for SensorFault {
    fn default() -> Self {
        SensorFault {
            stamp_ns: 0,
            total: 0,
            kind: 0,
            index: u32::MAX,
            text_len: 0,
            text: [0; SENSOR_FAULT_TEXT],
        }
    }
}

/// The verdict of a cloud-checking consumer on one cloud: how many of its points lie in the
/// expected region (e.g. the container).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::CloudCheck")]
pub struct CloudCheck {
    /// When the check ran (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// The cloud's `sequence`.
    pub sequence: u64,
    /// The cloud's `sensor_id`.
    pub sensor_id: u32,
    /// 1 if the cloud passed.
    pub accepted: u32,
    /// Points in the cloud.
    pub points: u64,
    /// Points inside the region.
    pub inside: u64,
    /// Points with a non-finite coordinate.
    pub non_finite: u64,
}

/// Number of robot axes carried by the motion types.
pub const AXES: usize = 6;

/// Joint positions of all axes (rad).
pub type Joints = [f64; AXES];

wire_enum! {
    /// State of the motion generator, carried in every [`JointSetpoint`].
    pub enum MotionState {
        /// At rest, no path.
        Idle = 0,
        /// Following a path.
        Moving = 1,
        /// Decelerating after a stop command.
        Stopping = 2,
        /// The last path is done; at rest on its last waypoint.
        Done = 3,
        /// The path was aborted; at rest.
        Aborted = 4,
    }
}

/// One set-point of the motion generator, written every cycle (12 ms).
///
/// Position, velocity and acceleration hold at `stamp_ns`; a consumer on another clock (the
/// RSI driver, the simulated robot) evaluates it at its own time `t` by the Taylor expansion
/// `p + v·Δt + a·Δt²/2`, which is continuous and exact to the jerk term.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::JointSetpoint")]
pub struct JointSetpoint {
    /// `CLOCK_MONOTONIC` time the values hold at (ns).
    pub stamp_ns: u64,
    /// Axis positions (rad).
    pub position: Joints,
    /// Axis velocities (rad/s).
    pub velocity: Joints,
    /// Axis accelerations (rad/s²).
    pub acceleration: Joints,
    /// Id of the path being followed (0: none).
    pub path_id: u64,
    /// Index of the waypoint being approached.
    pub waypoint: u32,
    /// A [`MotionState`] as `u32`.
    pub state: u32,
    /// Progress along the whole path, 0..=1.
    pub progress: f64,
}

impl Default for JointSetpoint {
    fn default() -> Self {
        JointSetpoint {
            stamp_ns: 0,
            position: [0.0; AXES],
            velocity: [0.0; AXES],
            acceleration: [0.0; AXES],
            path_id: 0,
            waypoint: 0,
            state: MotionState::Idle as u32,
            progress: 0.0,
        }
    }
}

impl JointSetpoint {
    /// Position at `t_ns` by second-order extrapolation from `stamp_ns` (Δt clamped to ≥ 0).
    ///
    /// ```
    /// use kiste_interfaces::JointSetpoint;
    /// let mut s = JointSetpoint::default();
    /// s.velocity[0] = 1.0;
    /// s.stamp_ns = 1_000_000_000;
    /// let p = s.position_at(1_010_000_000);
    /// assert!((p[0] - 0.01).abs() < 1e-12);
    /// ```
    pub fn position_at(&self, t_ns: u64) -> Joints {
        let dt = t_ns.saturating_sub(self.stamp_ns) as f64 * 1e-9;
        let mut p = self.position;
        for (i, v) in p.iter_mut().enumerate() {
            *v += self.velocity[i] * dt + 0.5 * self.acceleration[i] * dt * dt;
        }
        p
    }
}

/// Fault bits of [`RobotState::faults`].
pub mod robot_faults {
    /// A commanded position beyond a joint limit.
    pub const POSITION_LIMIT: u32 = 1 << 0;
    /// A commanded velocity beyond a limit.
    pub const VELOCITY_LIMIT: u32 = 1 << 1;
    /// A commanded acceleration beyond a limit.
    pub const ACCELERATION_LIMIT: u32 = 1 << 2;
    /// A set-point that jumps away from the actual state.
    pub const DISCONTINUITY: u32 = 1 << 3;
    /// Set-points stopped arriving; the robot brakes or holds.
    pub const SETPOINT_TIMEOUT: u32 = 1 << 4;
    /// Too many late RSI answers: RSI stopped the robot.
    pub const RSI_TIMEOUT: u32 = 1 << 5;
    /// The robot's independent check saw a collision.
    pub const COLLISION: u32 = 1 << 6;
    /// The robot does not take the set-points it is sent (it stopped on its own: a fault or a
    /// halt on the controller's side); reported by the RSI driver, which sees the robot's
    /// commanded position differ from what it sent. Set-points must restart at the actual
    /// position once the robot is at rest again.
    pub const NOT_FOLLOWING: u32 = 1 << 7;
}

/// What the robot (real through the RSI driver, or simulated) reports every cycle.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::RobotState")]
pub struct RobotState {
    /// `CLOCK_MONOTONIC` time of the measurement (ns).
    pub stamp_ns: u64,
    /// Robot cycle counter (RSI: the IPOC).
    pub cycle: u64,
    /// Actual axis positions (rad).
    pub position: Joints,
    /// Actual axis velocities (rad/s).
    pub velocity: Joints,
    /// Actual axis accelerations (rad/s²).
    pub acceleration: Joints,
    /// The set-point the robot is tracking (rad).
    pub commanded: Joints,
    /// Active [`robot_faults`] bits.
    pub faults: u32,
    /// 1 while the vacuum is commanded on.
    pub vacuum_on: u32,
    /// 1 when the vacuum has built up (a part is held).
    pub vacuum_ok: u32,
    /// 1 while the robot moves under external control (RSI running, no fault).
    pub enabled: u32,
    /// Limit violations counted so far.
    pub limit_violations: u64,
    /// Cycles without a fresh set-point so far.
    pub setpoint_timeouts: u64,
    /// Late RSI answers so far (the controller's Delay).
    pub late_answers: u64,
    /// Independent collision checks that failed so far.
    pub collisions: u64,
}

impl Default for RobotState {
    fn default() -> Self {
        RobotState {
            stamp_ns: 0,
            cycle: 0,
            position: [0.0; AXES],
            velocity: [0.0; AXES],
            acceleration: [0.0; AXES],
            commanded: [0.0; AXES],
            faults: 0,
            vacuum_on: 0,
            vacuum_ok: 0,
            enabled: 0,
            limit_violations: 0,
            setpoint_timeouts: 0,
            late_answers: 0,
            collisions: 0,
        }
    }
}

/// How a path treats its intermediate waypoints.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathMode {
    /// Come to rest at every waypoint (straight joint-space segments).
    StopAtEach = 0,
    /// Pass intermediate waypoints with non-zero velocity.
    Blend = 1,
}

/// Header of a `JointPath` sample (slice payload `[Waypoint]`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::PathHeader")]
pub struct PathHeader {
    /// Non-zero id chosen by the sender; echoed in every set-point.
    pub path_id: u64,
    /// Scales velocity, acceleration and jerk limits, 0 < s ≤ 1 (0 means 1).
    pub speed_scale: f64,
    /// A [`PathMode`] as `u32`.
    pub mode: u32,
    /// Reserved, 0.
    pub reserved: u32,
}

/// One waypoint of a joint path.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::Waypoint")]
pub struct Waypoint {
    /// Axis positions (rad).
    pub position: Joints,
}

/// Commands to the motion generator besides paths.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionCommandKind {
    /// Decelerate to rest within the limits, keep the path.
    Stop = 1,
    /// The fastest stop within the limits; drop the path.
    Abort = 2,
    /// Continue a stopped path.
    Resume = 3,
}

/// A command to the motion generator.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::MotionCommand")]
pub struct MotionCommand {
    /// A [`MotionCommandKind`] as `u32`.
    pub kind: u32,
    /// Reserved, 0.
    pub reserved: u32,
}

/// Vacuum gripper command.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::VacuumCommand")]
pub struct VacuumCommand {
    /// 1: suction on, 0: off (release).
    pub on: u32,
}

wire_enum! {
    /// What a [`RobotEvent`] reports.
    pub enum RobotEventKind {
        /// A set-point beyond a position limit (or not finite).
        PositionViolation = 1,
        /// A set-point that would need more than the velocity limit.
        VelocityViolation = 2,
        /// A set-point that would need more than the acceleration limit.
        AccelerationViolation = 3,
        /// The first set-point after a stop was not at the actual position.
        Discontinuity = 4,
        /// Set-points stopped arriving; the robot brakes.
        SetpointTimeout = 5,
        /// An RSI answer missed its cycle.
        RsiLate = 6,
        /// Too many late RSI answers in a row: RSI stopped the robot.
        RsiTimeout = 7,
        /// An axis left its position range while braking.
        PositionLimit = 8,
        /// The robot's independent check found a link, the gripper or the held parcel in
        /// collision with the true scene (`value`: 0; `axis`: not axis specific).
        Collision = 9,
    }
}

/// One incident at the robot (a limit violation, a set-point timeout, a late RSI answer),
/// written when it happens, so that observers and the deployer's port counters see every one
/// even between two [`RobotState`] samples.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::RobotEvent")]
pub struct RobotEvent {
    /// `CLOCK_MONOTONIC` time of the robot cycle it happened in (ns).
    pub stamp_ns: u64,
    /// Robot cycle counter (RSI: the IPOC).
    pub cycle: u64,
    /// A [`RobotEventKind`] as `u32`.
    pub kind: u32,
    /// 0-based axis concerned, `u32::MAX` when not axis specific.
    pub axis: u32,
    /// Running total of this event's counter (violations, timeouts or late answers so far).
    pub total: u64,
    /// The offending value where one exists (rad, rad/s or rad/s²), else 0.
    pub value: f64,
}

wire_enum! {
    /// Why the motion generator refused a path or a command.
    pub enum PathRejectReason {
        /// The path has no waypoints.
        Empty = 1,
        /// More waypoints than the configured maximum.
        TooManyWaypoints = 2,
        /// `speed_scale` not in (0, 1].
        SpeedScale = 3,
        /// A waypoint that is not finite or outside the joint range.
        Waypoint = 4,
        /// No trajectory could be planned.
        Plan = 5,
        /// Written before the generator (re)started (a replayed old sample).
        Stale = 6,
        /// `mode` is not a [`PathMode`].
        Mode = 7,
        /// The generator is not following the robot yet (waiting for its actual state).
        NotReady = 8,
        /// `Resume` without a stopped path.
        NothingToResume = 9,
        /// A [`MotionCommand`] whose `kind` is unknown.
        UnknownCommand = 10,
    }
}

/// A path or command the motion generator refused; the motion is unchanged by it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::PathRejection")]
pub struct PathRejection {
    /// `CLOCK_MONOTONIC` time of the refusal (ns).
    pub stamp_ns: u64,
    /// Id of the refused path (0 for a command).
    pub path_id: u64,
    /// A [`PathRejectReason`] as `u32`.
    pub reason: u32,
    /// Index of the offending waypoint, `u32::MAX` if none.
    pub waypoint: u32,
    /// 0-based offending axis, `u32::MAX` if none.
    pub axis: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// The offending value (waypoint coordinate, count or speed scale), else 0.
    pub value: f64,
    /// Refusals so far, this one included.
    pub total: u64,
}

/// A path that reached its last waypoint, reported by the component that sent it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::PathDone")]
pub struct PathDone {
    /// `CLOCK_MONOTONIC` time the completion was seen (ns).
    pub stamp_ns: u64,
    /// Id of the completed path.
    pub path_id: u64,
    /// Time from sending the path to seeing it done (s).
    pub duration_s: f64,
    /// Paths completed so far, this one included.
    pub completed: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_are_stable() {
        // The names are part of the wire contract: changing one breaks deployed peers.
        unsafe {
            assert_eq!(<Tick as ZeroCopySend>::type_name(), "kiste::Tick");
            assert_eq!(<PointXYZ as ZeroCopySend>::type_name(), "kiste::PointXYZ");
            assert_eq!(
                <PointCloudHeader as ZeroCopySend>::type_name(),
                "kiste::PointCloudHeader"
            );
        }
        assert_eq!(std::mem::size_of::<PointXYZ>(), 12);
    }

    #[test]
    fn cell_type_names_and_text_are_stable() {
        unsafe {
            assert_eq!(
                <SceneStateHeader as ZeroCopySend>::type_name(),
                "kiste::SceneStateHeader"
            );
            assert_eq!(
                <ParcelPose as ZeroCopySend>::type_name(),
                "kiste::ParcelPose"
            );
            assert_eq!(
                <ImageHeader as ZeroCopySend>::type_name(),
                "kiste::ImageHeader"
            );
            assert_eq!(
                <SensorFault as ZeroCopySend>::type_name(),
                "kiste::SensorFault"
            );
        }
        // Truncation keeps whole characters.
        let long = "ä".repeat(SENSOR_FAULT_TEXT);
        let f = SensorFault::new(SensorFaultKind::CorruptFile, 0, &long);
        assert_eq!(f.message().len(), SENSOR_FAULT_TEXT);
        assert!(f.message().chars().all(|c| c == 'ä'));
        assert_eq!(
            SensorFaultKind::from_u32(f.kind),
            Some(SensorFaultKind::CorruptFile)
        );
        assert_eq!(SensorFaultKind::from_u32(99), None);
    }
}
