//! The simulator in simulated time: shipped scenarios, designed responses, the
//! simulated network, the sweep and the command line. Deterministic; the tests run
//! in parallel.

#[path = "../common/mod.rs"]
mod common;

mod answering;
mod base_calibration;
mod calibration_file;
mod calibration_tasks;
mod clearance;
mod cli_and_files;
mod designed_response;
mod imperfections;
mod internal_step;
mod launch_truth;
mod mujoco_cell;
mod mujoco_dynamics;
mod network;
mod real_arm;
mod record_3d;
mod released_at_rest;
mod robot_side;
mod scenarios;
mod schedule;
mod service;
mod service_limits;
mod sweep_cli;
mod table_and_grippers;
mod trip;
mod world_physics;
mod wrist_calibration;
