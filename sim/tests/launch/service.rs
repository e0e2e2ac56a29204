//! `sim launch two-arm-pick-place`: the cell as a service over Zenoh. The launcher
//! submits the scenario's two tasks through the coordinator's task queryable (the
//! second while the first runs: it waits in the queue), and this test talks to the
//! running cell with the `coop task` client as a user would: the status shows the
//! phase, a task the cell cannot do is refused with its check.

use coop_protocol::task::TaskOutcome;

use crate::common;

#[test]
fn two_tasks_through_the_zenoh_interface_of_a_launched_cell() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-service");
    let scenario = common::scenario_path("two-arm-pick-place");
    let canary = common::Canary::start();
    let mut launch = common::spawn_launch(&scenario, &out, &[]);
    let (endpoint, log) = common::coordinator_endpoint(&mut launch);
    let coop = common::coop_client(&scenario, &endpoint);
    let task = |args: &[&str]| coop(&[&["task"], args].concat());
    std::thread::sleep(std::time::Duration::from_secs(6));
    let (code, text) = task(&["status"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("phase ") && text.contains("task 1"), "{text}");
    let (code, text) = task(&["submit", "--carry-to", "0.3,0,0.9"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("refused: ") && text.contains("waypoint 0"),
        "{text}"
    );
    let (m, log) = common::finish_launch(launch, log, &out);
    println!("{}", canary.stop().verdict());
    assert_eq!(log.matches("accepted as task").count(), 2, "{log}");
    let tasks = &m.run.tasks;
    let done: Vec<_> = tasks
        .iter()
        .filter(|t| t.outcome == TaskOutcome::Done)
        .collect();
    assert_eq!(done.len(), 2, "{tasks:?}");
    let refused = tasks
        .iter()
        .filter(|t| t.outcome == TaskOutcome::Refused)
        .count();
    assert_eq!(refused, 1, "{tasks:?}");
    for t in done {
        let (dp, da) = (
            t.place_position_error_m.unwrap(),
            t.place_orientation_error_rad.unwrap(),
        );
        assert!(
            dp < 1e-3 && da < 1e-3,
            "task {}: placed {dp:.2e} m / {da:.2e} rad off",
            t.id
        );
    }
    common::assert_every_agent_ended_safe(&m);
    std::fs::remove_dir_all(&out).ok();
}

/// kill -9 of an agent and, mid-task, of the coordinator (`--chaos 2 --chaos-seed 2`:
/// agent 1 at about 11.5 s, the coordinator at about 18.3 s, while it carries the
/// second task): the restarted coordinator takes over from the task-state file and
/// reports the interrupted task aborted, naming the restart; the box is not dropped
/// and the cell does not trip.
#[test]
fn a_coordinator_killed_mid_task_reports_it_aborted_after_its_restart() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-service-chaos");
    let l = common::launch(
        "two-arm-pick-place",
        &out,
        &["--chaos", "2", "--chaos-seed", "2"],
    );
    let m = &l.m;
    println!("{:#?}\n{:#?}", m.chaos, m.run.tasks);
    assert!(m.trip.is_none(), "{:?}", m.trip);
    let restarted: Vec<_> = m
        .run
        .tasks
        .iter()
        .filter(|t| {
            t.reason
                .as_ref()
                .is_some_and(|r| r.check == "coordinator_restarted")
        })
        .collect();
    assert_eq!(restarted.len(), 1, "{:#?}", m.run.tasks);
    assert_eq!(restarted[0].outcome, TaskOutcome::Aborted);
    assert!(
        m.run
            .tasks
            .iter()
            .any(|t| t.id == 1 && t.outcome == TaskOutcome::Done),
        "{:#?}",
        m.run.tasks
    );
    // Held through both kills: the box stayed within its sag of where it was carried.
    let drop = m.world.object_drop_max_m;
    assert!(drop < 3e-3, "dropped {:.2} mm", drop * 1e3);
    common::assert_every_agent_ended_safe(m);
    std::fs::remove_dir_all(&out).ok();
}

/// `two-arm-real` through real processes: the agents estimate velocities from the
/// encoder positions `sim world` sends (no `qd` on the wire), tare their sensors
/// while the grippers are open, run the observer and feed friction forward; the
/// coordinator integrates. The task is done and the box placed where commanded.
#[test]
fn the_real_arm_cell_picks_and_places_over_zenoh() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-real");
    let l = common::launch("two-arm-real", &out, &[]);
    let m = &l.m;
    println!("{:#?}", m.run.tasks);
    assert!(m.trip.is_none(), "{:?}", m.trip);
    assert_eq!(m.run.tasks.len(), 1, "{:#?}", m.run.tasks);
    let t = &m.run.tasks[0];
    assert_eq!(t.outcome, TaskOutcome::Done, "{t:?}");
    let placed = t.place_position_error_m.unwrap();
    assert!(placed < 2e-4, "placed {:.3} mm off", placed * 1e3);
    common::assert_every_agent_ended_safe(m);
    std::fs::remove_dir_all(&out).ok();
}

/// The three-arm service through real processes (three agents, the world, the
/// coordinator): its task is done, the box placed within 1 mm of the commanded pose,
/// and it stays there after the release until the run ends.
#[test]
fn the_three_arm_service_places_the_box_over_zenoh_and_it_stays() {
    let _machine = common::one_cell_at_a_time();
    let out = common::temp_out("launch-three");
    let l = common::launch("three-arm-pick-place", &out, &[]);
    let m = &l.m;
    println!("{:#?}", m.run.tasks);
    assert!(m.trip.is_none(), "{:?}", m.trip);
    assert_eq!(m.run.tasks.len(), 1, "{:#?}", m.run.tasks);
    let t = &m.run.tasks[0];
    assert_eq!(t.outcome, TaskOutcome::Done, "{t:?}");
    let placed = t.place_position_error_m.unwrap();
    assert!(placed < 1e-3, "placed {:.3} mm off", placed * 1e3);
    let estimated = t.estimated_place_error.expect("TaskEnded's place_error");
    assert!(estimated.position < 1e-3, "{estimated:?}");
    let moved = t.moved_after_m.expect("the box watched after the release");
    assert!(
        moved < 1e-4,
        "the box moved {:.3} mm after the release",
        moved * 1e3
    );
    assert!(
        m.run.interrupted_tasks.is_empty(),
        "{:?}",
        m.run.interrupted_tasks
    );
    common::assert_every_agent_ended_safe(m);
    std::fs::remove_dir_all(&out).ok();
}
