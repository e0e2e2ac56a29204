//! The runner's bookkeeping when the cell cannot move its arms (`abort_all`).

use coop_protocol::task::{Refusal, TaskOutcome, TaskRequest};
use coop_protocol::{CellMode, Pose};
use nalgebra::{Isometry3, Vector6};

use super::{TaskNews, TaskRunner};
use crate::law::config::{ControllerConfig, Gains};
use crate::law::control_law::Controller;
use crate::task::ValidatedTask;
use crate::task::{TaskConfig, Validated};

pub(super) fn runner() -> TaskRunner {
    let grasps = vec![
        Isometry3::translation(0.0, -0.2, 0.0),
        Isometry3::translation(0.0, 0.2, 0.0),
    ];
    let gains = Gains::critically_damped(10.0, [1.0; 6], [20.0; 6]);
    let controller = Controller::new(ControllerConfig::with_gains(gains), grasps.clone()).unwrap();
    let config = TaskConfig::new(vec![Vector6::new(0.0, -20.0, 0.0, 0.0, 0.0, 0.0)]);
    let g = (Vector6::repeat(100.0), Vector6::repeat(20.0));
    TaskRunner::new(config, grasps, g, controller.state())
}

fn task() -> Validated {
    let pose = Pose::from_isometry(&Isometry3::translation(0.5, 0.0, 0.3));
    Validated::trusted(ValidatedTask {
        request: TaskRequest::carry_to(pose),
        pick: pose,
        holding: false,
        slowdown: Vec::new(),
        end_q: Vec::new(),
        approach_via: Vec::new(),
        retreat_via: Vec::new(),
        world: 0,
        stops: Vec::new(),
    })
}

#[test]
fn a_cell_that_cannot_move_ends_every_waiting_task_with_the_reason() {
    let mut r = runner();
    let (a, _) = r.submit(task(), CellMode::Running, None).unwrap();
    let (b, behind) = r.submit(task(), CellMode::Running, None).unwrap();
    assert_eq!(behind, 1);
    let why = Refusal::new("commands_refused", "commands_refused: arm 1, expired");
    r.abort_all(7, why.clone());
    let ended: Vec<_> = std::iter::from_fn(|| r.poll_news())
        .filter_map(|n| match n {
            TaskNews::Ended(rec) => Some(*rec),
            _ => None,
        })
        .collect();
    assert_eq!(ended.iter().map(|e| e.id).collect::<Vec<_>>(), [a, b]);
    for e in &ended {
        assert_eq!(e.outcome, TaskOutcome::Aborted);
        assert_eq!(e.reason.as_ref().unwrap().check, "commands_refused");
        assert_eq!(e.at_ns, 7);
    }
    // Nothing waits any more; a second call has nothing to end.
    assert!(r.progress(0.0).is_none());
    r.abort_all(8, why);
    assert!(r.poll_news().is_none());
    // A hold refuses new work with its words.
    let refused = r
        .submit(
            task(),
            CellMode::Holding,
            Some("commands_refused: arm 1".into()),
        )
        .unwrap_err();
    assert_eq!(refused.check, "cell_holding");
    assert!(
        refused.detail.contains("commands_refused: arm 1"),
        "{refused:?}"
    );
}

/// The runner reads the supervisor and the estimate and changes neither: a task
/// that starts decides the approach's program (arms on their own: the supervisor
/// holds where the object is, its envelope unwatched), for the core to apply once.
#[test]
fn a_step_that_starts_a_task_returns_its_decisions_and_changes_nothing_else() {
    use crate::core::supervisor::{Supervisor, SupervisorConfig};
    use crate::law::arm_input::ArmInput;
    use crate::law::trajectory::{InternalSchedule, Trajectory};
    use nalgebra::{Matrix6, UnitQuaternion, Vector3};
    let mut r = runner();
    let grasps = [
        Isometry3::translation(0.0, -0.2, 0.0),
        Isometry3::translation(0.0, 0.2, 0.0),
    ];
    let object = Isometry3::translation(0.5, 0.0, 0.3);
    let inputs: Vec<ArmInput> = grasps
        .iter()
        .map(|g| ArmInput {
            pose: object * g,
            twist: Vector6::zeros(),
            lambda: Matrix6::identity() * 3.0,
            mu: Vector6::zeros(),
            wrench: Vector6::zeros(),
        })
        .collect();
    let gains = Gains::critically_damped(10.0, [1.0; 6], [20.0; 6]);
    let mut controller =
        Controller::new(ControllerConfig::with_gains(gains), grasps.to_vec()).unwrap();
    controller.state_mut().update(&inputs);
    let hold = Trajectory::hold(Vector3::new(0.0, 0.0, 0.3), UnitQuaternion::identity());
    let supervisor = Supervisor::new(
        2,
        SupervisorConfig {
            timing: Default::default(),
            internal_blend_s: 0.0,
            hold_internal_fraction: 0.5,
            trip: None,
        },
        hold,
        InternalSchedule::new(1, Vec::new()).unwrap(),
    );
    r.prepare(controller.state(), &inputs);
    let first = r.take_decisions();
    assert!(
        first.program.is_none() && first.watching.is_none(),
        "{first:?}"
    );
    r.submit(task(), CellMode::Running, None).unwrap();
    let before = supervisor.reference().clone();
    r.after_step(
        1_000_000,
        0.001,
        true,
        &supervisor,
        controller.state(),
        &inputs,
    );
    let decided = r.take_decisions();
    assert_eq!(decided.watching, Some(false), "arms on their own");
    let ((trajectory, _), blend) = decided.program.expect("the approach's program");
    assert_eq!(blend, 0.0);
    let start = &trajectory.waypoints()[0];
    assert!((start.position - Vector3::new(0.5, 0.0, 0.3)).norm() < 1e-12);
    assert_eq!(supervisor.reference().position, before.position);
    let again = r.take_decisions();
    assert!(
        again.program.is_none() && again.watching.is_none(),
        "taken once"
    );
}
