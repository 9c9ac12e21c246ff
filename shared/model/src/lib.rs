//! cdpr-rig's pure model: the maths of the paper "Optimized Robust Fuzzy PID Controller for
//! Suspended Cable-Driven Parallel Robots via Dragonfly Algorithm" (robot model, fuzzy
//! inference, controllers, tension distribution, metrics), the realistic plant beside the
//! paper's ideal one, and the one tick of the plant side and of the controller side that the
//! offline episode, the tuner and the rig's processes all drive.
//!
//! No I/O, clock or IPC inside: time comes in as a value (`t_s`, `dt_s`), so the same code runs
//! in the simulation and on the 1 kHz path. `docs/layout.md` says where each equation lives.
//!
//! Sign convention (see `docs/model.md`): a cable pulls the end-effector towards its anchor, so
//! the cable force is `-J^T T` with `T >= 0`, and `m Pddot = -J^T T + m (0, 0, -g) + d`.

pub mod activity;
pub mod admission;
pub mod batch;
pub mod controller;
pub mod controller_side;
pub mod disturbance;
pub mod dynamics;
pub mod episode;
pub mod episode_json;
pub mod estimation;
pub mod fault;
pub mod fuzzy;
pub mod gains;
pub mod kinematics;
pub mod law;
pub mod metrics;
pub mod paper;
pub mod plant_side;
mod real;
pub mod realism;
pub mod recovery;
pub mod rejoin;
pub mod safety;
pub mod scenario;
pub mod sensing;
mod simd;
pub mod tension;
pub mod tick;
pub mod trajectory;
pub mod workspace;

/// A vector in task space (x, y, z), SI units.
pub type Vec3 = nalgebra::Vector3<f64>;
/// One value per cable, SI units.
pub type Vec4 = nalgebra::Vector4<f64>;
