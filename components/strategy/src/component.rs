//! The `strategy` component: [`Strategy`] on ports.
//!
//! | port | direction | payload | |
//! |---|---|---|---|
//! | `grasps` | input | `GraspListHeader` + `[GraspCandidate]` | vision's candidates |
//! | `snapshot` | input, optional | `CollisionSnapshotHeader` + `[CollisionBox]` | the collision model's snapshot |
//! | `ranked` | output | `GraspListHeader` + `[GraspCandidate]` | filtered and ranked, best first |
//!
//! One ranked list is written per grasp list, with vision's header (status, cloud sequence,
//! container pose) and `candidates`, `stamp_ns`, `compute_s` of the strategy. A list whose
//! status is not `Ok` is passed on with no candidates, so the sequencer sees every outcome.
//! With `collision.enabled` and `snapshot` connected, the strategy waits up to
//! `collision.snapshot_wait` for the snapshot of the same cloud before ranking; later it
//! ranks without the collision filter and says so.

use std::time::Instant;

use kiste_interfaces::picking::{
    CollisionBox, CollisionSnapshotHeader, GraspCandidate, GraspListHeader, VisionStatus,
};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Ports, Read, SliceInput, SliceOutput,
};
use nalgebra::Isometry3;

use crate::collision::{SnapshotCollision, SnapshotOf};
use crate::config::{ContainerShape, StrategyConfig};
use crate::rank::{CollisionFilter, Strategy};

/// What to do with a grasp list when the collision filter is active.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SnapshotDecision {
    /// The snapshot of the list's cloud is there: rank with the collision filter.
    RankWithFilter,
    /// Not yet: keep the list and wait.
    Wait,
    /// Waited long enough, or nothing to check (the list is not `Ok`): rank without it.
    RankWithoutFilter,
}

/// Decides for a grasp list whose cloud's snapshot may not have arrived yet: the snapshot
/// applied last (`snapshot`) must come from the same cloud (sequence and stamp); the list
/// waits at most `wait_s` (it has waited `waited_ns`).
pub fn snapshot_decision(
    list: &GraspListHeader,
    snapshot: Option<SnapshotOf>,
    waited_ns: u64,
    wait_s: f64,
) -> SnapshotDecision {
    if list.status != VisionStatus::Ok as u32 || list.candidates == 0 {
        return SnapshotDecision::RankWithoutFilter;
    }
    let matched = snapshot.is_some_and(|s| {
        s.cloud_sequence == list.cloud_sequence && s.cloud_stamp_ns == list.cloud_stamp_ns
    });
    if matched {
        SnapshotDecision::RankWithFilter
    } else if waited_ns >= (wait_s * 1e9) as u64 {
        SnapshotDecision::RankWithoutFilter
    } else {
        SnapshotDecision::Wait
    }
}

/// A grasp list waiting to be ranked.
#[derive(Debug, Clone)]
struct Pending {
    header: GraspListHeader,
    candidates: Vec<GraspCandidate>,
    received_ns: u64,
}

/// The `strategy` component (see the module documentation).
pub struct StrategyComponent {
    config: StrategyConfig,
    grasps: SliceInput<GraspListHeader, GraspCandidate>,
    snapshot: SliceInput<CollisionSnapshotHeader, CollisionBox>,
    ranked: SliceOutput<GraspListHeader, GraspCandidate>,
    strategy: Option<Strategy>,
    collision: Option<SnapshotCollision>,
    pending: Option<Pending>,
    out: Vec<GraspCandidate>,
    lists: u64,
}

/// The container shape and the robot's base frame (`robot_base.pose`) of a cell file.
pub fn container_from_cell(path: &str) -> Result<(ContainerShape, Isometry3<f64>), String> {
    let desc = kiste_scene::CellDescription::load(std::path::Path::new(path))
        .map_err(|e| format!("cell: {e}"))?;
    let base = desc
        .robot_base
        .pose
        .to_isometry("robot_base.pose")
        .map_err(|e| format!("cell: {e}"))?;
    Ok((
        ContainerShape {
            inner_size: desc.container.inner_size,
            wall_thickness: desc.container.wall_thickness,
            open_side: desc.container.open_side,
        },
        base,
    ))
}

impl StrategyComponent {
    fn publish(&mut self, p: &Pending, filter: bool, now_ns: u64) -> Result<(), ComponentError> {
        let Some(strategy) = &self.strategy else {
            return Err(ComponentError::fatal("update before configure"));
        };
        let started = Instant::now();
        self.out.clear();
        let status = VisionStatus::from_u32(p.header.status);
        if status == Some(VisionStatus::Ok) {
            let collision = self
                .collision
                .as_ref()
                .filter(|_| filter)
                .map(|c| c as &dyn CollisionFilter);
            let ranking = strategy.rank(&p.header, &p.candidates, collision);
            self.out.extend(ranking.candidates());
            tracing::info!(
                cloud = p.header.cloud_sequence,
                input = p.candidates.len(),
                ranked = self.out.len(),
                "ranked; dropped {}",
                ranking.dropped
            );
            if ranking.bad_container_pose {
                tracing::warn!("grasp list with an unusable container pose: position terms 0");
            }
        } else {
            tracing::info!(
                cloud = p.header.cloud_sequence,
                "vision status {}: passed on without candidates",
                status.map_or("unknown", |s| s.as_str())
            );
        }
        let mut header = p.header;
        header.candidates = self.out.len() as u32;
        header.stamp_ns = now_ns;
        header.compute_s = started.elapsed().as_secs_f64();
        self.lists += 1;
        // A failed write is counted as dropped by the port.
        let _ = self.ranked.write(header, &self.out);
        Ok(())
    }
}

impl Component for StrategyComponent {
    const TYPE: &'static str = "strategy";
    const SUMMARY: &'static str = "drops grasp candidates outside the workspace, without IK, too \
                                   steep or in collision, ranks the rest by a quality function";
    type Config = StrategyConfig;

    fn default_activity() -> Activity {
        Activity::Triggered {
            by: vec!["grasps".into(), "snapshot".into()],
            timeout_ms: Some(100.0),
        }
    }

    fn check_config(c: &StrategyConfig) -> Result<(), ConfigError> {
        c.validate()?;
        if c.quality.len() > crate::rank::MAX_TERMS {
            return Err(ConfigError::new(
                "quality",
                format!("at most {} terms", crate::rank::MAX_TERMS),
            ));
        }
        Ok(())
    }

    fn new(ports: &mut Ports, config: StrategyConfig) -> Result<Self, ComponentError> {
        Ok(StrategyComponent {
            grasps: ports.slice_input("grasps")?,
            snapshot: ports.optional_slice_input("snapshot")?,
            ranked: ports.slice_output("ranked", config.max_candidates.max(1))?,
            out: Vec::with_capacity(config.max_candidates),
            config,
            strategy: None,
            collision: None,
            pending: None,
            lists: 0,
        })
    }

    fn configure(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        let mut strategy =
            Strategy::new(self.config.clone()).map_err(|e| ComponentError::new(e.to_string()))?;
        if let Some(cell) = &self.config.cell {
            let (container, base) = container_from_cell(cell).map_err(ComponentError::new)?;
            strategy.set_container(container);
            strategy.set_base(base);
        }
        self.strategy = Some(strategy);
        self.collision = None;
        if self.config.collision.enabled && self.snapshot.is_connected() {
            let Some(cell) = &self.config.cell else {
                return Err(ComponentError::new(
                    "collision.enabled with `snapshot` connected needs `cell` (the cell file \
                     the collision model is built from)",
                ));
            };
            self.collision = Some(
                SnapshotCollision::load(cell, &self.config.collision)
                    .map_err(|e| ComponentError::new(format!("collision model: {e}")))?,
            );
        } else if self.config.collision.enabled {
            tracing::warn!("collision filter enabled but `snapshot` not connected: not checked");
        }
        Ok(())
    }

    fn start(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        self.ranked.update_connections();
        Ok(())
    }

    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        if let Read::New(msg) = self.grasps.read() {
            let n = (msg.header.candidates as usize).min(msg.data.len());
            if n != msg.data.len() || msg.header.candidates as usize != msg.data.len() {
                tracing::warn!(
                    "grasp list header announces {} candidates, the slice holds {}: using {n}",
                    msg.header.candidates,
                    msg.data.len()
                );
            }
            if self.pending.is_some() {
                tracing::warn!("a grasp list was replaced by a newer one before ranking");
            }
            self.pending = Some(Pending {
                header: *msg.header,
                candidates: msg.data[..n].to_vec(),
                received_ns: cx.now_ns,
            });
        }
        if let Read::New(msg) = self.snapshot.read()
            && let Some(c) = &mut self.collision
        {
            match c.apply(msg.header, msg.data) {
                Ok(of) => tracing::debug!(
                    version = of.version,
                    cloud = of.cloud_sequence,
                    "snapshot applied"
                ),
                Err(e) => tracing::warn!("snapshot refused: {e}"),
            }
        }
        let Some(p) = self.pending.take() else {
            return Ok(());
        };
        let decision = match &self.collision {
            None => SnapshotDecision::RankWithoutFilter,
            Some(c) => snapshot_decision(
                &p.header,
                c.snapshot(),
                cx.now_ns.saturating_sub(p.received_ns),
                self.config.collision.snapshot_wait,
            ),
        };
        let filter = match decision {
            SnapshotDecision::Wait => {
                self.pending = Some(p);
                return Ok(());
            }
            SnapshotDecision::RankWithFilter => true,
            SnapshotDecision::RankWithoutFilter => {
                if self.collision.is_some() && p.header.status == VisionStatus::Ok as u32 {
                    tracing::warn!(
                        cloud = p.header.cloud_sequence,
                        "no snapshot of this cloud within collision.snapshot_wait: ranked \
                         without the collision filter"
                    );
                }
                false
            }
        };
        self.publish(&p, filter, cx.now_ns)
    }

    fn stop(&mut self, _cx: &Context) {
        tracing::info!("strategy stopped: {} lists ranked", self.lists);
    }

    fn cleanup(&mut self, _cx: &Context) {
        self.strategy = None;
        self.collision = None;
        self.pending = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_list_waits_for_the_snapshot_of_its_own_cloud() {
        let list = GraspListHeader {
            cloud_sequence: 5,
            cloud_stamp_ns: 77,
            candidates: 3,
            ..GraspListHeader::default()
        };
        let of = |seq, stamp| {
            Some(SnapshotOf {
                version: 9,
                cloud_sequence: seq,
                cloud_stamp_ns: stamp,
            })
        };
        use SnapshotDecision::*;
        assert_eq!(snapshot_decision(&list, of(5, 77), 0, 2.0), RankWithFilter);
        assert_eq!(snapshot_decision(&list, None, 0, 2.0), Wait);
        // An older snapshot, or one of a restarted sensor's cloud with the same sequence.
        assert_eq!(
            snapshot_decision(&list, of(4, 70), 1_000_000_000, 2.0),
            Wait
        );
        assert_eq!(
            snapshot_decision(&list, of(5, 12), 1_000_000_000, 2.0),
            Wait
        );
        assert_eq!(
            snapshot_decision(&list, of(4, 70), 2_000_000_000, 2.0),
            RankWithoutFilter
        );
        // Nothing to check: passed on at once.
        let empty = GraspListHeader {
            status: VisionStatus::EmptyContainer as u32,
            ..list
        };
        assert_eq!(snapshot_decision(&empty, None, 0, 2.0), RankWithoutFilter);
        let none = GraspListHeader {
            candidates: 0,
            ..list
        };
        assert_eq!(snapshot_decision(&none, None, 0, 2.0), RankWithoutFilter);
    }
}
