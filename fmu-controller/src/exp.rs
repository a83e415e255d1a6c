//! Placeholder: the platform `exp` until the vectorised kernel lands.

/// `e^x`.
pub fn exp(x: f64) -> f64 {
    x.exp()
}
