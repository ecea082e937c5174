//! Whole-body control: the robot model (kinematics, Jacobians, inverse dynamics), inverse
//! kinematics (paper eqs. 28-30) and Dynamic Balance Force Control (eqs. 1, 32-33).

pub mod dbfc;
pub mod ik;
pub mod math3;
pub mod model;
