//! One Levenberg-Marquardt iteration of the default `pem` cost with each sensitivity scheme, on
//! a 45 s jump and a 10 min recording at 100 Hz (issue #4), beside one smoother pass at the same
//! θ. An accepted iteration is a trial cost evaluation (one smoother pass) followed by the
//! gradient and information at the accepted point; the bench alternates between two θ so that
//! nothing is reused across iterations. Compare the figures of one run as ratios.

use criterion::{Criterion, criterion_group, criterion_main};
use telemark_estimator::estimate::{
    self, CostFunction, CostMode, HillGeometry, Phases, Recording, Sensitivities, Settings,
};
use telemark_estimator::sim::{self, JumpConfig, Side};
use telemark_models::SkiEuler;

fn iteration(c: &mut Criterion) {
    for (label, ground_static) in [("45 s jump", 15.0), ("10 min recording", 565.0)] {
        let mut config = JumpConfig::paper_like(Side::Left, 3);
        config.timeline.ground_static = ground_static;
        let jump = sim::simulate(&config).expect("valid simulation");
        let recording = Recording::from_simulated(&jump);
        let phases = Phases::from_simulated(&jump);
        let hill = HillGeometry::from(&config.hill);
        let constants = estimate::simulated_constants(&jump);
        let setup = estimate::prepare(
            &SkiEuler,
            &recording,
            &phases,
            &hill,
            &constants,
            &Settings::default(),
        )
        .expect("prepare");
        let theta_a = setup.theta0.clone();
        let mut theta_b = theta_a.clone();
        theta_b[6] += 0.5;
        let mut group = c.benchmark_group(format!("LM iteration, {label}"));
        group.sample_size(10);
        let mut smoother_only =
            CostFunction::new(&SkiEuler, &setup, CostMode::Pem, Sensitivities::Analytic);
        let mut flip = false;
        group.bench_function("smoother pass", |b| {
            b.iter(|| {
                flip = !flip;
                let theta = if flip { &theta_a } else { &theta_b };
                smoother_only.evaluate(theta, false).cost
            })
        });
        for (name, sens) in [
            ("analytic", Sensitivities::Analytic),
            ("fd-forward", Sensitivities::FdForward { rel_step: 1e-6 }),
            ("fd-central", Sensitivities::FdCentral { rel_step: 1e-5 }),
        ] {
            let mut cost = CostFunction::new(&SkiEuler, &setup, CostMode::Pem, sens);
            let mut flip = false;
            group.bench_function(name, |b| {
                b.iter(|| {
                    flip = !flip;
                    let theta = if flip { &theta_a } else { &theta_b };
                    let trial = cost.evaluate(theta, false);
                    let accepted = cost.evaluate(theta, true);
                    assert!(trial.cost.is_finite() && accepted.gradient.is_some());
                    accepted.cost
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, iteration);
criterion_main!(benches);
