//! A whole maximum-likelihood estimate of one 45 s jump at 100 Hz (12 parameters, `pem` cost),
//! from the initial guess to the Cramér-Rao bounds and the achievable σ, with the default exact
//! sensitivities and with forward differences.

use criterion::{Criterion, criterion_group, criterion_main};
use telemark_estimator::estimate::{
    self, HillGeometry, Phases, Recording, Sensitivities, Settings,
};
use telemark_estimator::sim::{self, JumpConfig, Side};
use telemark_models::SkiEuler;

fn whole_estimate(c: &mut Criterion) {
    let mut config = JumpConfig::paper_like(Side::Left, 3);
    config.timeline.ground_static = 15.0;
    let jump = sim::simulate(&config).expect("valid simulation");
    let recording = Recording::from_simulated(&jump);
    let phases = Phases::from_simulated(&jump);
    let hill = HillGeometry {
        gamma: config.hill.gamma,
        alpha: config.hill.alpha,
    };
    let constants = estimate::simulated_constants(&jump);
    let mut group = c.benchmark_group("estimate");
    group.sample_size(10);
    for (name, sensitivities) in [
        ("45 s jump, pem, analytic", Sensitivities::Analytic),
        (
            "45 s jump, pem, fd-forward",
            Sensitivities::FdForward { rel_step: 1e-6 },
        ),
    ] {
        let settings = Settings {
            sensitivities,
            ..Settings::default()
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                estimate::estimate(&SkiEuler, &recording, &phases, &hill, &constants, &settings)
                    .expect("estimate runs")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, whole_estimate);
criterion_main!(benches);
