//! The internal force the grasps really carry, as a launch sees it: the world's true
//! wrenches (its truth message) mapped the way the coordinator maps the sensors'
//! (its grasp, its inverse, its deflection correction), on the end-effector poses the
//! arms report (the status). It is `sim run`'s truth metric, from messages.

use coop_protocol::CoordinatorStatus;
use coop_protocol::sim_io::WorldTruth;
use coordinator::ArmInput;
use coordinator::law::cooperative_state::rotate6;
use nalgebra::{Matrix6, Vector6};

use crate::scenario::Scenario;

/// The coordinator's cooperative state, fed with the true wrenches.
pub struct TrueInternal {
    controller: coordinator::Controller,
    inputs: Vec<ArmInput>,
}

impl TrueInternal {
    /// The mapping of `scenario`'s coordinator; `None` where its configuration does
    /// not build (the coordinator refuses it too, and says why).
    pub fn of(scenario: &Scenario) -> Option<Self> {
        let config = scenario.coordinator_config();
        let mut controller =
            coordinator::Controller::new(config.controller.clone(), config.grasp_offsets.clone())
                .ok()?;
        controller
            .state_mut()
            .set_grasp_stiffness(config.deflection_correction.as_deref());
        let inputs = config
            .grasp_offsets
            .iter()
            .map(|_| ArmInput {
                pose: nalgebra::Isometry3::identity(),
                twist: Vector6::zeros(),
                lambda: Matrix6::identity(),
                mu: Vector6::zeros(),
                wrench: Vector6::zeros(),
            })
            .collect();
        Some(Self { controller, inputs })
    }

    /// The true internal wrenches ᵃh_r (object frame, per pair) at `status`, from the
    /// grasps' wrenches in `truth`; `None` when either lacks a field it needs (an
    /// older coordinator or world) or the arm counts differ.
    pub fn at(
        &mut self,
        status: &CoordinatorStatus,
        truth: &WorldTruth,
    ) -> Option<&[Vector6<f64>]> {
        let k = self.inputs.len();
        if status.arms.len() != k || truth.arms.len() != k {
            return None;
        }
        for ((input, arm), world) in self.inputs.iter_mut().zip(&status.arms).zip(&truth.arms) {
            let pose = arm.as_ref()?.pose?.to_isometry();
            // The tool-frame wrench turned by the tool's believed attitude, as in `sim
            // run`: a cell whose frame is off the world's as a whole (arm 0's own base
            // error) must not read the squeeze's turn as internal force.
            let r = pose.rotation.to_rotation_matrix();
            input.wrench = rotate6(r.matrix(), &Vector6::from(world.tool_wrench?));
            input.pose = pose;
        }
        if !self
            .inputs
            .iter()
            .all(|a| a.wrench.iter().all(|x| x.is_finite()))
        {
            return None;
        }
        let state = self.controller.state_mut();
        state.update(&self.inputs);
        Some(state.h_r_object())
    }
}
