//! The example models: each compiles, and its compiled right-hand side agrees with a direct
//! evaluation of the formula it is meant to be.

use crate::Rng;
use gpcsim::distribution::Distribution;
use gpcsim::integrate::Integrator;
use gpcsim::system::{Expression, Monomial, System};
use gpcsim_model::{Model, embedded, embedded_names, parse};

fn model(name: &str) -> Model {
    let text = embedded(name).unwrap_or_else(|| panic!("no embedded model {name}"));
    let model = parse(text, &format!("models/{name}.toml")).unwrap_or_else(|e| panic!("{e}"));
    model.system.validate().unwrap();
    model
}

fn rates(system: &System, t: f64, k: usize, u: &[f64], x: &[f64]) -> Vec<f64> {
    system
        .rates
        .iter()
        .map(|r| r.eval(&system.time_functions, t, k, u, x))
        .collect()
}

fn assert_close(got: f64, want: f64, tolerance: f64, what: &str) {
    let scale = want.abs().max(1.0);
    assert!(
        (got - want).abs() <= tolerance * scale,
        "{what}: compiled {got}, direct {want}, relative difference {}",
        (got - want).abs() / scale
    );
}

#[test]
fn embedded_models_are_listed_and_compile() {
    assert_eq!(
        embedded_names(),
        &[
            "truck-launch",
            "decay-uniform",
            "decay-gamma",
            "ishigami",
            "oscillator-beta"
        ]
    );
    for name in embedded_names() {
        let m = model(name);
        assert_eq!(&m.name, name);
        assert_eq!(&m.system.name, name);
        // The files on disk are the embedded ones.
        let path = format!("{}/../../models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let from_disk = gpcsim_model::load(std::path::Path::new(&path)).unwrap();
        assert_eq!(from_disk.name, m.name);
    }
    assert!(embedded("truck-launch.toml").is_some());
    assert!(embedded("no-such-model").is_none());
}

/// The spec's truck (launch-model.md), straight from its physics.
struct Truck {
    i_e: f64,
    i_t: f64,
    i_out: f64,
    r_1: f64,
    r_2: f64,
    r_fd: f64,
    a: [f64; 3],
    b: [f64; 3],
    m: f64,
    r_t: f64,
    i_w: f64,
    rho: f64,
    c_d: f64,
    a_f: f64,
    mu: f64,
    g: f64,
    theta: f64,
    alpha_e: f64,
    u2: f64,
    t_shift: f64,
    r_c: f64,
    dt: f64,
}

const TRUCK: Truck = Truck {
    i_e: 0.30,
    i_t: 0.09,
    i_out: 1.0,
    r_1: 4.696,
    r_2: 2.985,
    r_fd: 3.55,
    a: [4.367e-3, -0.903e-3, -2.085e-3],
    b: [8.769e-3, -7.670e-3, -0.183e-3],
    m: 2700.0,
    r_t: 0.39,
    i_w: 6.0,
    rho: 1.2,
    c_d: 0.43,
    a_f: 3.54,
    mu: 0.012,
    g: 9.81,
    theta: 0.0,
    alpha_e: 0.0,
    u2: 60.0,
    t_shift: 2.0,
    r_c: 700.0,
    dt: 1e-3,
};

impl Truck {
    /// The right-hand side at step `k` (t = k dt), inputs `[c, d, u1, lambda_c]`, states
    /// `[omega_e, omega_s, omega_r, tau_s]`; the clutch ramp is on for k >= round(t_shift/dt).
    fn rhs(&self, k: usize, u: &[f64], x: &[f64]) -> [f64; 4] {
        let t = k as f64 * self.dt;
        let [c, d, u1, lambda_c] = [u[0], u[1], u[2], u[3]];
        let [w_e, w_s, w_r, tau_s] = [x[0], x[1], x[2], x[3]];
        let g_ratio = self.r_1 * self.r_fd;
        let w_t = g_ratio * w_s;
        let tau_e = u1 * t + self.u2;
        let tau_im = self.a[0] * w_e * w_e + self.a[1] * w_e * w_t + self.a[2] * w_t * w_t;
        let tau_t = self.b[0] * w_e * w_e + self.b[1] * w_e * w_t + self.b[2] * w_t * w_t;
        let on = k >= (self.t_shift / self.dt).round() as usize;
        let tau_c = if on {
            self.r_c * (t - self.t_shift) + lambda_c
        } else {
            0.0
        };
        let i_eq = self.i_t * g_ratio * g_ratio + self.i_out;
        let i_v = self.m * self.r_t * self.r_t + self.i_w;
        let tau_load = 0.5 * self.rho * self.c_d * self.a_f * self.r_t.powi(3) * w_r * w_r
            + self.m * self.g * self.r_t * (self.theta.sin() + self.mu * self.theta.cos());
        let dw_e = ((1.0 - self.alpha_e) * tau_e - tau_im) / self.i_e;
        let dw_s = (g_ratio * tau_t - (self.r_1 - self.r_2) * self.r_fd * tau_c - tau_s) / i_eq;
        let dw_r = (tau_s - tau_load) / i_v;
        let dtau_s = c * (w_s - w_r) + d * (dw_s - dw_r);
        [dw_e, dw_s, dw_r, dtau_s]
    }
}

#[test]
fn truck_rates_match_the_spec_physics() {
    let m = model("truck-launch");
    let s = &m.system;
    assert_eq!(s.state_names(), ["omega_e", "omega_s", "omega_r", "tau_s"]);
    assert_eq!(
        s.states
            .iter()
            .map(|st| st.unit.as_str())
            .collect::<Vec<_>>(),
        ["rad/s", "rad/s", "rad/s", "N·m"]
    );
    assert_eq!(s.input_names(), ["c", "d", "u1", "lambda_c"]);
    let moments: Vec<(f64, f64)> = s
        .inputs
        .iter()
        .map(|i| {
            assert!(matches!(i.distribution, Distribution::Normal(_)));
            (i.distribution.mean(), i.distribution.variance().sqrt())
        })
        .collect();
    assert_eq!(
        moments,
        [(20000.0, 2000.0), (150.0, 15.0), (120.0, 24.0), (0.0, 20.0)]
    );
    assert_eq!(s.grid.steps(), 2400);
    assert_eq!(s.grid.dt(), 1e-3);
    assert_eq!(m.settings.integrator, Integrator::Euler);
    assert!(s.is_polynomial());
    let mut x0 = [f64::NAN; 4];
    s.initial_values(&[20000.0, 150.0, 120.0, 0.0], &mut x0);
    assert_eq!(x0, [75.0, 0.0, 0.0, 0.0]);

    let mut rng = Rng::new(2024);
    let steps = [0, 1, 500, 1999, 2000, 2001, 2200, 2400];
    for &k in &steps {
        for _ in 0..25 {
            let u = [
                rng.uniform(14000.0, 26000.0),
                rng.uniform(100.0, 200.0),
                rng.uniform(50.0, 200.0),
                rng.uniform(-60.0, 60.0),
            ];
            let x = [
                rng.uniform(60.0, 300.0),
                rng.uniform(0.0, 40.0),
                rng.uniform(0.0, 40.0),
                rng.uniform(-500.0, 4000.0),
            ];
            let got = rates(s, s.grid.time(k), k, &u, &x);
            let want = TRUCK.rhs(k, &u, &x);
            for e in 0..4 {
                assert_close(got[e], want[e], 1e-12, &format!("rate {e} at k = {k}"));
            }
        }
    }
}

fn find_time_function(system: &System, description: &str) -> usize {
    system
        .time_functions
        .iter()
        .position(|f| f.description == description)
        .unwrap_or_else(|| {
            let all: Vec<_> = system
                .time_functions
                .iter()
                .map(|f| &f.description)
                .collect();
            panic!("no time function {description:?} in {all:?}")
        })
}

fn has_term(
    e: &Expression,
    tf: Option<usize>,
    inputs: &Monomial,
    states: &Monomial,
    c: f64,
) -> bool {
    e.terms.iter().any(|t| {
        t.time_function == tf
            && &t.inputs == inputs
            && &t.states == states
            && (t.coefficient - c).abs() <= 1e-14 * c.abs()
    })
}

#[test]
fn truck_structure_after_compilation() {
    let m = model("truck-launch");
    let s = &m.system;
    let k = |name: &str| m.constant(name).unwrap();
    let (we, ws, tau_s) = (0, 1, 3);
    let (d, u1, lambda_c) = (1, 2, 3);
    let one = Monomial::one();
    let sq = |v| Monomial::from_powers([(v, 2)]);
    let prod = |a, b| Monomial::from_powers([(a, 1), (b, 1)]);

    // Three time functions, shared by all rates.
    assert_eq!(s.time_functions.len(), 3);
    let t_fn = find_time_function(s, "t");
    let step = find_time_function(s, "step(k_step - 2000)");
    let ramp = find_time_function(s, "(t - 2)*step(k_step - 2000)");

    // omega_e: k11*(u1*t + u2) + k12*we^2 + k13*we*ws + k14*ws^2, exactly these five terms.
    let r = &s.rates[we];
    assert_eq!(r.terms.len(), 5);
    assert!(r.nonpolynomial.is_empty());
    assert!(has_term(r, Some(t_fn), &Monomial::var(u1), &one, k("k11")));
    assert!(has_term(r, None, &one, &one, k("k11") * 60.0));
    assert!(has_term(r, None, &one, &sq(we), k("k12")));
    assert!(has_term(r, None, &one, &prod(we, ws), k("k13")));
    assert!(has_term(r, None, &one, &sq(ws), k("k14")));

    // tau_s: products of three uncertain factors (d * omega_e^2), and the clutch terms.
    let r = &s.rates[tau_s];
    assert!(has_term(r, None, &Monomial::var(d), &sq(we), k("k21")));
    assert!(has_term(
        r,
        None,
        &Monomial::var(d),
        &prod(we, ws),
        k("k22")
    ));
    assert!(has_term(r, Some(step), &prod(d, lambda_c), &one, k("k24")));
    assert!(has_term(
        r,
        Some(ramp),
        &Monomial::var(d),
        &one,
        k("k24") * 700.0
    ));
    assert!(has_term(
        r,
        None,
        &Monomial::var(0),
        &Monomial::var(ws),
        1.0
    ));
    assert!(has_term(
        r,
        None,
        &Monomial::var(0),
        &Monomial::var(2),
        -1.0
    ));
    // No term without d or c: the rate is c*(...) + d*(...).
    assert!(
        r.terms
            .iter()
            .all(|t| t.inputs.powers().iter().any(|&(v, _)| v <= 1))
    );
    // theta = 0 and alpha_e = 0 fold away: k33 = -m g r_t mu / I_v, k11 = 1/I_e.
    assert_eq!(k("k11"), 1.0 / 0.3);
    assert_close(
        k("k33"),
        -2700.0 * 9.81 * 0.39 * 0.012 / (2700.0 * 0.39 * 0.39 + 6.0),
        1e-15,
        "k33",
    );
    assert_eq!(k("G"), 4.696 * 3.55);
}

#[test]
fn truck_clutch_switches_at_the_spec_step() {
    let m = model("truck-launch");
    let s = &m.system;
    let step = &s.time_functions[find_time_function(s, "step(k_step - 2000)")];
    let ramp = &s.time_functions[find_time_function(s, "(t - 2)*step(k_step - 2000)")];
    let t_shift = m.constant("t_shift").unwrap();
    let dt = s.grid.dt();
    let k_shift = (t_shift / dt).round() as usize;
    assert_eq!(k_shift, 2000);
    assert_eq!(m.constant("omega_e0"), Some(75.0));
    for k in 0..=s.grid.steps() {
        let on = k >= k_shift;
        // At every stage time of step k (RK4: t_k, t_k + dt/2, t_k + dt): on by k, ramp by t.
        for t in [
            s.grid.time(k),
            s.grid.time(k) + 0.5 * dt,
            s.grid.time(k) + dt,
        ] {
            assert_eq!(step.eval(t, k), if on { 1.0 } else { 0.0 }, "k = {k}");
            assert_eq!(
                ramp.eval(t, k),
                if on { t - t_shift } else { 0.0 },
                "k = {k}, t = {t}"
            );
        }
    }
}

#[test]
fn decay_models() {
    for (name, dist) in [
        ("decay-uniform", "uniform(low=0.5, high=1.5)"),
        ("decay-gamma", "gamma(shape=2, scale=0.25)"),
    ] {
        let m = model(name);
        let s = &m.system;
        assert_eq!(s.inputs[0].distribution.describe(), dist);
        assert_eq!(s.grid.steps(), 1000);
        assert!(s.is_polynomial());
        let mut y0 = [0.0];
        s.initial_values(&[1.0], &mut y0);
        assert_eq!(y0, [1.0]);
        let mut rng = Rng::new(7);
        for _ in 0..20 {
            let (k, y, t) = (
                rng.uniform(0.0, 2.0),
                rng.uniform(-2.0, 2.0),
                rng.uniform(0.0, 1.0),
            );
            assert_eq!(rates(s, t, 0, &[k], &[y])[0], -k * y);
        }
    }
}

fn ishigami(x: &[f64]) -> f64 {
    x[0].sin() + 7.0 * x[1].sin().powi(2) + 0.1 * x[2].powi(4) * x[0].sin()
}

#[test]
fn ishigami_is_one_euler_step_of_the_function() {
    let m = model("ishigami");
    let s = &m.system;
    assert_eq!(s.grid.steps(), 1);
    assert_eq!(s.grid.dt(), 1.0);
    assert!(!s.is_polynomial());
    let pi = std::f64::consts::PI;
    for input in &s.inputs {
        assert_eq!(
            input.distribution.describe(),
            format!("uniform(low={}, high={pi})", -pi)
        );
    }
    let r = &s.rates[0];
    assert!(r.terms.is_empty());
    assert_eq!(r.nonpolynomial.len(), 3);
    let deps: Vec<&[usize]> = r
        .nonpolynomial
        .iter()
        .map(|h| h.inputs.as_slice())
        .collect();
    assert_eq!(deps, [&[0][..], &[1], &[0, 2]]);
    assert!(r.nonpolynomial.iter().all(|h| h.states.is_empty()));
    let mut rng = Rng::new(11);
    for _ in 0..50 {
        let x = [
            rng.uniform(-pi, pi),
            rng.uniform(-pi, pi),
            rng.uniform(-pi, pi),
        ];
        let mut y0 = [f64::NAN];
        s.initial_values(&x, &mut y0);
        let y1 = y0[0] + s.grid.dt() * rates(s, 0.0, 0, &x, &y0)[0];
        assert_close(y1, ishigami(&x), 1e-14, "ishigami");
    }
}

#[test]
fn oscillator_rates() {
    let m = model("oscillator-beta");
    let s = &m.system;
    assert_eq!(m.settings.integrator, Integrator::Rk4);
    assert_eq!(m.settings.record_every(), 10);
    assert_eq!(
        s.inputs[1].distribution.describe(),
        "beta(alpha=2, beta=5, low=0.05, high=0.3)"
    );
    assert!(s.is_polynomial());
    // v' has the degree-3 product zeta*omega*v.
    assert!(has_term(
        &s.rates[1],
        None,
        &Monomial::from_powers([(0, 1), (1, 1)]),
        &Monomial::var(1),
        -2.0
    ));
    let mut rng = Rng::new(5);
    for _ in 0..20 {
        let u = [rng.uniform(1.5, 2.5), rng.uniform(0.05, 0.3)];
        let x = [rng.uniform(-1.0, 1.0), rng.uniform(-3.0, 3.0)];
        let got = rates(s, 0.3, 0, &u, &x);
        assert_eq!(got[0], x[1]);
        assert_close(
            got[1],
            -2.0 * u[1] * u[0] * x[1] - u[0] * u[0] * x[0],
            1e-14,
            "v'",
        );
    }
}

#[test]
fn like_terms_merge_and_zero_terms_drop() {
    let text = r#"
name = "merge"
[time]
t_end = 1
dt = 0.5
method = "rk4"
[constants]
zero = 0
[[input]]
name = "k"
distribution = "normal"
mean = 1
std = 0.1
[[state]]
name = "y"
initial = "2*k - k"
rate = "k*y + y*k - 2*k*y + zero*sin(y) + 3*y^2*k + (y + k)^2 + sin(t)*y + y*sin(t) + 0*t"
"#;
    let m = parse(text, "merge.toml").unwrap();
    let s = &m.system;
    let r = &s.rates[0];
    // 3 y^2 k + y^2 + 2 y k + k^2 + 2 sin(t) y.
    assert!(r.nonpolynomial.is_empty(), "{:?}", r.nonpolynomial);
    assert_eq!(r.terms.len(), 5, "{:?}", r.terms);
    assert_eq!(s.time_functions.len(), 1);
    assert_eq!(s.time_functions[0].description, "sin(t)");
    let sin_t = Some(0);
    assert!(has_term(r, sin_t, &Monomial::one(), &Monomial::var(0), 2.0));
    assert!(has_term(
        r,
        None,
        &Monomial::var(0),
        &Monomial::from_powers([(0, 2)]),
        3.0
    ));
    assert_eq!(s.initial[0].terms.len(), 1);
    assert_eq!(s.initial[0].terms[0].inputs, Monomial::var(0));
    assert_eq!(s.initial[0].terms[0].coefficient, 1.0);
}

#[test]
fn nonpolynomial_terms_evaluate_whole_products() {
    let text = r#"
name = "np"
[time]
t_end = 1
dt = 0.5
method = "euler"
[constants]
c = 3
[[input]]
name = "k"
distribution = "normal"
mean = 1
std = 0.1
[[input]]
name = "q"
distribution = "uniform"
low = 1
high = 2
[let]
damp = "exp(-k*y)"
[[state]]
name = "y"
initial = "exp(q)"
rate = "c*k*damp*(1 + y) + y/(1 + q^2) + max(y, t) + 2^q*t + y^-2 + t^0.5*y + step(y - 1)*y/c"
[[state]]
name = "z"
initial = 1
rate = "-z/(t + 1) + abs(k)*z^2"
"#;
    let m = parse(text, "np.toml").unwrap();
    let s = &m.system;
    assert!(!s.is_polynomial());
    let direct = |t: f64, u: &[f64], x: &[f64]| {
        let (k, q, y, z) = (u[0], u[1], x[0], x[1]);
        [
            3.0 * k * (-k * y).exp() * (1.0 + y)
                + y / (1.0 + q * q)
                + y.max(t)
                + 2f64.powf(q) * t
                + y.powi(-2)
                + t.sqrt() * y
                + if y - 1.0 >= 0.0 { y / 3.0 } else { 0.0 },
            -z / (t + 1.0) + k.abs() * z * z,
        ]
    };
    let mut rng = Rng::new(3);
    for _ in 0..50 {
        let u = [rng.uniform(-1.0, 2.0), rng.uniform(1.0, 2.0)];
        let x = [rng.uniform(0.2, 2.0), rng.uniform(-2.0, 2.0)];
        let t = rng.uniform(0.0, 1.0);
        let got = rates(s, t, 0, &u, &x);
        let want = direct(t, &u, &x);
        for e in 0..2 {
            assert_close(got[e], want[e], 1e-13, &format!("rate {e}"));
        }
        let mut x0 = [0.0; 2];
        s.initial_values(&u, &mut x0);
        assert_eq!(x0, [u[1].exp(), 1.0]);
    }
    // Dependencies are listed per term.
    for h in &s.rates[0].nonpolynomial {
        assert!(h.states.iter().all(|&v| v == 0), "{}", h.description);
    }
    let z_rate = &s.rates[1];
    assert_eq!(z_rate.nonpolynomial.len(), 1, "abs(k)*z^2");
    assert_eq!(z_rate.nonpolynomial[0].inputs, [0]);
    assert_eq!(z_rate.nonpolynomial[0].states, [1]);
    assert_eq!(z_rate.terms.len(), 1, "-z/(t + 1) is polynomial in z");
    assert_eq!(
        s.time_functions[z_rate.terms[0].time_function.unwrap()].description,
        "(t + 1)^(-1)"
    );
}
