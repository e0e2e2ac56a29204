//! The runner's calibrations: a validated calibration's stops turned into moves —
//! each arm on its own (wrist) or the object (bases, payload), every leg
//! rest-to-rest within its limits and as slow as validated, then a wait (the
//! settle) and a window of rest in which the survey measures —, what each step gives
//! the survey, and the report at the end. A wrist calibration's result is kept: the
//! payload's wrenches are corrected with it.
//!
//! Part of `impl TaskRunner`: `observe_wrists`; inside, `begin_calibration`,
//! `gather`, `after_survey`.

use super::*;
use crate::law::trajectory::{Timing, Waypoint};
use crate::task::plan::slowest_leg;
use crate::task::survey::{Step, Survey, WristCorrection};
use coop_protocol::calibration::{CalibrationReport, Procedure};

/// Waypoints through `stops` from `from`, leg k timed by `duration(k, from, to)`
/// and followed by a rest of `rest` s (a repeated waypoint); the windows of rest
/// after each leg's `settle`.
fn with_rests(
    from: &[Isometry3<f64>],
    stops: &[Vec<Isometry3<f64>>],
    (settle, rest): (f64, f64),
    mut duration: impl FnMut(usize, &[Isometry3<f64>], &[Isometry3<f64>]) -> f64,
) -> (Vec<Vec<Waypoint>>, Vec<(f64, f64)>) {
    let point = |time: f64, p: &Isometry3<f64>| Waypoint {
        time,
        position: p.translation.vector,
        orientation: p.rotation,
    };
    let mut paths: Vec<Vec<Waypoint>> = from.iter().map(|p| vec![point(0.0, p)]).collect();
    let mut windows = Vec::with_capacity(stops.len());
    let (mut t, mut last) = (0.0, from.to_vec());
    for (k, stop) in stops.iter().enumerate() {
        t += duration(k, &last, stop).max(1e-3);
        for (w, p) in paths.iter_mut().zip(stop) {
            w.push(point(t, p));
        }
        if rest > 0.0 {
            windows.push((t + settle, t + rest));
            t += rest;
            for (w, p) in paths.iter_mut().zip(stop) {
                w.push(point(t, p));
            }
        }
        last.clone_from(stop);
    }
    (paths, windows)
}

/// The squeeze `request` asks, or the cell's.
pub(super) fn squeeze_of(request: &TaskRequest, default: &[Vector6<f64>]) -> Vec<Vector6<f64>> {
    if request.squeeze.is_empty() {
        default.to_vec()
    } else {
        request.squeeze.iter().map(|s| Vector6::from(*s)).collect()
    }
}

impl TaskRunner {
    /// This step's raw wrist readings (tip frame; None: an agent that sends none),
    /// before [`Self::after_step`]: what a calibration measures.
    pub fn observe_wrists(&mut self, reading: impl Fn(usize) -> Option<[f64; 6]>) {
        for (i, r) in self.raw_wrists.iter_mut().enumerate() {
            *r = reading(i).map(Vector6::from);
        }
    }

    /// Starts calibration `id` from where the cell is (the object at `pick`).
    pub(super) fn begin_calibration(
        &mut self,
        id: u64,
        task: Validated,
        pick: Isometry3<f64>,
        now_ns: u64,
        (supervisor, state, inputs): (&Supervisor, &CooperativeState, &[ArmInput]),
    ) {
        let calibrate = task.request.calibrate.clone().expect("a calibration");
        let k = inputs.len();
        let cfg = self.config.clone();
        let (settle, dwell) = (cfg.calibration_settle_s, cfg.calibration_dwell_s);
        let wrist = calibrate.procedure == Procedure::Wrist;
        let squeeze = squeeze_of(&task.request, &cfg.default_squeeze);
        // The payload's excitation moves on without resting: it measures in motion.
        let rest = match calibrate.procedure {
            Procedure::Payload => 0.0,
            _ => settle + dwell,
        };
        let (stage, windows, end) = if wrist {
            let from: Vec<_> = inputs.iter().map(|i| i.pose).collect();
            let mut stops = task.stops.clone();
            stops.push(from.clone());
            let limits = cfg.arm_limits;
            // Each leg as slow as validation found its joints need.
            let slowdown_of = |k: usize| task.slowdown.get(k).copied().unwrap_or(1.0).max(1.0);
            let (paths, windows) = with_rests(&from, &stops, (settle, rest), |k, a, b| {
                slowest_leg(a, b, &limits) * slowdown_of(k)
            });
            let paths: Vec<Trajectory> = paths
                .into_iter()
                .map(|w| Trajectory::new(w, Timing::MinimumJerk).expect("times increase"))
                .collect();
            let end = paths_end(&paths);
            let mut windows = windows;
            windows.pop(); // back home: not a pose of the fit
            (
                Stage::Survey {
                    paths,
                    path: None,
                    slowdown: Vec::new(),
                    end,
                },
                windows,
                end,
            )
        } else {
            let from = self.reference_pose(supervisor);
            let mut stops = task.stops.clone();
            stops.push(vec![from]);
            let limits = task.request.limits;
            let slowdown_of = |k: usize| task.slowdown.get(k + 1).copied().unwrap_or(1.0).max(1.0);
            let (mut paths, mut windows) =
                with_rests(&[from], &stops, (settle, rest), |k, a, b| {
                    slowest_leg(a, b, &limits) * slowdown_of(k)
                });
            let waypoints = paths.pop().expect("one path");
            let slowdown = std::iter::once(1.0)
                .chain((0..stops.len()).flat_map(|k| {
                    let s = slowdown_of(k);
                    if rest > 0.0 { vec![s, 1.0] } else { vec![s] }
                }))
                .collect();
            let path = Trajectory::new(waypoints, Timing::MinimumJerk).expect("times increase");
            let end = end_time(&path);
            if rest > 0.0 {
                windows.pop(); // back where it started: not a pose of the fit
            } else {
                windows = vec![(0.0, end)];
            }
            self.decide((path.clone(), steady(&squeeze)), 0.0);
            (
                Stage::Survey {
                    paths: Vec::new(),
                    path: Some(path),
                    slowdown,
                    end,
                },
                windows,
                end,
            )
        };
        let arms = calibrate.wrist_arms(k);
        let survey = Survey::new(calibrate.procedure, arms, windows, k, self.config.gravity);
        let end_pose = task.end_pose();
        let plan = Plan::new(
            &TaskRequest {
                carry: vec![coop_protocol::Pose::from_isometry(&pick)],
                ..task.request.clone()
            },
            pick,
            &self.grasp_offsets,
            (cfg.approach, cfg.press, cfg.place_slowdown),
            &[],
        );
        let planned = end + self.config.settle_s;
        self.current = Some(Current::new(
            id,
            task.request,
            plan,
            squeeze,
            planned,
            end_pose,
            task.end_q,
            Some(survey),
        ));
        self.enter(stage, now_ns, supervisor, state, inputs);
    }

    /// What this step at stage time `t` gives the running calibration.
    pub(super) fn gather(&mut self, t: f64, inputs: &[ArmInput]) {
        let Some(survey) = self.current.as_mut().and_then(|c| c.survey.as_mut()) else {
            return;
        };
        // The object where the runner estimates it (the tools corrected for the
        // grasps' deflection): the frame `TaskEnded.rest` reports, so the payload's
        // centre of mass is given where the cell says the object is.
        self.estimator.update(inputs);
        survey.gather(&Step {
            t,
            inputs,
            raw: &self.raw_wrists,
            object: (*self.estimator.absolute_pose(), *self.estimator.v_a()),
            wrists: &self.wrists,
            compliance: self.estimator.compliance(),
        });
    }

    /// The calibration's moves are over: its estimate is made and reported; the
    /// cell holds the object (`holding`) or every arm where it is.
    pub(super) fn after_survey(
        &mut self,
        holding: bool,
        now_ns: u64,
        inputs: &[ArmInput],
    ) -> Stage {
        let result = self
            .current
            .as_ref()
            .and_then(|c| c.survey.as_ref())
            .map(Survey::finish);
        if holding {
            self.object = Some(self.estimate(inputs));
        } else {
            self.hold_here(inputs);
        }
        match result {
            Some(Ok(report)) => {
                if let CalibrationReport::Wrist(arms) = &report {
                    for a in arms {
                        self.wrists[usize::from(a.arm)] = Some(WristCorrection::of(a));
                    }
                }
                if let Some(c) = self.current.as_mut() {
                    c.report = Some(report);
                }
                self.finish(now_ns, TaskOutcome::Done, None);
            }
            Some(Err(reason)) => self.finish(now_ns, TaskOutcome::Aborted, Some(reason)),
            None => self.finish(now_ns, TaskOutcome::Done, None),
        }
        if holding {
            Stage::HoldObject
        } else {
            Stage::Idle
        }
    }
}
