//! Extended RTS smoother, maximum-likelihood estimation of initial states and sensor errors, and a
//! ski-jump simulator with known truth. Generic over [`telemark_models::Model`].

pub mod detect;
pub mod estimate;
pub mod lm;
pub mod phases;
pub mod rest;
pub mod sim;
pub mod smoother;
