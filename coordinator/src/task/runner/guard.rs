//! The runner's limits: a stage's motion checked against the task's and the arms'
//! bounds before it starts, and every joint's speed watched while it runs.
//!
//! Part of `impl TaskRunner`: `guard_joints`; inside, `over_limits`.

use super::*;

impl TaskRunner {
    /// The guard of a moving stage about to start, independent of validation: its
    /// reference within the task's and the cell's bounds (the object), or the arms'
    /// own (each arm's move); the reason to abort if not.
    pub(super) fn over_limits(&self, stage: &Stage) -> Option<Refusal> {
        let c = self.current.as_ref()?;
        let cell = &self.config.cell_limits;
        let (paths, limits, arm) = match stage {
            Stage::Carry { path, .. }
            | Stage::Survey {
                path: Some(path), ..
            } => (
                std::slice::from_ref(path),
                tighter(&c.request.limits, cell),
                false,
            ),
            Stage::Lower { path, .. } => (
                std::slice::from_ref(path),
                tighter(&c.plan.slow, cell),
                false,
            ),
            Stage::Approach { paths }
            | Stage::OntoGrasp { paths }
            | Stage::Retreat { paths }
            | Stage::Survey { paths, .. } => (paths.as_slice(), self.config.arm_limits, true),
            _ => return None,
        };
        paths.iter().enumerate().find_map(|(i, p)| {
            let why = broken_bound(p, &limits)?;
            Some(Refusal {
                phase: Some(stage.phase()),
                arm: arm.then_some(i as u16),
                ..Refusal::new(
                    "over_limit",
                    if arm {
                        format!("arm {i}'s planned move: {why}")
                    } else {
                        format!("the object's planned path: {why}")
                    },
                )
            })
        })
    }

    /// The guard each step, before [`after_step`](Self::after_step): the joint
    /// speeds this step's reference asks of every arm — q̇ = J⁺ v for its tool's
    /// reference twist v (the object's reference moved to the grasp, or the arm's
    /// own), J its latest Jacobian (`jacobians(i)`: 6 × n, row-major) — within each
    /// joint's limit (`TaskConfig::joint_speed_limits`). Over one, the task brakes to
    /// a stop and is aborted `over_limit`, naming the arm and joint. A brake, a hold
    /// or a singular J (the supervisor's business) is not checked.
    pub fn guard_joints<'a>(
        &mut self,
        t: f64,
        supervisor: &Supervisor,
        arms: usize,
        jacobians: impl Fn(usize) -> Option<&'a [f64]>,
    ) {
        if self.guard_trip.is_some()
            || self.current.is_none()
            || self.config.joint_speed_limits.len() != arms
        {
            return;
        }
        let moving = matches!(
            self.stage,
            Stage::Approach { .. }
                | Stage::OntoGrasp { .. }
                | Stage::Retreat { .. }
                | Stage::Carry { .. }
                | Stage::Lower { .. }
                | Stage::Survey { .. }
        );
        if !moving {
            return;
        }
        let r = supervisor.reference();
        let rot = r.orientation;
        for i in 0..arms {
            let Some(jac) = jacobians(i) else {
                continue;
            };
            let twist = if self.stage.law() == Law::PerArm {
                self.arm_reference(i, t).twist
            } else {
                let w = r.twist.fixed_rows::<3>(3).into_owned();
                let arm = rot * self.grasp_offsets[i].translation.vector;
                let v = r.twist.fixed_rows::<3>(0) + w.cross(&arm);
                Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
            };
            let limits = &self.config.joint_speed_limits[i];
            let n = limits.len();
            if jac.len() != 6 * n {
                continue;
            }
            self.rates.resize(n, 0.0);
            if arm_dynamics::min_norm_joint_rates(
                n,
                |row, k| jac[row * n + k],
                &twist,
                &mut self.rates,
            )
            .is_none()
            {
                continue;
            }
            let over = (0..n).find(|&k| self.rates[k].abs() > limits[k] * (1.0 + 1e-9));
            if let Some(k) = over {
                self.guard_trip = Some(Refusal {
                    phase: Some(self.phase()),
                    arm: Some(i as u16),
                    ..Refusal::new(
                        "over_limit",
                        format!(
                            "the reference would turn arm {i}'s joint {k} at {:.3}, above its limit {:.3}",
                            self.rates[k].abs(),
                            limits[k]
                        ),
                    )
                });
                return;
            }
        }
    }
}

/// The smaller of two limits, bound by bound.
pub(super) fn tighter(a: &MotionLimits, b: &MotionLimits) -> MotionLimits {
    MotionLimits {
        speed: a.speed.min(b.speed),
        acceleration: a.acceleration.min(b.acceleration),
        angular_speed: a.angular_speed.min(b.angular_speed),
        angular_acceleration: a.angular_acceleration.min(b.angular_acceleration),
    }
}

/// The first bound `path`'s reference would break, in words (a relative margin of
/// 1e-9 absorbs rounding).
pub(super) fn broken_bound(path: &Trajectory, limits: &MotionLimits) -> Option<String> {
    let peaks = path.peak_rates();
    let bounds = [
        ("speed", limits.speed, "m/s"),
        ("acceleration", limits.acceleration, "m/s²"),
        ("angular speed", limits.angular_speed, "rad/s"),
        (
            "angular acceleration",
            limits.angular_acceleration,
            "rad/s²",
        ),
    ];
    peaks
        .iter()
        .zip(bounds)
        // NaN is over every bound.
        .find(|(p, (_, b, _))| {
            !matches!(
                (**p).partial_cmp(&(b * (1.0 + 1e-9))),
                Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
            )
        })
        .map(|(p, (name, b, unit))| format!("its {name} would reach {p:.3} {unit}, above {b:.3}"))
}
