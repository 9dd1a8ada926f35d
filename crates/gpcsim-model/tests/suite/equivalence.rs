//! The truck written as a model file and the truck built in Rust run through the same Galerkin
//! path to the same numbers.

use gpcsim::galerkin::Galerkin;
use gpcsim::integrate::SolverSettings;
use gpcsim::system::Problem;
use gpcsim::test_models::truck::TruckParams;
use gpcsim::tolerance::EXACT_RELATIVE;

#[test]
fn model_file_truck_reproduces_the_built_in_launch() {
    let text = gpcsim_model::embedded("truck-launch").expect("embedded truck");
    let model = gpcsim_model::parse(text, "truck-launch.toml").unwrap();
    let built = Problem::new(TruckParams::default().system().unwrap()).unwrap();
    let degree = 3;
    let a = Galerkin::new(&model.problem(), degree, model.settings)
        .unwrap()
        .run()
        .unwrap()
        .trajectory
        .statistics();
    let b = Galerkin::new(&built, degree, SolverSettings::default())
        .unwrap()
        .run()
        .unwrap()
        .trajectory
        .statistics();
    assert_eq!(a.len(), b.len());
    for r in 0..a.len() {
        for s in 0..4 {
            let (ma, mb) = (a.mean(r, s), b.mean(r, s));
            let (sa, sb) = (a.std(r, s), b.std(r, s));
            assert!(
                (ma - mb).abs() <= EXACT_RELATIVE * mb.abs().max(1e-300),
                "mean r={r} s={s}: {ma} vs {mb}"
            );
            assert!(
                (sa - sb).abs() <= EXACT_RELATIVE * sb.abs().max(1e-300),
                "std r={r} s={s}: {sa} vs {sb}"
            );
        }
    }
}
