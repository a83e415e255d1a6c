//! An environment with parameter values, as a model: the plant's simulation
//! ([`derivative`](Model::derivative), [`integrate`](Model::integrate)) and the controller's
//! [`ControlAffine`] view of it (F and G only).
//!
//! The controller's belief is built by [`believed_model`]: its parameters `model.<p>` times the
//! mismatch factors `mismatch.<p>` (docs/design.md §3).

use crate::environment::{Environment, ParameterValues, check_parameters};
use dynamics::integrator::{Integrate, StateArray};
use dynamics::{ControlAffine, IntegratorError, StepStats};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;

/// Row-major buffers for `F`, `G`, `Gd` (sized once: evaluating the model never allocates).
#[derive(Debug, Clone)]
struct Buffers {
    f: Vec<f64>,
    g: Vec<f64>,
    gd: Vec<f64>,
}

impl Buffers {
    fn new<E: Environment>() -> Self {
        let (n, m, nd) = (E::POSITIONS.len(), E::INPUTS.len(), E::DISTURBANCES.len());
        Buffers {
            f: vec![0.0; n],
            g: vec![0.0; n * m],
            gd: vec![0.0; n * nd],
        }
    }

    fn cell<E: Environment>() -> RefCell<Self> {
        RefCell::new(Self::new::<E>())
    }
}

/// Environment `E` with the parameter values `params` (not validated here: see
/// [`check_parameters`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Model<E: Environment> {
    params: E::Params,
    /// Scratch for one evaluation; behind a `RefCell` because [`ControlAffine`] evaluates
    /// through `&self`.
    #[serde(skip, default = "Buffers::cell::<E>")]
    buffers: RefCell<Buffers>,
}

impl<E: Environment> PartialEq for Model<E> {
    fn eq(&self, other: &Self) -> bool {
        self.params == other.params
    }
}

impl<E: Environment> Model<E> {
    /// The model with parameter values `params`.
    pub fn new(params: E::Params) -> Self {
        const { crate::environment::assert_shape::<E>() };
        Model {
            params,
            buffers: RefCell::new(Buffers::new::<E>()),
        }
    }

    /// The parameter values.
    pub fn params(&self) -> &E::Params {
        &self.params
    }

    /// The state derivative `[x2, F(x) + G(x)·u + Gd(x)·d]` for inputs `u` (length `m`) and
    /// disturbances `d` (length `nd`).
    ///
    /// # Panics
    /// If `u` or `d` has the wrong length.
    #[inline]
    pub fn derivative(&self, x: &E::State, u: &[f64], d: &[f64]) -> E::State {
        // Every length a constant of `E`: the slices below let the loops unroll without bounds
        // checks (with the lengths read from the buffers, a helicopter step took about 1300
        // instructions more).
        let (n, m, nd) = (E::POSITIONS.len(), E::INPUTS.len(), E::DISTURBANCES.len());
        let b = &mut *self.buffers.borrow_mut();
        let (f, g, gd) = (&mut b.f[..n], &mut b.g[..n * m], &mut b.gd[..n * nd]);
        let (u, d) = (&u[..m], &d[..nd]);
        let xs = x.as_ref();
        E::dynamics(&self.params, xs, f, g, gd);
        let mut dx = *x;
        let out = dx.as_mut();
        out[..n].copy_from_slice(&xs[n..2 * n]);
        for i in 0..n {
            // (F + G·u) + Gd·d, each product sum in index order.
            let mut gu = g[i * m] * u[0];
            for j in 1..m {
                gu += g[i * m + j] * u[j];
            }
            let mut acc = f[i] + gu;
            if nd > 0 {
                let mut gdd = gd[i * nd] * d[0];
                for k in 1..nd {
                    gdd += gd[i * nd + k] * d[k];
                }
                acc += gdd;
            }
            out[n + i] = acc;
        }
        dx
    }

    /// Advances the state `x` from `t0` to `t0 + h` with `u` and `d` held constant: one
    /// integrator call on [`derivative`](Self::derivative).
    ///
    /// # Errors
    /// As [`dynamics::DormandPrince::integrate`]; `x` is unchanged on error.
    pub fn integrate(
        &self,
        integrator: &mut <E::State as StateArray>::Integrator,
        t0: f64,
        x: &mut E::State,
        u: &[f64],
        d: &[f64],
        h: f64,
    ) -> Result<StepStats, IntegratorError> {
        integrator.advance(|_, y| self.derivative(y, u, d), t0, x, h)
    }
}

impl<E: Environment> ControlAffine for Model<E> {
    fn positions(&self) -> usize {
        E::POSITIONS.len()
    }

    fn inputs(&self) -> usize {
        E::INPUTS.len()
    }

    fn state_names(&self) -> Vec<String> {
        crate::environment::state_names::<E>()
    }

    fn input_names(&self) -> Vec<String> {
        E::INPUTS.iter().map(|q| q.name.to_string()).collect()
    }

    fn drift(&self, x: &DVector<f64>, f: &mut DVector<f64>) {
        let mut g = DMatrix::zeros(E::POSITIONS.len(), E::INPUTS.len());
        self.drift_and_input_matrix(x, f, &mut g);
    }

    fn input_matrix(&self, x: &DVector<f64>, g: &mut DMatrix<f64>) {
        let mut f = DVector::zeros(E::POSITIONS.len());
        self.drift_and_input_matrix(x, &mut f, g);
    }

    /// One evaluation of [`Environment::dynamics`] for both.
    ///
    /// # Panics
    /// If `x` does not have `2n` components, `f` `n`, or `g` is not `n × m`.
    fn drift_and_input_matrix(&self, x: &DVector<f64>, f: &mut DVector<f64>, g: &mut DMatrix<f64>) {
        let b = &mut *self.buffers.borrow_mut();
        E::dynamics(
            &self.params,
            x.as_slice(),
            f.as_mut_slice(),
            &mut b.g,
            &mut b.gd,
        );
        let m = E::INPUTS.len();
        for (i, row) in b.g.chunks_exact(m).enumerate() {
            for (j, v) in row.iter().enumerate() {
                g[(i, j)] = *v;
            }
        }
    }
}

/// The controller's model of `E`: `beliefs` (`model.<p>`) times `factors` (`mismatch.<p>`),
/// each product `p·f` (the original's `env.F(mass=env.M*f, ...)`).
///
/// # Errors
/// A message naming the variable: a belief outside its parameter's range
/// (`model.Jp = -1 must be > 0`), a factor that is not finite and `>= 0`
/// (`mismatch.Jy = -1 must be >= 0`), or a product outside the range
/// (`model.Jp·mismatch.Jp = 0 must be > 0`).
pub fn believed_model<E: Environment>(
    beliefs: &E::Params,
    factors: &E::Params,
) -> Result<Model<E>, String> {
    check_parameters::<E>(beliefs, "model.")?;
    let mut product = *beliefs;
    let values = product.as_mut().iter_mut().zip(factors.as_ref());
    for ((value, &factor), spec) in values.zip(E::PARAMETERS) {
        if !(factor.is_finite() && factor >= 0.0) {
            return Err(format!(
                "mismatch.{} = {factor} must be finite and >= 0",
                spec.name
            ));
        }
        *value *= factor;
        spec.check(&format!("model.{0}·mismatch.{0}", spec.name), *value)?;
    }
    E::check_parameters(&product, "model.")?;
    Ok(Model::new(product))
}

/// The factors of `E`'s demo scenario ([`Environment::demo_mismatch`]), every other factor 1.
///
/// # Panics
/// If the scenario names a parameter `E` does not have (a bug in the definition, caught by its
/// tests).
pub fn demo_factors<E: Environment>() -> E::Params {
    let mut f = E::Params::zeros();
    f.as_mut().fill(1.0);
    for (name, factor) in E::demo_mismatch() {
        let i = E::PARAMETERS
            .iter()
            .position(|p| p.name == *name)
            .unwrap_or_else(|| panic!("{}: demo mismatch of unknown parameter {name}", E::NAME));
        f.as_mut()[i] = *factor;
    }
    f
}
