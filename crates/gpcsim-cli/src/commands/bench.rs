//! `gpcsim bench`: the speed targets, measured (best of several runs), as a table.

use clap::Args;
use gpcsim::basis::Basis;
use gpcsim::family::Family;
use gpcsim::galerkin::Galerkin;
use gpcsim::montecarlo::MonteCarlo;
use gpcsim::tensor::TensorBuilder;
use gpcsim::test_models::truck::{HandGalerkin, TruckParams};
use std::time::Instant;

/// Measures the speed targets.
///
/// Measures the speed targets: tensor builds, the Galerkin offline and online phases of the
/// truck launch of models/truck-launch.toml (online on one core), the compiled against the
/// hand-written online step, and Monte Carlo with 10^6 samples on all cores.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Repetitions of each short measurement (the best is reported), 1 to 100.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true, value_parser = crate::output::usize_at_least::<1>)]
    pub repeat: usize,
    /// Monte Carlo samples: 0 to skip, else 2 to 10^8.
    #[arg(long, default_value_t = 1_000_000, allow_negative_numbers = true, value_parser = crate::output::at_least::<0>)]
    pub mc: u64,
}

/// Most repetitions: the slowest measurement takes about 0.1 s.
const MAX_REPEAT: usize = 100;
/// Most Monte Carlo samples: about 12 minutes on two cores.
const MAX_MC: u64 = 100_000_000;

fn best<T>(repeat: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    (best, last.expect("at least one repetition"))
}

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    if args.repeat > MAX_REPEAT {
        anyhow::bail!("--repeat must be at most {MAX_REPEAT}, got {}", args.repeat);
    }
    if args.mc == 1 || args.mc > MAX_MC {
        anyhow::bail!(
            "--mc must be 0 (to skip) or from 2 to {MAX_MC} samples, got {}",
            args.mc
        );
    }
    let mut rows: Vec<Vec<String>> = Vec::new();
    let mut push = |what: String, seconds: f64, target: &str, note: String| {
        rows.push(vec![
            what,
            format!("{:.3} ms", seconds * 1e3),
            target.to_string(),
            note,
        ]);
    };
    for (dims, degree, order, target) in [
        (4, 5, 3, "< 100 ms"),
        (4, 5, 4, "< 100 ms"),
        (10, 4, 3, "< 2 s"),
    ] {
        let basis = Basis::total_degree(dims, degree)?;
        let families = vec![Family::Hermite; dims];
        let slots: Vec<&Basis> = (0..order).map(|_| &basis).collect();
        let (s, nnz) = best(args.repeat.min(5), || {
            TensorBuilder::new(&families, &slots).map(|b| b.build().nnz())
        });
        push(
            format!(
                "tensor order {order}, n = {dims}, p = {degree} (M = {})",
                basis.len()
            ),
            s,
            target,
            format!("{} nonzeros", nnz?),
        );
    }

    let text = gpcsim_model::embedded("truck-launch")
        .ok_or_else(|| anyhow::anyhow!("embedded truck model missing"))?;
    let model = gpcsim_model::parse(text, "truck-launch.toml")?;
    let problem = model.problem();
    let (s, g) = best(args.repeat, || Galerkin::new(&problem, 4, model.settings));
    let g = g?;
    push(
        "launch gPC p = 4: offline phase".into(),
        s,
        "< 50 ms",
        format!("M = {}", g.terms()),
    );
    let one_core = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let steps = problem.grid.steps();
    let mut ws = g.workspace();
    let (s, _) = one_core.install(|| {
        best(args.repeat, || {
            let mut x = g.initial().to_vec();
            g.predict(0, steps, &mut x, &mut ws, None)
        })
    });
    push(
        format!("launch gPC p = 4: online, {steps} Euler steps, 1 core"),
        s,
        "< 20 ms",
        format!("{} FLOPs/step", g.flops_per_step()),
    );
    let compiled = s;
    // The hand-written oracle of the same terms (tests' support code), for comparison.
    let params = TruckParams::default();
    let mut hand = HandGalerkin::new(&params, 4)?;
    let dt = problem.grid.dt();
    let (s, _) = best(args.repeat, || {
        let mut x = g.initial().to_vec();
        let mut dx = vec![0.0; x.len()];
        for k in 0..steps {
            hand.rhs(problem.grid.time(k), k, &x, &mut dx);
            for (xi, d) in x.iter_mut().zip(&dx) {
                *xi += dt * d;
            }
        }
        x
    });
    push(
        "launch gPC p = 4: hand-written right-hand side, same steps".into(),
        s,
        "compiled within 20 %",
        format!("compiled / hand-written = {:.2}", compiled / s),
    );
    if args.mc > 0 {
        let t = Instant::now();
        let mc = MonteCarlo::new(args.mc, 1)?
            .with_settings(model.settings)
            .run(&problem, &mut |_, _| {})?;
        push(
            format!(
                "launch Monte Carlo, N = {}, {} threads",
                args.mc,
                rayon::current_num_threads()
            ),
            t.elapsed().as_secs_f64(),
            "< 10 s (N = 10^6)",
            format!("{} FLOPs/step/sample", mc.flops_per_sample_step),
        );
    }
    crate::output::out!(
        "{}",
        gpcsim_report::table::format_table(&["benchmark", "best time", "target", "note"], &rows)
    );
    Ok(())
}
