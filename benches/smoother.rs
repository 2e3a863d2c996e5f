//! One extended RTS smoother pass (EKF forward + RTS backward) of the ski model over simulated
//! jumps, per sample: magnetometer everywhere and pseudo attitude on the in-run; beside it the
//! cost model of that pass (floating-point operations per sample, printed when the bench starts)
//! and this machine's scalar rate (`scalar multiply-add`: independent scalar multiply-adds,
//! the arithmetic the model counts), so that the pass can be set against its arithmetic
//! (issue #16): model time = operations / rate.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use telemark_estimator::sim::{self, JumpConfig, Side};
use telemark_estimator::smoother::{Measurements, Noise, Problem, Smoother};
use telemark_models::{Model, SkiEuler};

fn pass(c: &mut Criterion) {
    let mut group = c.benchmark_group("smoother pass");
    for (label, ground_static) in [("45 s jump", 15.0), ("10 min recording", 565.0)] {
        let mut config = JumpConfig::paper_like(Side::Left, 3);
        config.jitter = false;
        config.timeline.ground_static = ground_static;
        let jump = sim::simulate(&config).expect("valid simulation");
        let model = SkiEuler;
        let n = jump.time.len();
        let u: Vec<f64> = jump.gyro.iter().flatten().copied().collect();
        let mut z = Measurements::new(n, model.ny());
        for k in 0..n {
            for i in 0..3 {
                z.set(k, 3 + i, jump.mag[k][i]);
            }
            if jump.time[k] < jump.phases.takeoff {
                z.set(k, 0, 0.0);
                z.set(k, 2, 0.0);
            }
            if jump.time[k] < jump.phases.transition_start {
                z.set(k, 1, -config.hill.gamma);
            }
        }
        let noise = Noise {
            p0_diag: vec![1e-9; 3],
            class: Vec::new(),
            input_std: vec![0.05; 3],
            output_std: vec![0.02, 0.02, 0.02, 1.0, 1.0, 1.0],
            input_extra_var: Vec::new(),
        };
        let field = sim::m_in(config.hill.azimuth) * nalgebra::Vector3::from(config.field_ned);
        let p = [0.0; 9];
        let problem = Problem {
            t: &jump.time,
            u: &u,
            z: &z,
            x0: &jump.attitude[0],
            p: &p,
            c: field.as_slice(),
            noise: &noise,
            noise_directions: None,
        };
        let observed: usize = (0..n).map(|k| z.mask(k).count_ones() as usize).sum();
        let m = observed as f64 / n as f64;
        let flops = pass_flops(&model, m);
        eprintln!(
            "{label}: cost model {flops:.0} floating-point operations per sample \
             ({m:.1} observed outputs on average), {:.2} M per pass; the tangent pass of the \
             default estimate's second stage (20 directions, pem) {:.0} per sample",
            flops * n as f64 / 1e6,
            tangent_flops(&model, m, 20.0)
        );
        let mut smoother = Smoother::new();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(label, |b| {
            b.iter(|| {
                smoother.run(&model, &problem).expect("smoother runs");
            })
        });
    }
    group.finish();
}

/// The operations of the model's generated function `name` (a call of `sin` or `cos` as 20).
fn function_ops<M: Model>(model: &M, name: &str) -> f64 {
    model
        .functions()
        .iter()
        .find(|f| f.name == name)
        .map_or(0.0, |f| {
            let o = f.ops;
            f64::from(o.adds + o.muls + o.divs + 20 * o.calls)
        })
}

/// Floating-point operations (additions and multiplications, a division or a square root as
/// one) per sample of one smoother pass as `Smoother::run` computes it, for `m` observed
/// outputs on average; the model's own functions by their generated operation counts (a call of
/// `sin` or `cos` as 20).
fn pass_flops<M: Model>(model: &M, m: f64) -> f64 {
    let ops = |name: &str| function_ops(model, name);
    let (nx, nu) = (model.nx() as f64, model.nu() as f64);
    let nz = nx + nu;
    // RK4 with its Jacobian [Φ Γ]: per stage the model (f and its Jacobians), the stage point
    // and its derivative, dk = A ds + [0 B], and the weighted sums; then x and the Jacobian from
    // the sums.
    let stage = ops("dynamics")
        + 2.0 * nx * (1.0 + nz)
        + 2.0 * nx * nx * nz
        + nx * nu
        + 2.0 * nx * (1.0 + nz);
    let rk4 = 4.0 * stage + 2.0 * nx * (1.0 + nz);
    // P⁻ = Φ P Φᵀ + Γ Q Γᵀ, symmetrised, and its Cholesky factor for the backward pass.
    let covariance = 4.0 * nx * nx * nx + 3.0 * nx * nx * nu + nx * nx + nx * nx * nx / 3.0;
    // Update: g and ∂g/∂x, P Hᵀ, S = H P Hᵀ + R, its Cholesky factor, the gain by two
    // triangular solves, x⁺, the Joseph form (K H, A P, A P Aᵀ, K R Kᵀ), ν and νᵀ S⁻¹ ν.
    let update = ops("g")
        + ops("dgdx")
        + 2.0 * nx * nx * m
        + 2.0 * nx * m * m
        + m
        + m * m * m / 3.0
        + 2.0 * m * m * nx
        + 2.0 * nx * m
        + 2.0 * nx * nx * m
        + 4.0 * nx * nx * nx
        + 3.0 * nx * nx * m
        + m * m
        + 2.0 * m;
    // RTS: the smoother gain (Φ P⁺ and a solve by P⁻'s factor), x^s, P^s, and g at x^s.
    let rts =
        2.0 * nx * nx * nx + 2.0 * nx * nx * nx + 4.0 * nx * nx + 4.0 * nx * nx * nx + ops("g");
    rk4 + covariance + update + rts
}

/// Floating-point operations per sample of the forward tangent pass (`nt` directions, the
/// `pem` cost's innovations and their covariances) as `Tangent::run` computes them, without the
/// cost's own accumulation.
fn tangent_flops<M: Model>(model: &M, m: f64, nt: f64) -> f64 {
    let ops = |name: &str| function_ops(model, name);
    let (nx, nu, np) = (model.nx() as f64, model.nu() as f64, model.np() as f64);
    let nc = nx;
    // Update: Dν, DH, V = H DP, W = H P DH, DS, Dx⁺ (V w, P DHᵀw, K DS w, K Dν), K DH, B and
    // the congruence A DP Aᵀ with its symmetric part.
    let update = ops("dgdx")
        + ops("dgdp")
        + ops("d2gdxdx")
        + ops("d2gdxdp")
        + 2.0 * m * nx * nt
        + 2.0 * m * nx * nx * nt
        + 2.0 * nx * m * nx * nt
        + 2.0 * m * m * nx * nt
        + 2.0 * m * nx * m * nt
        + 2.0 * m * m * nt
        + 4.0 * m * nx * nt
        + 2.0 * m * m * nt
        + 2.0 * nx * nx * nt
        + 4.0 * nx * m * nt
        + 2.0 * nx * m * nx * nt
        + 2.0 * nx * nx * nx * nt
        + 4.0 * nx * nx * nx * nt
        + 3.0 * nx * nx * nt;
    // RK4 stages: the model with its first and second derivatives, δk and its weighted sum for
    // Dx⁻, δA, δB, their projections and the previous stage's term, the weighted sum.
    let stage = ops("dynamics_second")
        + 2.0 * nx * nx * nt
        + 2.0 * nx * nt
        + 2.0 * nx * nx * nx * nt
        + 2.0 * nx * nu * nx * nt
        + 2.0 * nx * (nc * nx + nc * nu) * nt
        + 2.0 * nx * nx * nc * nt * 0.75
        + 2.0 * nx * nc * nt
        + nx * (nx + nu) * np;
    // Prediction: Dx⁻ from the stages' sum, the congruence Φ DP⁺ Φᵀ, B + Bᵀ.
    let predict = 2.0 * nx * nt + 4.0 * nx * nx * nx * nt + 3.0 * nx * nx * nt;
    update + 4.0 * stage + predict
}

/// Independent scalar multiply-adds, eight chains of `x ← x a + b` (`black_box` keeps them
/// scalar and in registers): this machine's scalar floating-point rate, 16 operations an
/// iteration.
fn scalar_rate(c: &mut Criterion) {
    const ITERATIONS: u64 = 1 << 16;
    let mut group = c.benchmark_group("scalar multiply-add");
    group.throughput(Throughput::Elements(16 * ITERATIONS));
    group.bench_function("8 chains", |b| {
        b.iter(|| {
            let (a, d) = (black_box(0.999_999), black_box(1e-6));
            let mut x = [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0];
            for _ in 0..ITERATIONS {
                for v in &mut x {
                    *v = black_box(*v * a + d);
                }
            }
            x
        })
    });
    group.finish();
}

criterion_group!(benches, pass, scalar_rate);
criterion_main!(benches);
