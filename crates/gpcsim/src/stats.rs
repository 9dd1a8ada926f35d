//! Statistics of state trajectories, shared by every method: means and standard deviations
//! over time, Sobol' indices over time, and comparisons between methods.

/// Mean and standard deviation of every state at every recorded time.
///
/// Entry of state `s` at recorded time `r` is at `r*states + s`.
#[derive(Debug, Clone, PartialEq)]
pub struct Statistics {
    pub times: Vec<f64>,
    pub states: usize,
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

impl Statistics {
    pub fn with_capacity(states: usize, capacity: usize) -> Self {
        Self {
            times: Vec::with_capacity(capacity),
            states,
            mean: Vec::with_capacity(capacity * states),
            std: Vec::with_capacity(capacity * states),
        }
    }
    pub fn push(&mut self, t: f64, mean: &[f64], std: &[f64]) {
        self.times.push(t);
        self.mean.extend_from_slice(mean);
        self.std.extend_from_slice(std);
    }
    pub fn len(&self) -> usize {
        self.times.len()
    }
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }
    pub fn mean(&self, r: usize, s: usize) -> f64 {
        self.mean[r * self.states + s]
    }
    pub fn std(&self, r: usize, s: usize) -> f64 {
        self.std[r * self.states + s]
    }
    /// The series of means of state `s`.
    pub fn mean_series(&self, s: usize) -> Vec<f64> {
        (0..self.len()).map(|r| self.mean(r, s)).collect()
    }
    pub fn std_series(&self, s: usize) -> Vec<f64> {
        (0..self.len()).map(|r| self.std(r, s)).collect()
    }
    /// Root-mean-square difference over all recorded times of the means and the stds of state
    /// `s` against `reference` (same times).
    pub fn rmse_against(&self, reference: &Statistics, s: usize) -> (f64, f64) {
        let n = self.len().min(reference.len()).max(1) as f64;
        let (mut em, mut es) = (0.0, 0.0);
        for r in 0..self.len().min(reference.len()) {
            em += (self.mean(r, s) - reference.mean(r, s)).powi(2);
            es += (self.std(r, s) - reference.std(r, s)).powi(2);
        }
        ((em / n).sqrt(), (es / n).sqrt())
    }
    /// Percentage discrepancy of the means $|\mu - \mu_\text{ref}|/|\mu_\text{ref}|\cdot 100$;
    /// `None` where $\mu_\text{ref} = 0$.
    pub fn mean_discrepancy_percent(
        &self,
        reference: &Statistics,
        r: usize,
        s: usize,
    ) -> Option<f64> {
        let m_ref = reference.mean(r, s);
        if m_ref == 0.0 {
            None
        } else {
            Some((self.mean(r, s) - m_ref).abs() / m_ref.abs() * 100.0)
        }
    }
}

/// First-order and total Sobol' indices over time; entry `(r, s, j)` at `(r*states + s)*inputs + j`.
#[derive(Debug, Clone, PartialEq)]
pub struct SobolTrajectory {
    pub times: Vec<f64>,
    pub states: usize,
    pub inputs: usize,
    pub first: Vec<f64>,
    pub total: Vec<f64>,
}

impl SobolTrajectory {
    pub fn first(&self, r: usize, s: usize, j: usize) -> f64 {
        self.first[(r * self.states + s) * self.inputs + j]
    }
    pub fn total(&self, r: usize, s: usize, j: usize) -> f64 {
        self.total[(r * self.states + s) * self.inputs + j]
    }
}
