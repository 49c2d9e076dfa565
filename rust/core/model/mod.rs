//! The model of docs/model.md, one module per concept, every equation written once against
//! [`crate::lane::Real`] (one run, or four in lock-step).

pub mod controllers;
pub mod crossing;
pub mod delay;
pub mod disturbance;
pub mod estimator;
pub mod governor;
pub mod kinematics;
pub mod link;
pub mod onboard;
pub mod plant;
pub mod reference;
pub mod relative_state;
pub mod safety;
pub mod sensing;
pub mod singularity;
pub mod wheels;
