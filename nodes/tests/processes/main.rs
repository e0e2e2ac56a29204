//! The distributed cell on loopback: the simulated world in this test process, the
//! agents and the coordinator as child processes over real Zenoh.
//!
//! One test binary, because each links Zenoh (about 100 MB apiece); its tests take
//! the machine in turn ([`common::one_cell_at_a_time`]): a real-time cell needs the
//! cores it was given.

mod common;

mod agent_restart;
mod cell_over_zenoh;
mod coordinator_kill;
mod duplicate_arm;
mod estop;
mod fr3;
mod fr3_cell;
mod python_driver;
mod secure_cell;
mod secure_claims;
mod zenoh_driver;
