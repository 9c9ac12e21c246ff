//! cdpr-rig's tuner: population optimisers (the Dragonfly Algorithm of the paper, with particle
//! swarm and differential evolution beside it) and the objectives they minimise, each a score
//! of the model's offline episodes (paper section 6, Table 2, Fig. 4).

pub mod in_turn;
pub mod lane_order;
pub mod optimiser;
pub mod tuning;
