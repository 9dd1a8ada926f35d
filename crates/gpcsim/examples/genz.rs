//! The README's "Sparse grids" table: nodes each grid needs to integrate Genz's test functions
//! on [0, 1]^d to a relative error of 1e-6 (`cargo run --release -p gpcsim --example genz`).
//! An optional argument sets the dimensions, e.g. `-- 5,8,10`.

use gpcsim::quadrature::genz::{genz_row, genz_suite};

/// Grids above this many nodes are not built (shown as "> cap").
const CAP: usize = 2_000_000;
/// The target relative error of the mean.
const TARGET: f64 = 1e-6;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dims: Vec<usize> = match std::env::args().nth(1) {
        Some(list) => list.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![5, 10],
    };
    let show = |n: Option<String>| n.unwrap_or_else(|| format!("> {CAP}"));
    println!(
        "| function | d | tensor Gauss | Gauss Smolyak | nested Smolyak (CC) | adaptive (CC) |"
    );
    println!("|---|---|---|---|---|---|");
    for d in dims {
        for genz in genz_suite(d) {
            let row = genz_row(&genz, TARGET, CAP)?;
            let name = if genz.a.windows(2).any(|w| w[0] != w[1]) {
                format!("{} (aᵢ = 2⁻ⁱ)", genz.kind)
            } else {
                genz.kind.to_string()
            };
            println!(
                "| {name} | {d} | {} | {} | {} | {} |",
                show(row.tensor_gauss.map(|n| n.to_string())),
                show(row.gauss_smolyak.map(|n| n.to_string())),
                show(row.nested_smolyak.map(|n| n.to_string())),
                show(row.adaptive.map(|n| n.to_string())),
            );
        }
    }
    Ok(())
}
