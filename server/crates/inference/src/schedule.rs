//! DDIM step times and the update rule (docs/contracts.md §5).

/// `t_j = −1 + floor(j · train_steps / steps)` for `j = 0…steps`; the sampler walks `j = steps…1`
/// from `t_j` to `t_{j−1}`, ending at `t_0 = −1` (the clean end, `ᾱ(−1) = 1`).
pub fn step_times(steps: u32, train_steps: usize) -> Vec<i64> {
    (0..=steps as i64).map(|j| -1 + (j * train_steps as i64) / steps as i64).collect()
}

/// `ᾱ(t)` with `ᾱ(−1) = 1`.
pub fn alpha_at(alphas_cumprod: &[f64], t: i64) -> f64 {
    usize::try_from(t).map_or(1.0, |t| alphas_cumprod[t])
}

/// The coefficients of one DDIM update `x_next = a·x0 + b·ε + σ·z` with
/// `ε = (x_t − √ᾱ_t·x0) / √(1−ᾱ_t)`, folded to `x_next = c_x0·x0 + c_xt·x_t + σ·z`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DdimStep {
    pub c_x0: f64,
    pub c_xt: f64,
    pub sigma: f64,
}

impl DdimStep {
    /// `eta` in [0, 1] (checked by the caller) keeps `1 − ᾱ_next − σ² ≥ 0`.
    pub fn new(a_t: f64, a_next: f64, eta: f64) -> Self {
        if a_next >= 1.0 {
            // The last step returns x0 itself.
            return DdimStep { c_x0: 1.0, c_xt: 0.0, sigma: 0.0 };
        }
        let sigma = eta * ((1.0 - a_t / a_next) * (1.0 - a_next) / (1.0 - a_t)).sqrt();
        let b = (1.0 - a_next - sigma * sigma).max(0.0).sqrt() / (1.0 - a_t).sqrt();
        DdimStep { c_x0: a_next.sqrt() - b * a_t.sqrt(), c_xt: b, sigma }
    }

    /// Applies the update in place on `x_t` (f64 arithmetic, f32 storage); `z` is needed when σ > 0.
    pub fn apply(&self, x_t: &mut [f32], x0: &[f32], z: Option<&[f32]>) {
        match z.filter(|_| self.sigma > 0.0) {
            Some(z) => {
                for ((x, &p), &n) in x_t.iter_mut().zip(x0).zip(z) {
                    *x = (self.c_x0 * f64::from(p) + self.c_xt * f64::from(*x) + self.sigma * f64::from(n)) as f32;
                }
            }
            None => {
                for (x, &p) in x_t.iter_mut().zip(x0) {
                    *x = (self.c_x0 * f64::from(p) + self.c_xt * f64::from(*x)) as f32;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_times_follow_the_contract() {
        let t = step_times(50, 1000);
        assert_eq!(t.len(), 51);
        assert_eq!((t[0], t[1], t[50]), (-1, 19, 999));
        assert_eq!(step_times(3, 1000), vec![-1, 332, 665, 999]);
        assert_eq!(step_times(1000, 1000)[1], 0);
    }

    #[test]
    fn the_update_matches_the_textbook_formula() {
        let (a_t, a_next, eta) = (0.3f64, 0.6f64, 0.5f64);
        let (x_t, x0, z) = (0.8f64, -0.4f64, 1.3f64);
        let eps = (x_t - a_t.sqrt() * x0) / (1.0 - a_t).sqrt();
        let sigma = eta * ((1.0 - a_t / a_next) * (1.0 - a_next) / (1.0 - a_t)).sqrt();
        let want = a_next.sqrt() * x0 + (1.0 - a_next - sigma * sigma).sqrt() * eps + sigma * z;
        let mut got = [x_t as f32];
        DdimStep::new(a_t, a_next, eta).apply(&mut got, &[x0 as f32], Some(&[z as f32]));
        assert!((f64::from(got[0]) - want).abs() < 1e-6, "{got:?} vs {want}");
    }

    #[test]
    fn the_last_step_returns_x0() {
        let mut x = [0.7f32, -2.0];
        DdimStep::new(0.9, alpha_at(&[0.9], -1), 0.0).apply(&mut x, &[0.25, 0.5], None);
        assert_eq!(x, [0.25, 0.5]);
    }
}
