//! `sim launch` in real time: the world, one `arm-agent` per arm and the coordinator
//! as separate processes over Zenoh (loopback, TLS, or two network namespaces).
//!
//! One test binary, because each links Zenoh (about 100 MB apiece); its tests take
//! the machine in turn ([`common::one_cell_at_a_time`]), as a real-time cell needs
//! the cores it was given.

#[path = "../common/mod.rs"]
mod common;

mod blackout;
mod calibration;
mod chaos;
mod clean;
mod clearance;
mod faults;
mod interrupt;
mod lossy;
mod mujoco_world;
mod replay;
mod ros2;
mod secure;
mod service;
mod task_contract;
mod two_hosts;
