//! cdpr-rig's library: everything the rig's processes share.
//!
//! The maths of the paper "Optimized Robust Fuzzy PID Controller for Suspended Cable-Driven
//! Parallel Robots via Dragonfly Algorithm" (robot model, fuzzy inference, controllers, tension
//! distribution, metrics, the episode runner) lives here with no I/O, clock or IPC inside, so
//! the offline simulation, the tuner and the controller process run the same code.
//!
//! Sign convention (see `docs/model.md`): a cable pulls the end-effector towards its anchor, so
//! the cable force is `-J^T T` with `T >= 0`, and `m Pddot = -J^T T + m (0, 0, -g) + d`.

pub mod config;
pub mod controller;
pub mod disturbance;
pub mod dynamics;
pub mod episode;
pub mod fault;
pub mod fuzzy;
pub mod gains;
pub mod kinematics;
pub mod latency;
pub mod law;
pub mod metrics;
pub mod optimiser;
pub mod paper;
pub mod profile;
pub mod realism;
pub mod rejoin;
pub mod rig;
pub mod sensing;
pub mod tension;
pub mod trajectory;
pub mod tuning;

/// A vector in task space (x, y, z), SI units.
pub type Vec3 = nalgebra::Vector3<f64>;
/// One value per cable, SI units.
pub type Vec4 = nalgebra::Vector4<f64>;
