//! The problem-level parts of a run's `summary.json` (model, grid, inputs, final statistics by
//! state name); each method's part is its serialised [`Solution`](gpcsim::method::Solution).

use gpcsim::stats::Statistics;
use gpcsim::system::System;
use serde_json::{Value, json};
use std::path::Path;

/// `model`, `file`, the grid and the inputs with their distributions.
pub fn problem(system: &System, file: Option<&Path>) -> Value {
    let mut v = json!({
        "model": system.name,
        "t_end": system.grid.t_end(),
        "dt": system.grid.dt(),
        "steps": system.grid.steps(),
        "states": system.state_names(),
        "inputs": system
            .inputs
            .iter()
            .map(|i| json!({"name": i.name, "distribution": i.distribution.describe()}))
            .collect::<Vec<_>>(),
    });
    if let Some(f) = file {
        v["file"] = json!(f.display().to_string());
    }
    v
}

/// `{state: {"mean": .., "std": ..}}` at the last recorded step.
pub fn at_t_end(system: &System, stats: &Statistics) -> Value {
    let last = stats.len() - 1;
    let mut map = serde_json::Map::new();
    for (s, name) in system.state_names().iter().enumerate() {
        map.insert(
            name.to_string(),
            json!({"mean": stats.mean(last, s), "std": stats.std(last, s)}),
        );
    }
    Value::Object(map)
}
