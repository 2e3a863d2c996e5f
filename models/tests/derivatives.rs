//! Every generated derivative of every model against central finite differences of the
//! generated `f` and `g`, at thousands of random points.

use proptest::prelude::*;
use telemark_models::{DynamicsOutputs, MODELS, Model, Point, SecondOutputs, StepOutputs};

/// A random evaluation point: states well inside the model's domain (Euler pitch away from
/// ±90°), inputs and parameters of realistic size.
#[derive(Debug, Clone)]
struct At {
    x: Vec<f64>,
    u: Vec<f64>,
    p: Vec<f64>,
    c: Vec<f64>,
    v: Vec<f64>,
}

fn at(model: &'static dyn Model) -> impl Strategy<Value = At> {
    let nx = model.nx();
    let n = |len: usize, lo: f64, hi: f64| prop::collection::vec(lo..hi, len);
    let p_ranges: Vec<(f64, f64)> = model
        .parameters()
        .iter()
        .map(|p| (p.lower.max(-1e3) * 0.8, p.upper.min(1e3) * 0.8))
        .collect();
    let p = p_ranges
        .into_iter()
        .map(|(lo, hi)| (lo..hi).boxed())
        .collect::<Vec<_>>();
    (
        n(nx, -1.2, 1.2),
        n(model.nu(), -3.0, 3.0),
        p,
        n(model.nc(), -50.0, 50.0),
        n(nx, -1.0, 1.0),
    )
        .prop_map(move |(x, u, p, c, v)| {
            let quaternion = model.states().first().is_some_and(|s| s.name == "q0");
            let x = if quaternion {
                let mut q = unit_quaternion(&x);
                q.extend_from_slice(&x[4..]);
                q
            } else {
                x
            };
            At { x, u, p, c, v }
        })
}

/// A unit quaternion from Euler angles drawn in (-1.2, 1.2)·(π, 1, π): the quaternion model's
/// Euler outputs are well conditioned only away from ±90° pitch, as the Euler model is.
fn unit_quaternion(r: &[f64]) -> Vec<f64> {
    let (roll, pitch, yaw) = (r[0] * 2.6, r[1], r[2] * 2.6);
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    vec![
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

fn point(a: &At) -> Point<'_> {
    Point {
        x: &a.x,
        u: &a.u,
        p: &a.p,
        c: &a.c,
    }
}

/// Central difference of `eval` along coordinate `k` of the group `which` (0 x, 1 u, 2 p).
fn central(
    a: &At,
    which: usize,
    k: usize,
    len: usize,
    eval: &dyn Fn(&Point, &mut [f64]),
) -> Vec<f64> {
    let shifted = |sign: f64| {
        let mut b = a.clone();
        let group = match which {
            0 => &mut b.x,
            1 => &mut b.u,
            _ => &mut b.p,
        };
        let h = 1e-6 * group[k].abs().max(1.0);
        group[k] += sign * h;
        let mut out = vec![0.0; len];
        eval(&point(&b), &mut out);
        (out, h)
    };
    let ((plus, h), (minus, _)) = (shifted(1.0), shifted(-1.0));
    plus.iter()
        .zip(&minus)
        .map(|(p, m)| (p - m) / (2.0 * h))
        .collect()
}

/// Checks `analytic[(i * n_wrt + k)]` (row-major) against central differences of `eval`.
fn check_jacobian(
    name: &str,
    a: &At,
    analytic: &[f64],
    rows: usize,
    which: usize,
    n_wrt: usize,
    eval: &dyn Fn(&Point, &mut [f64]),
) -> Result<(), TestCaseError> {
    for k in 0..n_wrt {
        let fd = central(a, which, k, rows, eval);
        for i in 0..rows {
            let exact = analytic[i * n_wrt + k];
            let scale = exact.abs().max(1.0);
            prop_assert!(
                (exact - fd[i]).abs() <= 1e-6 * scale,
                "{name}[{i},{k}] = {exact}, finite difference {}",
                fd[i]
            );
        }
    }
    Ok(())
}

fn check_model(model: &'static dyn Model, a: &At) -> Result<(), TestCaseError> {
    let (nx, nu, np, ny) = (model.nx(), model.nu(), model.np(), model.ny());
    let at = point(a);
    let f = |at: &Point, out: &mut [f64]| model.f(at, out);
    let g = |at: &Point, out: &mut [f64]| model.g(at, out);
    let buf = |len: usize| vec![f64::NAN; len];
    let (mut dfdx, mut dfdu, mut dfdp) = (buf(nx * nx), buf(nx * nu), buf(nx * np));
    let (mut dgdx, mut dgdp) = (buf(ny * nx), buf(ny * np));
    model.dfdx(&at, &mut dfdx);
    model.dfdu(&at, &mut dfdu);
    model.dfdp(&at, &mut dfdp);
    model.dgdx(&at, &mut dgdx);
    model.dgdp(&at, &mut dgdp);
    check_jacobian("dfdx", a, &dfdx, nx, 0, nx, &f)?;
    check_jacobian("dfdu", a, &dfdu, nx, 1, nu, &f)?;
    check_jacobian("dfdp", a, &dfdp, nx, 2, np, &f)?;
    check_jacobian("dgdx", a, &dgdx, ny, 0, nx, &g)?;
    check_jacobian("dgdp", a, &dgdp, ny, 2, np, &g)?;

    // Second order: finite differences of the generated first-order Jacobians.
    let dfdx_fn = |at: &Point, out: &mut [f64]| model.dfdx(at, out);
    let dgdx_fn = |at: &Point, out: &mut [f64]| model.dgdx(at, out);
    let (mut fxx, mut fxp) = (buf(nx * nx * nx), buf(nx * nx * np));
    let (mut gxx, mut gxp) = (buf(ny * nx * nx), buf(ny * nx * np));
    model.d2fdxdx(&at, &mut fxx);
    model.d2fdxdp(&at, &mut fxp);
    model.d2gdxdx(&at, &mut gxx);
    model.d2gdxdp(&at, &mut gxp);
    check_jacobian("d2fdxdx", a, &fxx, nx * nx, 0, nx, &dfdx_fn)?;
    check_jacobian("d2fdxdp", a, &fxp, nx * nx, 2, np, &dfdx_fn)?;
    check_jacobian("d2gdxdx", a, &gxx, ny * nx, 0, nx, &dgdx_fn)?;
    let dfdu_fn = |at: &Point, out: &mut [f64]| model.dfdu(at, out);
    let (mut fux, mut fup) = (buf(nx * nu * nx), buf(nx * nu * np));
    model.d2fdudx(&at, &mut fux);
    model.d2fdudp(&at, &mut fup);
    check_jacobian("d2fdudx", a, &fux, nx * nu, 0, nx, &dfdu_fn)?;
    check_jacobian("d2fdudp", a, &fup, nx * nu, 2, np, &dfdu_fn)?;
    check_jacobian("d2gdxdp", a, &gxp, ny * nx, 2, np, &dgdx_fn)?;

    // The directional second derivative is the contraction of the full tensor.
    let mut along = buf(nx * nx);
    model.dfdx_dx_along(&at, &a.v, &mut along);
    for ij in 0..nx * nx {
        let contracted: f64 = (0..nx).map(|k| fxx[ij * nx + k] * a.v[k]).sum();
        prop_assert!((along[ij] - contracted).abs() <= 1e-12 * contracted.abs().max(1.0));
    }

    // `step` computes exactly what the separate functions compute.
    let (mut sf, mut sg) = (buf(nx), buf(ny));
    let (mut sfx, mut sfu, mut sfp) = (buf(nx * nx), buf(nx * nu), buf(nx * np));
    let (mut sgx, mut sgp) = (buf(ny * nx), buf(ny * np));
    model.step(
        &at,
        StepOutputs {
            f: &mut sf,
            g: &mut sg,
            dfdx: &mut sfx,
            dfdu: &mut sfu,
            dfdp: &mut sfp,
            dgdx: &mut sgx,
            dgdp: &mut sgp,
        },
    );
    let (mut f0, mut g0) = (buf(nx), buf(ny));
    model.f(&at, &mut f0);
    model.g(&at, &mut g0);
    for (combined, separate) in [
        (&sf, &f0),
        (&sg, &g0),
        (&sfx, &dfdx),
        (&sfu, &dfdu),
        (&sfp, &dfdp),
        (&sgx, &dgdx),
        (&sgp, &dgdp),
    ] {
        for (c, s) in combined.iter().zip(separate.iter()) {
            prop_assert!((c - s).abs() <= 1e-12 * s.abs().max(1.0), "step {c} vs {s}");
        }
    }

    // So do `dynamics` and `dynamics_second`.
    let (mut df, mut dfx, mut dfu, mut dfp) = (buf(nx), buf(nx * nx), buf(nx * nu), buf(nx * np));
    model.dynamics(
        &at,
        DynamicsOutputs {
            f: &mut df,
            dfdx: &mut dfx,
            dfdu: &mut dfu,
            dfdp: &mut dfp,
        },
    );
    let (mut ef, mut efx, mut efu, mut efp) = (buf(nx), buf(nx * nx), buf(nx * nu), buf(nx * np));
    let (mut exx, mut exp) = (buf(nx * nx * nx), buf(nx * nx * np));
    let (mut eux, mut eup) = (buf(nx * nu * nx), buf(nx * nu * np));
    model.dynamics_second(
        &at,
        DynamicsOutputs {
            f: &mut ef,
            dfdx: &mut efx,
            dfdu: &mut efu,
            dfdp: &mut efp,
        },
        SecondOutputs {
            d2fdxdx: &mut exx,
            d2fdxdp: &mut exp,
            d2fdudx: &mut eux,
            d2fdudp: &mut eup,
        },
    );
    let (mut sxx, mut sxp) = (buf(nx * nx * nx), buf(nx * nx * np));
    let (mut sux, mut sup) = (buf(nx * nu * nx), buf(nx * nu * np));
    model.d2fdxdx(&at, &mut sxx);
    model.d2fdxdp(&at, &mut sxp);
    model.d2fdudx(&at, &mut sux);
    model.d2fdudp(&at, &mut sup);
    for (combined, separate) in [
        (&df, &f0),
        (&dfx, &dfdx),
        (&dfu, &dfdu),
        (&dfp, &dfdp),
        (&ef, &f0),
        (&efx, &dfdx),
        (&efu, &dfdu),
        (&efp, &dfdp),
        (&exx, &sxx),
        (&exp, &sxp),
        (&eux, &sux),
        (&eup, &sup),
    ] {
        for (c, s) in combined.iter().zip(separate.iter()) {
            prop_assert!(
                (c - s).abs() <= 1e-12 * s.abs().max(1.0),
                "dynamics {c} vs {s}"
            );
        }
    }
    Ok(())
}

fn model(name: &str) -> &'static dyn Model {
    telemark_models::by_name(name).expect("the model is compiled in")
}

#[test]
fn every_model_has_a_definition() {
    let names: Vec<&str> = MODELS.iter().map(|m| m.name()).collect();
    let defs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("defs");
    let mut files: Vec<String> = std::fs::read_dir(defs)
        .expect("defs/ is readable")
        .filter_map(|e| {
            let name = e.expect("defs/ entry").file_name().into_string().ok()?;
            name.strip_suffix(".model").map(str::to_owned)
        })
        .collect();
    files.sort();
    assert_eq!(names, files);
    for expected in ["ski_euler", "ski_euler_acc", "imu_9d"] {
        assert!(names.contains(&expected), "{expected} is compiled in");
    }
    assert!(telemark_models::by_name("ski_euler").is_some());
    assert!(telemark_models::by_name("nope").is_none());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, rng_seed: proptest::test_runner::RngSeed::Fixed(20261212), ..ProptestConfig::default() })]

    #[test]
    fn ski_euler_derivatives_match_finite_differences(a in at(model("ski_euler"))) {
        check_model(model("ski_euler"), &a)?;
    }

    #[test]
    fn quaternion_attitude_derivatives_match_finite_differences(a in at(model("quaternion_attitude"))) {
        check_model(model("quaternion_attitude"), &a)?;
    }

    #[test]
    fn ski_euler_acc_derivatives_match_finite_differences(a in at(model("ski_euler_acc"))) {
        check_model(model("ski_euler_acc"), &a)?;
    }

    #[test]
    fn ski_euler_gyro_scale_derivatives_match_finite_differences(a in at(model("ski_euler_gyro_scale"))) {
        check_model(model("ski_euler_gyro_scale"), &a)?;
    }

    #[test]
    fn imu_9d_derivatives_match_finite_differences(a in at(model("imu_9d"))) {
        check_model(model("imu_9d"), &a)?;
    }

    #[test]
    fn imu_9d_nav_derivatives_match_finite_differences(a in at(model("imu_9d_nav"))) {
        check_model(model("imu_9d_nav"), &a)?;
    }
}
