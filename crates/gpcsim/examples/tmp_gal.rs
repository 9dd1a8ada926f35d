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
    for t in g.tensors() {
        println!("  {} nnz={}", t.name, t.nonzeros);
    }
    let mut ws = g.workspace();
    for _ in 0..5 {
        let mut x = g.initial().to_vec();
        let t1 = Instant::now();
        g.predict(0, 2400, &mut x, &mut ws, None).unwrap();
        println!(
            "online {:?}  we mean {} ts mean {}",
            t1.elapsed(),
            x[0],
            x[3 * 70]
        );
    }
    let r = g.run().unwrap();
    let tr = &r.trajectory;
    let last = tr.len() - 1;
    for s in 0..4 {
        println!(
            "state {s}: mean {} std {}",
            tr.mean(last, s),
            tr.std(last, s)
        );
    }
}
