//! Equilibria of a plant for a held input: `(u, w, guess)` → `x*` with `f(x*, u, w) = 0`,
//! by Newton's method on the exact Jacobian.

use super::error::PlantError;
use super::model::Plant;

/// Newton stops when the largest component of `f` is below this (state units per second).
/// Temperatures of order 10..50 degC and rates of order 1/s make 1e-11 K/s about 1e-12 of
/// the scale: an equilibrium exact to the last few digits.
pub const EQUILIBRIUM_TOL: f64 = 1e-11;
/// Newton iterations before giving up.
pub const EQUILIBRIUM_MAX_ITER: usize = 100;

impl Plant {
    /// The equilibrium `x*` with `f(x*, u, w) = 0` nearest (in Newton's sense) to `guess`.
    pub fn equilibrium(&self, u: f64, w: f64, guess: &[f64]) -> Result<Vec<f64>, PlantError> {
        let mut x = guess.to_vec();
        let mut residual = f64::INFINITY;
        for _ in 0..EQUILIBRIUM_MAX_ITER {
            let f = self.rhs_signals(&x, &[u], &[w])?;
            residual = f.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            if residual < EQUILIBRIUM_TOL {
                return Ok(x);
            }
            let jac = self.jacobian_signals(&x, &[u], &[w])?;
            let rhs = nalgebra::DVector::from_vec(f);
            let delta = jac.x.lu().solve(&rhs).ok_or(PlantError::SingularJacobian)?;
            for (xi, d) in x.iter_mut().zip(delta.iter()) {
                *xi -= d;
            }
            if x.iter().any(|v| !v.is_finite()) {
                break;
            }
        }
        Err(PlantError::NoEquilibrium {
            u,
            w,
            residual,
            iterations: EQUILIBRIUM_MAX_ITER,
        })
    }

    /// The steady outputs `y*_i = c_i . x* + d_i u` for a held input, in the plant's order,
    /// from the equilibrium nearest to `guess`.
    pub fn steady_outputs(&self, u: f64, w: f64, guess: &[f64]) -> Result<Vec<f64>, PlantError> {
        Ok(self.outputs_of(&self.equilibrium(u, w, guess)?, &[u]))
    }
}
