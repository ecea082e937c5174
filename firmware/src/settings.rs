//! What a settings struct's `validate` reports: the first setting found outside its range.
//!
//! The controller's parts ([`crate::servo::TorqueSettings`], [`crate::wbc::dbfc::ContactSettings`],
//! [`crate::wbc::ik::IkSettings`], [`crate::estimation::KalmanNoise`]) and the
//! [`crate::controller::Tuning`] that holds them each check their own fields; their defaults come
//! from `controller.toml` through codegen, which checks the same ranges (and narrower ones) there.

/// A setting outside the range its user relies on (non-finite values included).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum InvalidSetting {
    /// A torque-loop gain (K_u, K_v, K_τ) or the integrator clamp is negative.
    TorqueGain,
    /// The load-cell scale is not positive.
    LoadCellScale,
    /// The contact solve's friction or yaw coefficient is not positive (yaw: negative).
    ContactFriction,
    /// A side of the contact solve's COP box is not positive.
    CopBox,
    /// The largest normal force is not positive, or the least one is negative or above a quarter
    /// of it.
    NormalForce,
    /// The contact solve's torque weight or regularisation is not positive.
    ContactWeight,
    /// An IK gain, weight or damping is negative (the damping and the feature weights: not
    /// positive), or the joint-limit margin is negative.
    IkWeight,
    /// IK passes outside 1..=4.
    IkPasses,
    /// A Kalman variance is negative (a measurement variance: not positive).
    KalmanNoise,
    /// A balance gain (COM, capture point, height, posture, joint or swing PD) is negative.
    BalanceGain,
    /// The joint-velocity filter's cut-off is not in (0, 200) Hz (the 400 Hz tick's Nyquist).
    VelocityCutoff,
}

/// `Ok` when every value is finite and ≥ 0, else `err`.
pub(crate) fn non_negative(values: &[f32], err: InvalidSetting) -> Result<(), InvalidSetting> {
    if values.iter().all(|v| v.is_finite() && *v >= 0.0) {
        Ok(())
    } else {
        Err(err)
    }
}

/// `Ok` when every value is finite and > 0, else `err`.
pub(crate) fn positive(values: &[f32], err: InvalidSetting) -> Result<(), InvalidSetting> {
    if values.iter().all(|v| v.is_finite() && *v > 0.0) {
        Ok(())
    } else {
        Err(err)
    }
}
