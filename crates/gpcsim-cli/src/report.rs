//! What the terminal shows of a solution: the final statistics with how far to trust them, and
//! a warning when the error estimate exceeds the tolerance.

use gpcsim::method::Solution;
use gpcsim::system::System;

/// Prints a warning to stderr for every state whose estimated error exceeds the tolerance.
pub fn warn_if_inexact(system: &System, solution: &Solution, hint: &str) {
    let Some(e) = &solution.error_estimate else {
        return;
    };
    let exceeding = e.exceeding();
    if exceeding.is_empty() {
        return;
    }
    let list: Vec<String> = exceeding
        .iter()
        .map(|&s| format!("{} {:.1e}", system.states[s].name, e.relative_max[s]))
        .collect();
    eprintln!(
        "warning: the estimated error ({}) exceeds the tolerance {:.0e} relative to the state's scale for {}; {hint}",
        e.estimator,
        e.tolerance,
        list.join(", ")
    );
}

/// `state, mean, std, ±mean, ±std, relative` at the last step: the statistics and the
/// estimated error of each (the standard errors for Monte Carlo).
pub fn final_table(system: &System, solution: &Solution) -> String {
    let stats = &solution.statistics;
    let last = stats.len() - 1;
    let e = solution.error_estimate.as_ref();
    let rows: Vec<Vec<String>> = system
        .state_names()
        .iter()
        .enumerate()
        .map(|(s, n)| {
            let mut row = vec![
                n.to_string(),
                format!("{:.6e}", stats.mean(last, s)),
                format!("{:.6e}", stats.std(last, s)),
            ];
            match e {
                Some(e) => {
                    row.push(format!("{:.1e}", e.mean_at_end[s]));
                    row.push(format!("{:.1e}", e.std_at_end[s]));
                    row.push(format!("{:.1e}", e.relative_max[s]));
                }
                None => row.extend(["-".to_string(), "-".to_string(), "-".to_string()]),
            }
            row
        })
        .collect();
    gpcsim_report::table::format_table(
        &[
            "state",
            "mean",
            "std",
            "± mean",
            "± std",
            "rel. error (max over t)",
        ],
        &rows,
    )
}
