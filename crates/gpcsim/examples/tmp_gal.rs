use gpcsim::{galerkin::Galerkin, launch::TruckParams, system::Integrator};
use std::time::Instant;
fn main() {
    let sys = TruckParams::default().system(Integrator::Euler).unwrap();
    let t0 = Instant::now();
    let g = Galerkin::new(&sys, 4).unwrap();
    println!(
        "offline {:?} M={} flops/step={}",
        t0.elapsed(),
        g.terms(),
        g.flops_per_step()
    );
    let mut ws = g.workspace();
    let mut best = f64::MAX;
    for _ in 0..std::env::var("REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(30)
    {
        let mut x = g.initial().to_vec();
        let t1 = Instant::now();
        g.predict(0, 2400, &mut x, &mut ws, None).unwrap();
        best = best.min(t1.elapsed().as_secs_f64());
    }
    println!("online best {:.3} ms", best * 1e3);
}
