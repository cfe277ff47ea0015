//! The joint physical air-spring fit on nine tests of 100,000 points each (the
//! identification issue's target: under one second), on data the model made with
//! seeded noise.
#![allow(clippy::unwrap_used)] // a benchmark: a panic is its failure, with the location
// criterion_group! makes a public function without docs.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use identify::airspring_fit::{FitOptions, RigTest, fit_physical};
use identify::model::airspring::AirSpring;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn campaign() -> Vec<RigTest> {
    let truth = AirSpring { polytropic_n: 1.1, ..AirSpring::sri1r230a() };
    let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
    let (nl, np) = (Normal::new(0.0, 20.0).unwrap(), Normal::new(0.0, 300.0).unwrap());
    let rate = 1024.0;
    let mut tests = Vec::new();
    for (j, h0) in [0.30, 0.32, 0.34].into_iter().enumerate() {
        for p0 in [0.3e6, 0.5e6, 0.8e6] {
            let speed = if j == 1 { 0.05 } else { 0.01 };
            let period = 4.0 * 0.05 / speed;
            let h: Vec<f64> = (0..100_000)
                .map(|i| {
                    let u = (i as f64 / rate / period).fract();
                    h0 + 0.05
                        * if u < 0.25 {
                            -4.0 * u
                        } else if u < 0.75 {
                            -2.0 + 4.0 * u
                        } else {
                            4.0 - 4.0 * u
                        }
                })
                .collect();
            let (load, pressure) = truth.simulate(truth.charge(p0, h[0]), &h, rate);
            tests.push(RigTest {
                name: format!("{p0}_{h0}"),
                rate_hz: rate,
                height_m: h,
                load_n: load.iter().map(|v| v + nl.sample(&mut rng)).collect(),
                pressure_pa: pressure.iter().map(|v| v + np.sample(&mut rng)).collect(),
            });
        }
    }
    tests
}

fn bench(c: &mut Criterion) {
    let tests = campaign();
    let mut g = c.benchmark_group("airspring");
    g.sample_size(10);
    g.bench_function("joint_fit_9x100k", |b| b.iter(|| fit_physical(&tests, FitOptions::default()).unwrap()));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
