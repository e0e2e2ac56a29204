//! The contacts a task makes on purpose, stage by stage: the clearance monitor's
//! allowed-collision rules depend on them (`docs/safety.md`).

use coop_collision::Contacts;
use coop_protocol::task::Phase;
use nalgebra::Isometry3;

use super::{Stage, TaskRunner};

impl TaskRunner {
    /// The contacts the task makes on purpose at stage time `t`, the object at
    /// `object`: the grippers touch the object from the last move onto the grasp
    /// until the retreat ends; the object touches its support except while carried
    /// past the lift (the carry's first leg) and held — unless, held, it lies within
    /// the lowering's search depth of a support (a place that found no support leaves
    /// it there, pressed into where the cell believed one).
    pub fn contacts(&self, t: f64, object: &Isometry3<f64>) -> Contacts {
        let gripping = match &self.stage {
            Stage::Idle | Stage::Approach { .. } | Stage::Survey { path: None, .. } => false,
            Stage::Braking { resume, .. } | Stage::Paused { resume } => {
                !matches!(resume.phase(), Phase::Approach | Phase::Calibrate)
            }
            _ => true,
        };
        let resting = match &self.stage {
            Stage::Carry { path, .. } => path.waypoints().get(1).is_some_and(|w| t <= w.time),
            Stage::HoldObject => self.near_support(object),
            Stage::Survey { path: Some(_), .. } => false,
            Stage::Braking { resume, .. } | Stage::Paused { resume } => {
                !matches!(resume.phase(), Phase::Carry | Phase::Holding)
            }
            _ => true,
        };
        Contacts { gripping, resting }
    }

    /// The object at `pose` lies on a support, within the lowering's search depth.
    fn near_support(&self, pose: &Isometry3<f64>) -> bool {
        let c = &self.config;
        c.object_size.is_some_and(|size| {
            crate::task::support::rests_on(pose, &size, &c.supports, c.press + 1e-3).is_ok()
        })
    }

    /// Whether where the object is, relative to the arms, is known: not while the
    /// grippers close and squeeze before the contact is confirmed — the arms press
    /// in to find it, and a grasp beside it (a missed grasp) is the squeeze's own
    /// check to find, not the clearance monitor's — nor while the arms open and back
    /// off from a missed grasp (it is not where it was believed).
    pub fn object_known(&self) -> bool {
        let missed = self
            .current
            .as_ref()
            .and_then(|c| c.reason.as_ref())
            .is_some_and(|r| r.check == "missed_grasp");
        match &self.stage {
            Stage::Close | Stage::Squeeze => false,
            Stage::Open | Stage::Retreat { .. } => !missed,
            Stage::Braking { resume, .. } | Stage::Paused { resume } => {
                resume.phase() != Phase::Grasp
            }
            _ => true,
        }
    }

    /// Whether the arms hold the object (contact confirmed: carried, lowered,
    /// settled, until the squeeze is off): the estimate is where it is; otherwise it
    /// lies where [`Self::object`] says (which a placing task updates as it lets go).
    pub fn holds_object(&self) -> bool {
        match &self.stage {
            Stage::Relax { .. }
            | Stage::Carry { .. }
            | Stage::Lower { .. }
            | Stage::Settle
            | Stage::Unsqueeze
            | Stage::HoldObject
            | Stage::Survey { path: Some(_), .. } => true,
            Stage::Braking { resume, .. } | Stage::Paused { resume } => {
                matches!(resume.phase(), Phase::Carry | Phase::Place | Phase::Holding)
            }
            _ => false,
        }
    }
}
