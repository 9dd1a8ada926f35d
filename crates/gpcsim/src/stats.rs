//! Statistics of state trajectories, shared by every method: means and standard deviations
//! over time, Sobol' indices over time, and comparisons between methods.

/// Mean and standard deviation of every state at every recorded time.
///
/// The entry of state `s` at recorded time `r` is at `r*states + s` of the `mean` and `std`
/// vectors.
///
/// ```
/// use gpcsim::stats::Statistics;
/// let mut stats = Statistics::with_capacity(2, 2);
/// stats.push(0.0, &[1.0, 10.0], &[0.1, 1.0]);
/// stats.push(0.5, &[2.0, 20.0], &[0.2, 2.0]);
/// assert_eq!(stats.len(), 2);
/// assert_eq!((stats.mean(1, 0), stats.std(1, 1)), (2.0, 2.0));
/// assert_eq!(stats.mean_series(1), [10.0, 20.0]);
/// // Against a reference whose mean of state 0 at time 0.5 is 4 instead of 2:
/// let mut reference = stats.clone();
/// reference.mean[2] = 4.0;
/// assert_eq!(stats.mean_discrepancy_percent(&reference, 1, 0), Some(50.0));
/// let (rmse_mean, rmse_std) = stats.rmse_against(&reference, 0);
/// assert_eq!((rmse_mean, rmse_std), (2f64.sqrt(), 0.0)); // √((0² + 2²) / 2)
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Statistics {
    /// Recorded times, in the order they were pushed.
    pub times: Vec<f64>,
    /// Number of states per recorded time.
    pub states: usize,
    /// Means, `times.len() * states` values; state `s` at time `r` is at `r*states + s`.
    pub mean: Vec<f64>,
    /// Standard deviations, laid out as `mean`.
    pub std: Vec<f64>,
}

impl Statistics {
    /// Empty statistics of `states` states, with room for `capacity` recorded times.
    pub fn with_capacity(states: usize, capacity: usize) -> Self {
        Self {
            times: Vec::with_capacity(capacity),
            states,
            mean: Vec::with_capacity(capacity * states),
            std: Vec::with_capacity(capacity * states),
        }
    }
    /// Appends the means and standard deviations of all states at time `t`; each slice should
    /// hold `states` values (this is not checked).
    pub fn push(&mut self, t: f64, mean: &[f64], std: &[f64]) {
        self.times.push(t);
        self.mean.extend_from_slice(mean);
        self.std.extend_from_slice(std);
    }
    /// Number of recorded times.
    pub fn len(&self) -> usize {
        self.times.len()
    }
    /// Whether no time has been recorded.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }
    /// Mean of state `s` at recorded time `r`.
    ///
    /// # Panics
    ///
    /// If the entry is out of range.
    pub fn mean(&self, r: usize, s: usize) -> f64 {
        self.mean[r * self.states + s]
    }
    /// Standard deviation of state `s` at recorded time `r`.
    ///
    /// # Panics
    ///
    /// If the entry is out of range.
    pub fn std(&self, r: usize, s: usize) -> f64 {
        self.std[r * self.states + s]
    }
    /// The series of means of state `s` over all recorded times.
    pub fn mean_series(&self, s: usize) -> Vec<f64> {
        (0..self.len()).map(|r| self.mean(r, s)).collect()
    }
    /// The series of standard deviations of state `s` over all recorded times.
    pub fn std_series(&self, s: usize) -> Vec<f64> {
        (0..self.len()).map(|r| self.std(r, s)).collect()
    }
    /// Root-mean-square differences `(of the means, of the stds)` of state `s` against
    /// `reference`, over the recorded times both have (the shorter length; `(0, 0)` when either
    /// is empty). The times themselves are not compared: both must be recorded at the same times.
    pub fn rmse_against(&self, reference: &Statistics, s: usize) -> (f64, f64) {
        let n = self.len().min(reference.len()).max(1) as f64;
        let (mut em, mut es) = (0.0, 0.0);
        for r in 0..self.len().min(reference.len()) {
            em += (self.mean(r, s) - reference.mean(r, s)).powi(2);
            es += (self.std(r, s) - reference.std(r, s)).powi(2);
        }
        ((em / n).sqrt(), (es / n).sqrt())
    }
    /// Percentage discrepancy of the means of state `s` at recorded time `r`,
    /// `100 · |μ − μ_ref| / |μ_ref|` with μ this mean and `μ_ref` the reference's; `None` where
    /// `μ_ref = 0`.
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

/// First-order and total Sobol' indices over time, as
/// [`PceTrajectory::sobol_trajectory`](crate::pce::PceTrajectory::sobol_trajectory) computes them.
///
/// The entry of recorded time `r`, state `s` and input `j` is at `(r*states + s)*inputs + j` of
/// the `first` and `total` vectors.
#[derive(Debug, Clone, PartialEq)]
pub struct SobolTrajectory {
    /// Recorded times.
    pub times: Vec<f64>,
    /// Number of states per recorded time.
    pub states: usize,
    /// Number of uncertain inputs (basis dimensions).
    pub inputs: usize,
    /// First-order indices Sⱼ, `times.len() * states * inputs` values.
    pub first: Vec<f64>,
    /// Total-effect indices Sᵀⱼ, laid out as `first`.
    pub total: Vec<f64>,
}

impl SobolTrajectory {
    /// First-order index Sⱼ of input `j` for state `s` at recorded time `r`.
    ///
    /// # Panics
    ///
    /// If the entry is out of range.
    pub fn first(&self, r: usize, s: usize, j: usize) -> f64 {
        self.first[(r * self.states + s) * self.inputs + j]
    }
    /// Total-effect index Sᵀⱼ of input `j` for state `s` at recorded time `r`.
    ///
    /// # Panics
    ///
    /// If the entry is out of range.
    pub fn total(&self, r: usize, s: usize, j: usize) -> f64 {
        self.total[(r * self.states + s) * self.inputs + j]
    }
}
