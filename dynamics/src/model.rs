//! The control-affine model trait: `x1' = x2`, `x2' = F(x) + G(x)·u`.

use nalgebra::{DMatrix, DVector};

/// A plant of control-affine form with `n` position-like coordinates `x1`, their `n` velocities
/// `x2`, and `m` inputs `u`:
///
/// ```text
/// x = [x1, x2] ∈ R^{2n},   x1' = x2,   x2' = F(x) + G(x)·u,   F(x) ∈ R^n,  G(x) ∈ R^{n×m}
/// ```
///
/// Implement this to plug a new plant into the learning controller; the helicopter is the first
/// implementation. Implementations write into caller-provided buffers so a control loop never
/// allocates per step.
pub trait ControlAffine {
    /// Number of position-like coordinates `n` (the state has dimension `2n`).
    fn positions(&self) -> usize;

    /// Number of inputs `m`.
    fn inputs(&self) -> usize;

    /// Names of the `2n` state components, positions first (e.g. `theta, psi, dtheta, dpsi`).
    fn state_names(&self) -> Vec<String>;

    /// Names of the `m` inputs (e.g. `Vp, Vy`).
    fn input_names(&self) -> Vec<String>;

    /// Drift `F(x)` written into `f` (length `n`); `x` has length `2n`.
    fn drift(&self, x: &DVector<f64>, f: &mut DVector<f64>);

    /// Input matrix `G(x)` written into `g` (`n × m`); `x` has length `2n`.
    fn input_matrix(&self, x: &DVector<f64>, g: &mut DMatrix<f64>);

    /// Drift `F(x)` into `f` and input matrix `G(x)` into `g` in one call: the same values as
    /// [`drift`](Self::drift) then [`input_matrix`](Self::input_matrix) (the default does
    /// exactly that). Override it when the two share work (e.g. trigonometry of the state), so
    /// a controller that needs both evaluates the shared terms once.
    fn drift_and_input_matrix(&self, x: &DVector<f64>, f: &mut DVector<f64>, g: &mut DMatrix<f64>) {
        self.drift(x, f);
        self.input_matrix(x, g);
    }
}
