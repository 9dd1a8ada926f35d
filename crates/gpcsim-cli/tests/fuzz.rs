//! Generated command lines for every subcommand, run through the real binary: valid and invalid
//! numbers, huge and negative values, unknown options, option combinations, the embedded models
//! and a few bad files. Whatever the arguments, `gpcsim` must never panic, never run past the
//! time limit, and fail only with exactly one line on stderr that starts with `error:`.
//!
//! Valid runs are kept small (`--mc 2000`, `--no-mc`, `--samples 200`, `--max-degree 2`,
//! `--mc-samples 100,200`, degrees 1 and 2, the decay models), so that the whole test takes well
//! under a minute on two cores. The generator is deterministic; set `GPCSIM_FUZZ_SEED` to a
//! number to explore other cases and `GPCSIM_FUZZ_CASES` to run more of them.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Wall-time limit of one run.
const LIMIT: Duration = Duration::from_secs(10);

/// Files the generated command lines refer to.
struct Files {
    dir: PathBuf,
    models: Vec<String>,
    bad_models: Vec<String>,
    params: Vec<String>,
}

impl Files {
    fn new() -> Self {
        let dir = std::env::temp_dir().join(format!("gpcsim-fuzz-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let models_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
        let path = |p: &Path| p.to_str().unwrap().to_string();
        let models = [
            "decay-uniform",
            "decay-gamma",
            "ishigami",
            "oscillator-beta",
        ]
        .iter()
        .map(|m| path(&models_dir.join(format!("{m}.toml"))))
        .collect();
        let write = |name: &str, bytes: &[u8]| {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            path(&p)
        };
        let big = dir.join("big.toml");
        std::fs::File::create(&big)
            .unwrap()
            .set_len((16 << 20) + 1)
            .unwrap();
        let mut bad_models = vec![
            write("empty.toml", b""),
            write("binary.toml", &[0xff, 0xfe, 0x00, b'n']),
            write("not-toml.toml", b"name = \"x\n[time"),
            write(
                "bad-rate.toml",
                b"name = \"bad\"\n[time]\nt_end = 1.0\ndt = 1e-3\nmethod = \"euler\"\n\
                  [[input]]\nname = \"k\"\ndistribution = \"gamma\"\nshape = 1e16\nscale = 1.0\n\
                  [[state]]\nname = \"y\"\ninitial = \"1\"\nrate = \"-kk*y\"\n",
            ),
            path(&big),
            path(&dir),
            path(&dir.join("missing.toml")),
            "decay-uniform".to_string(), // an embedded name is not a file for `run`
            "/dev/zero".to_string(),
        ];
        let fifo = dir.join("fifo.toml");
        if Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success())
        {
            bad_models.push(path(&fifo));
        }
        // Params files are read as model files are: /dev/zero and a FIFO are refused at once.
        let mut params = vec![
            write(
                "params.toml",
                b"dt = 2e-3\n[u1]\nmean = 150.0\nstd = 30.0\n",
            ),
            write("params-bad.toml", b"nope = 1.0\n"),
            write("params-dt.toml", b"dt = 7e-4\n"),
            write("params-binary.toml", &[0xff, 0xfe]),
            path(&big),
            path(&dir),
            path(&dir.join("missing.toml")),
            "/dev/zero".to_string(),
        ];
        if fifo.exists() {
            params.push(path(&fifo));
        }
        Self {
            dir,
            models,
            bad_models,
            params,
        }
    }
}

impl Drop for Files {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// One option: present with probability `p`, with a value from `valid` or, one time in five,
/// from `invalid` (a flag when both are empty).
fn opt(p: f64, name: &'static str, valid: &[&str], invalid: &[&str]) -> BoxedStrategy<Vec<String>> {
    let owned = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<String>>();
    let (valid, invalid) = (owned(valid), owned(invalid));
    let value: BoxedStrategy<Option<String>> = match (valid.is_empty(), invalid.is_empty()) {
        (true, true) => Just(None).boxed(),
        (false, true) => prop::sample::select(valid).prop_map(Some).boxed(),
        (true, false) => prop::sample::select(invalid).prop_map(Some).boxed(),
        (false, false) => prop_oneof![
            4 => prop::sample::select(valid).prop_map(Some),
            1 => prop::sample::select(invalid).prop_map(Some),
        ]
        .boxed(),
    };
    prop::option::weighted(p, value)
        .prop_map(move |v| match v {
            None => Vec::new(),
            Some(None) => vec![name.to_string()],
            Some(Some(v)) => vec![name.to_string(), v],
        })
        .boxed()
}

/// Always one of `choices` (each a run of tokens).
fn one_of(choices: &[&[&str]]) -> BoxedStrategy<Vec<String>> {
    let choices: Vec<Vec<String>> = choices
        .iter()
        .map(|c| c.iter().map(|s| s.to_string()).collect())
        .collect();
    prop::sample::select(choices).boxed()
}

/// A value from a runtime pool, always present.
fn positional(values: Vec<String>) -> BoxedStrategy<Vec<String>> {
    prop::sample::select(values).prop_map(|v| vec![v]).boxed()
}

/// Tokens that belong to no subcommand, or not here.
const STRAY: &[&str] = &["--bogus", "-x", "--dims", "--points=3", "--", "-1", "extra"];

/// The subcommand's tokens, shuffled by option (each option keeps its value).
fn command(
    name: &'static str,
    parts: Vec<BoxedStrategy<Vec<String>>>,
) -> BoxedStrategy<Vec<String>> {
    let mut parts = parts;
    parts.push(opt(0.03, "--help", &[], &[]));
    parts.push(
        prop::option::weighted(0.06, prop::sample::select(STRAY))
            .prop_map(|s| s.map_or_else(Vec::new, |s| vec![s.to_string()]))
            .boxed(),
    );
    parts
        .prop_flat_map(|groups| Just(groups).prop_shuffle())
        .prop_map(move |groups| {
            let mut args = vec![name.to_string()];
            args.extend(groups.into_iter().flatten());
            args
        })
        .boxed()
}

/// Invalid whole numbers: zero where it is not allowed, negative, fractional, huge, junk.
const BAD_COUNTS: &[&str] = &[
    "0",
    "-1",
    "-0",
    "2.5",
    "1e3",
    "x",
    "",
    "18446744073709551616",
    "99999999999999999999999999999999999999999",
];

fn quad() -> BoxedStrategy<Vec<String>> {
    let points = || {
        opt(
            0.97,
            "--points",
            &["1", "2", "5", "12", "2000"],
            &["2001", "10000000", "-3", "1.5", "x"],
        )
    };
    prop_oneof![
        // Any family with any parameters.
        command(
            "quad",
            vec![
                opt(
                    0.97,
                    "--family",
                    &["hermite", "legendre", "laguerre", "jacobi"],
                    &["chebyshev"]
                ),
                points(),
                opt(0.4, "--alpha", &["0.5", "-0.5", "50"], &["1e16", "nan"]),
                opt(0.3, "--beta", &["0.5", "3"], &["1e20"]),
                opt(0.05, "--force", &[], &[]),
            ],
        ),
        // The parameters of the families that have them, at and beyond their ranges.
        command(
            "quad",
            vec![
                one_of(&[&["--family", "laguerre"]]),
                points(),
                opt(
                    0.8,
                    "--alpha",
                    &["0.5", "-0.5", "50", "1e6", "-0.999"],
                    &["1e16", "-1", "nan", "inf", "1000001"]
                ),
            ],
        ),
        command(
            "quad",
            vec![
                one_of(&[&["--family", "jacobi"]]),
                points(),
                opt(
                    0.7,
                    "--alpha",
                    &["0.5", "-0.5", "1000", "-0.999999"],
                    &["1e20", "-1", "-0.9999999", "nan"]
                ),
                opt(
                    0.7,
                    "--beta",
                    &["0.5", "3", "1000", "-0.999999"],
                    &["1e20", "-2", "1000.5"]
                ),
            ],
        ),
    ]
    .boxed()
}

fn basis() -> BoxedStrategy<Vec<String>> {
    let q = || {
        opt(
            0.3,
            "--q",
            &["1", "0.5", "0.25"],
            &["0", "-0.5", "2", "nan"],
        )
    };
    prop_oneof![
        3 => command(
            "basis",
            vec![
                opt(
                    0.97,
                    "--dims",
                    &["1", "2", "4", "30", "1000"],
                    &[BAD_COUNTS, &["1000000000000", "18446744073709551615"]].concat(),
                ),
                opt(0.97, "--degree", &["0", "1", "2", "3", "100", "1000"], &["1001", "2.5", "-1"]),
                q(),
            ],
        ),
        // --force builds what it is asked for: only small bases, or ones it still refuses
        // (a forced basis of 10⁹ entries is a legitimate long run).
        1 => command(
            "basis",
            vec![
                one_of(&[
                    &["--dims", "4", "--degree", "3"],
                    &["--dims", "30", "--degree", "2"],
                    &["--dims", "2", "--degree", "1000"],
                    &["--dims", "30", "--degree", "100"],
                    &["--dims", "1000000000000", "--degree", "0"],
                    &["--dims", "18446744073709551615", "--degree", "1000"],
                ]),
                one_of(&[&["--force"]]),
                q(),
            ],
        ),
    ]
    .boxed()
}

fn tensor() -> BoxedStrategy<Vec<String>> {
    let family = || {
        opt(
            0.3,
            "--family",
            &["hermite", "legendre", "laguerre", "jacobi"],
            &["bogus"],
        )
    };
    let alpha = || opt(0.2, "--alpha", &["0.5", "2"], &["1e16", "-2"]);
    let beta = || opt(0.15, "--beta", &["0.5"], &["1e20"]);
    prop_oneof![
        3 => command(
            "tensor",
            vec![
                opt(0.97, "--dims", &["1", "2", "4", "10"], &[BAD_COUNTS, &["1000000000000"]].concat()),
                opt(0.97, "--degree", &["0", "1", "2", "3", "200"], &[BAD_COUNTS, &["1001"]].concat()),
                opt(0.7, "--order", &["2", "3", "4", "8"], &["1", "9", "1000", "-2", "x"]),
                family(),
                alpha(),
                beta(),
            ],
        ),
        // --force builds up to 64 GiB: only small tensors, or ones it still refuses.
        1 => command(
            "tensor",
            vec![
                one_of(&[
                    &["--dims", "4", "--degree", "3", "--order", "4"],
                    &["--dims", "2", "--degree", "2", "--order", "5"],
                    &["--dims", "4", "--degree", "3", "--order", "8"],
                    &["--dims", "30", "--degree", "9"],
                    &["--dims", "1", "--degree", "200", "--order", "4"],
                    &["--dims", "1000000000000", "--degree", "1"],
                ]),
                one_of(&[&["--force"]]),
                family(),
                alpha(),
            ],
        ),
    ]
    .boxed()
}

fn model() -> BoxedStrategy<Vec<String>> {
    let names: Vec<String> = [
        "truck-launch",
        "decay-uniform",
        "decay-gamma.toml",
        "ishigami",
        "oscillator-beta",
        "nope",
        "",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    command(
        "model",
        vec![
            prop::option::weighted(0.9, prop::sample::select(names))
                .prop_map(|v| v.into_iter().collect())
                .boxed(),
        ],
    )
}

fn run(files: &Files) -> BoxedStrategy<Vec<String>> {
    let mut paths = files.models.clone();
    paths.extend(files.models.clone()); // valid models twice as often as bad files
    paths.extend(files.bad_models.iter().cloned());
    let model = || positional(paths.clone());
    // No valid huge degree: a fixed degree of a few hundred is a legitimate long run.
    let degree = |p| {
        opt(
            p,
            "--degree",
            &["1", "2", "auto"],
            &["0", "-1", "100000", "x", "18446744073709551616"],
        )
    };
    let tolerance = || opt(0.2, "--tolerance", &["1e-3", "0.5"], &["0", "-1", "nan"]);
    prop_oneof![
        // Any options with any method.
        command(
            "run",
            vec![
                model(),
                opt(
                    0.8,
                    "--method",
                    &["galerkin", "collocation", "mc"],
                    &["bogus"]
                ),
                degree(0.5),
                opt(0.2, "--points", &["2", "3"], &["0", "2001"]),
                opt(0.2, "--smolyak", &["1", "2"], &["-1"]),
                opt(0.2, "--samples", &["200"], &["1"]),
                opt(0.1, "--seed", &["1"], &["-1"]),
                tolerance(),
                opt(0.1, "--qmc", &[], &[]),
                opt(0.1, "--force", &[], &[]),
            ],
        ),
        command(
            "run",
            vec![
                model(),
                opt(0.5, "--method", &["galerkin"], &[]),
                degree(0.8),
                tolerance()
            ]
        ),
        command(
            "run",
            vec![
                model(),
                one_of(&[&["--method", "collocation"]]),
                degree(0.9),
                opt(
                    0.3,
                    "--points",
                    &["2", "3"],
                    &["0", "-1", "2001", "10000000", "x"]
                ),
                opt(
                    0.3,
                    "--smolyak",
                    &["0", "1", "2", "1999"],
                    &["-1", "9223372036854775807", "x"],
                ),
                opt(0.2, "--force", &[], &[]),
                tolerance(),
            ],
        ),
        command(
            "run",
            vec![
                model(),
                one_of(&[&["--method", "mc"]]),
                // No valid huge sample count: 10^12 samples is a legitimate long run.
                opt(
                    0.9,
                    "--samples",
                    &["200", "2"],
                    &["1", "-5", "x", "18446744073709551616"],
                ),
                opt(0.3, "--seed", &["1", "0"], &["-1", "x"]),
                opt(0.3, "--qmc", &[], &[]),
                tolerance(),
            ],
        ),
    ]
    .boxed()
}

fn launch(files: &Files) -> BoxedStrategy<Vec<String>> {
    command(
        "launch",
        vec![
            // Always a small Monte Carlo or none: the default of 10^6 samples takes seconds.
            one_of(&[
                &["--no-mc"],
                &["--no-mc"],
                &["--mc", "2000"],
                &["--mc", "1"],
                &["--mc", "-5"],
                &["--mc", "x"],
                &["--mc", "2000", "--no-mc"],
            ]),
            opt(0.8, "--degree", &["1", "2"], &["0", "-1", "100000", "x"]),
            // Grids beyond 10⁸ steps are refused at once (a tiny --dt, a huge --t-end).
            opt(
                0.3,
                "--dt",
                &["1e-3", "2e-3", "1e-2"],
                &["7e-4", "0", "-1", "nan", "1e-9", "1e-300"],
            ),
            opt(0.2, "--t-end", &["2.4", "1"], &["0", "-1", "nan", "1e9"]),
            opt(0.2, "--seed", &["1"], &["-1", "x"]),
            opt(0.2, "--integrator", &["euler", "heun", "rk4"], &["bogus"]),
            opt(
                0.2,
                "--params",
                &files.params[..1]
                    .iter()
                    .map(String::as_str)
                    .collect::<Vec<_>>(),
                &files.params[1..]
                    .iter()
                    .map(String::as_str)
                    .collect::<Vec<_>>(),
            ),
        ],
    )
}

fn convergence(files: &Files) -> BoxedStrategy<Vec<String>> {
    let mut models = vec![
        files.models[0].clone(),
        files.models[0].clone(),
        files.models[2].clone(),
    ];
    models.extend(files.bad_models.iter().cloned());
    command(
        "convergence",
        vec![
            one_of(&[
                &["--mc-samples", "100,200"],
                &["--mc-samples", "100,200"],
                &["--mc-samples", "100"],
                &["--mc-samples", "200,100"],
                &["--mc-samples", "1"],
                &["--mc-samples", "-5"],
                &["--mc-samples", "100,x"],
                &["--mc-samples", ""],
            ]),
            one_of(&[
                &["--max-degree", "1"],
                &["--max-degree", "2"],
                &["--max-degree", "2"],
                &["--max-degree", "0"],
                &["--max-degree", "-1"],
                &["--max-degree", "x"],
            ]),
            opt(
                0.3,
                "--reference-degree",
                &["3", "4"],
                &["2", "11", "-2", "x"],
            ),
            opt(0.2, "--seed", &["1", "7"], &["-1"]),
            prop::option::weighted(0.8, prop::sample::select(models))
                .prop_map(|m| m.map_or_else(Vec::new, |m| vec!["--model".to_string(), m]))
                .boxed(),
        ],
    )
}

fn bench() -> BoxedStrategy<Vec<String>> {
    command(
        "bench",
        vec![
            // Always one repetition, or a refused value: the defaults take seconds.
            one_of(&[
                &["--repeat", "1"],
                &["--repeat", "0"],
                &["--repeat", "-1"],
                &["--repeat", "1000"],
                &["--repeat", "x"],
            ]),
            one_of(&[
                &["--mc", "0"],
                &["--mc", "2000"],
                &["--mc", "1"],
                &["--mc", "-5"],
                &["--mc", "100000000000"],
            ]),
        ],
    )
}

/// Every subcommand, the quick ones more often.
fn any_command(files: &Files) -> BoxedStrategy<Vec<String>> {
    prop_oneof![
        3 => quad(),
        3 => basis(),
        3 => tensor(),
        1 => model(),
        5 => run(files),
        2 => launch(files),
        2 => convergence(files),
        1 => bench(),
    ]
    .boxed()
}

/// What one run left.
struct Outcome {
    code: Option<i32>,
    stderr: String,
    timed_out: bool,
    seconds: f64,
}

fn execute(args: &[String], out: &Path) -> Outcome {
    let mut args = args.to_vec();
    if matches!(args[0].as_str(), "run" | "launch" | "convergence") {
        args.push("--out".to_string());
        args.push(out.to_str().unwrap().to_string());
    }
    let started = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_gpcsim"))
        .args(&args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("GPCSIM_PROGRESS_INTERVAL")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run gpcsim");
    let mut err = child.stderr.take().expect("stderr");
    let reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = err.read_to_end(&mut s);
        s
    });
    let mut timed_out = false;
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status;
        }
        if started.elapsed() > LIMIT {
            let _ = child.kill();
            timed_out = true;
            break child.wait().expect("wait");
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    Outcome {
        code: status.code(),
        stderr: String::from_utf8_lossy(&reader.join().expect("stderr reader")).into_owned(),
        timed_out,
        seconds: started.elapsed().as_secs_f64(),
    }
}

fn check(args: &[String], o: &Outcome) -> Result<(), TestCaseError> {
    let shown = format!("gpcsim {}", shell_words(args));
    if o.timed_out {
        return Err(TestCaseError::fail(format!("{shown}: ran past {LIMIT:?}")));
    }
    if o.stderr.contains("panicked at") || o.stderr.contains("RUST_BACKTRACE") {
        return Err(TestCaseError::fail(format!(
            "{shown}: panicked: {}",
            o.stderr
        )));
    }
    match o.code {
        Some(0) => Ok(()),
        Some(101) | None => Err(TestCaseError::fail(format!(
            "{shown}: exit {:?}: {}",
            o.code, o.stderr
        ))),
        Some(_) => {
            let lines: Vec<&str> = o.stderr.lines().collect();
            if lines.len() == 1 && lines[0].starts_with("error: ") {
                Ok(())
            } else {
                Err(TestCaseError::fail(format!(
                    "{shown}: exit {:?} without exactly one `error:` line: {:?}",
                    o.code, o.stderr
                )))
            }
        }
    }
}

/// Arguments quoted for a shell, to reproduce a failure by hand.
fn shell_words(args: &[String]) -> String {
    args.iter()
        .map(|a| {
            if !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.,/=+".contains(c))
            {
                a.clone()
            } else {
                format!("'{}'", a.replace('\'', "'\\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn generated_command_lines_never_panic_hang_or_fail_untidily() {
    let files = Files::new();
    let cases = std::env::var("GPCSIM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(160);
    let config = Config {
        cases,
        max_shrink_iters: 32,
        failure_persistence: None,
        ..Config::default()
    };
    let rng = match std::env::var("GPCSIM_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
    {
        Some(seed) => {
            let mut bytes = [0u8; 32];
            bytes[..8].copy_from_slice(&seed.to_le_bytes());
            TestRng::from_seed(RngAlgorithm::ChaCha, &bytes)
        }
        None => TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    };
    let mut runner = TestRunner::new_with_rng(config, rng);
    let out = files.dir.join("out");
    let started = Instant::now();
    let slowest = std::cell::RefCell::new((0.0f64, String::new()));
    let refusals = std::cell::Cell::new(0usize);
    let result = runner.run(&any_command(&files), |args| {
        let outcome = execute(&args, &out);
        if outcome.seconds > slowest.borrow().0 {
            *slowest.borrow_mut() = (outcome.seconds, shell_words(&args));
        }
        if outcome.code != Some(0) {
            refusals.set(refusals.get() + 1);
        }
        if std::env::var_os("GPCSIM_FUZZ_VERBOSE").is_some() {
            eprintln!(
                "{:?} {:.2} s: gpcsim {}: {}",
                outcome.code,
                outcome.seconds,
                shell_words(&args),
                outcome.stderr.lines().last().unwrap_or("")
            );
        }
        check(&args, &outcome)
    });
    let slowest = slowest.into_inner();
    eprintln!(
        "fuzz: {cases} cases in {:.1} s ({} refusals), slowest {:.2} s: gpcsim {}",
        started.elapsed().as_secs_f64(),
        refusals.get(),
        slowest.0,
        slowest.1
    );
    if let Err(e) = result {
        panic!("{e}");
    }
}
