//! The SQP on standard problems with known optima: Hock & Schittkowski (1981), "Test Examples
//! for Nonlinear Programming Codes", problems 6, 35, 39, 71, plus an inconsistent
//! linearisation that needs the elastic mode.

use gaitlab_fit::optim::*;

struct Hs71;
impl Problem for Hs71 {
    fn dim(&self) -> usize {
        4
    }
    fn eval(&self, x: &[f64]) -> Result<Evaluation, NotEvaluable> {
        Ok(Evaluation {
            f: x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2],
            eq: vec![x.iter().map(|v| v * v).sum::<f64>() - 40.0],
            ineq: vec![x.iter().product::<f64>() - 25.0],
        })
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![1.0; 4], vec![5.0; 4])
    }
}

struct Hs6;
impl Problem for Hs6 {
    fn dim(&self) -> usize {
        2
    }
    fn eval(&self, x: &[f64]) -> Result<Evaluation, NotEvaluable> {
        Ok(Evaluation {
            f: (1.0 - x[0]).powi(2),
            eq: vec![10.0 * (x[1] - x[0] * x[0])],
            ineq: vec![],
        })
    }
}

struct Hs35;
impl Problem for Hs35 {
    fn dim(&self) -> usize {
        3
    }
    fn eval(&self, x: &[f64]) -> Result<Evaluation, NotEvaluable> {
        let (a, b, c) = (x[0], x[1], x[2]);
        Ok(Evaluation {
            f: 9.0 - 8.0 * a - 6.0 * b - 4.0 * c
                + 2.0 * a * a
                + 2.0 * b * b
                + c * c
                + 2.0 * a * b
                + 2.0 * a * c,
            eq: vec![],
            ineq: vec![3.0 - a - b - 2.0 * c],
        })
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![0.0; 3], vec![f64::INFINITY; 3])
    }
}

struct Hs39;
impl Problem for Hs39 {
    fn dim(&self) -> usize {
        4
    }
    fn eval(&self, x: &[f64]) -> Result<Evaluation, NotEvaluable> {
        Ok(Evaluation {
            f: -x[0],
            eq: vec![
                x[1] - x[0].powi(3) - x[2] * x[2],
                x[0] * x[0] - x[1] - x[3] * x[3],
            ],
            ineq: vec![],
        })
    }
}

/// x² = 1 from x = 0: the linearisation 0·d = 1 is inconsistent at the start.
struct Inconsistent;
impl Problem for Inconsistent {
    fn dim(&self) -> usize {
        2
    }
    fn eval(&self, x: &[f64]) -> Result<Evaluation, NotEvaluable> {
        Ok(Evaluation {
            f: x[1] * x[1] + 0.1 * x[0],
            eq: vec![x[0] * x[0] - 1.0],
            ineq: vec![],
        })
    }
}

fn run<P: Problem>(p: &P, x0: &[f64]) -> SqpResult {
    let r = solve(
        p,
        &Start {
            x: x0.to_vec(),
            ..Start::default()
        },
        &SqpSettings::default(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(r.status, SqpStatus::Converged, "{:#?}", r.log.last());
    r
}

#[test]
fn hs71() {
    // Optimum (HS 1981): x* = (1, 4.7429994, 3.8211503, 1.3794082), f* = 17.0140173.
    let r = run(&Hs71, &[1.0, 5.0, 5.0, 1.0]);
    let want = [1.0, 4.742_999_4, 3.821_150_3, 1.379_408_2];
    for (a, b) in r.x.iter().zip(want) {
        assert!((a - b).abs() < 1e-6, "{:?}", r.x);
    }
    assert!((r.value.f - 17.014_017_3).abs() < 1e-6, "{}", r.value.f);
    assert!(r.lambda_ineq[0] >= 0.0);
    assert!(r.log.len() < 30, "{} iterations", r.log.len());
}

#[test]
fn hs6_from_the_standard_start() {
    let r = run(&Hs6, &[-1.2, 1.0]);
    assert!(
        (r.x[0] - 1.0).abs() < 1e-6 && (r.x[1] - 1.0).abs() < 1e-6,
        "{:?}",
        r.x
    );
    assert!(r.value.f < 1e-12);
}

#[test]
fn hs35_quadratic_with_bounds() {
    // x* = (4/3, 7/9, 4/9), f* = 1/9 (the QP is exact: few iterations).
    let r = run(&Hs35, &[0.5, 0.5, 0.5]);
    for (a, b) in r.x.iter().zip([4.0 / 3.0, 7.0 / 9.0, 4.0 / 9.0]) {
        assert!((a - b).abs() < 1e-7, "{:?}", r.x);
    }
    assert!((r.value.f - 1.0 / 9.0).abs() < 1e-10);
}

#[test]
fn hs39_two_equalities() {
    let r = run(&Hs39, &[2.0, 2.0, 2.0, 2.0]);
    for (a, b) in r.x.iter().zip([1.0, 1.0, 0.0, 0.0]) {
        assert!((a - b).abs() < 1e-5, "{:?}", r.x);
    }
    assert!((r.value.f + 1.0).abs() < 1e-8);
}

#[test]
fn elastic_mode_recovers_from_an_inconsistent_linearisation() {
    let r = run(&Inconsistent, &[0.0, 0.3]);
    // Either root is feasible; the −0.1·x linear term... f = x₂² + 0.1 x₁ prefers x₁ = −1.
    assert!(
        (r.x[0] + 1.0).abs() < 1e-7 || (r.x[0] - 1.0).abs() < 1e-7,
        "{:?}",
        r.x
    );
    assert!(r.log[0].elastic, "the first QP must be elastic");
}

#[test]
fn results_are_deterministic_and_warm_starts_are_cheaper() {
    let a = run(&Hs71, &[1.0, 5.0, 5.0, 1.0]);
    let b = run(&Hs71, &[1.0, 5.0, 5.0, 1.0]);
    assert_eq!(a.x, b.x);
    assert_eq!(a.log, b.log);
    let warm = solve(
        &Hs71,
        &Start {
            x: a.x.clone(),
            hessian: Some(a.hessian.clone()),
            rho: Some(a.rho),
        },
        &SqpSettings::default(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(warm.status, SqpStatus::Converged);
    assert!(warm.log.len() <= 2, "{}", warm.log.len());
}

/// The slow-progress stop ends a solve at the first accepted step whose f fell less than
/// min_decrease × |f| over the window, once feasible: on HS71 with a loose 1e-3 it stops
/// before the KKT test would, at a point whose f the rule itself bounds — within 1e-3 × f of
/// where the window began, so (the solve converging monotonically to f* = 17.0140173 from
/// there) within a few 1e-3 of f*; with it off the solve is the plain one.
#[test]
fn the_slow_progress_stop_ends_a_creeping_solve_near_its_optimum() {
    let full = run(&Hs71, &[1.0, 5.0, 5.0, 1.0]);
    let sp = SlowProgress {
        window: 2,
        min_decrease: 1e-3,
        max_violation: 1e-6,
    };
    let r = solve(
        &Hs71,
        &Start {
            x: vec![1.0, 5.0, 5.0, 1.0],
            ..Start::default()
        },
        &SqpSettings {
            slow_progress: Some(sp),
            ..SqpSettings::default()
        },
        &|_| {},
    )
    .unwrap();
    assert_eq!(r.status, SqpStatus::SlowProgress, "{:#?}", r.log);
    assert!(
        r.log.len() < full.log.len(),
        "{} vs {}",
        r.log.len(),
        full.log.len()
    );
    assert!(violation_inf(&r.value) <= sp.max_violation);
    assert!(
        (r.value.f - 17.014_017_3).abs() < 5e-3 * 17.0,
        "{}",
        r.value.f
    );
    // the rule's own condition holds at the stop: f before each accepted step (a record's f is
    // its iteration's start point), then the stop's
    let mut fs: Vec<f64> = r
        .log
        .iter()
        .filter(|l| l.alpha > 0.0)
        .map(|l| l.f)
        .collect();
    fs.push(r.value.f);
    let before = fs[fs.len() - 1 - sp.window];
    assert!(
        before - r.value.f < sp.min_decrease * r.value.f.abs(),
        "{fs:?} {}",
        r.value.f
    );
}

/// min (x − 1)², evaluable only at x ≤ 0 and within 1e-6 of x = 1: the first step (d = 1, the
/// step bound, to the QP's accuracy) lands on that island, and both differences from there
/// leave it, at h = 1e-2 and at the retried 1e-3 and 1e-4.
struct IsolatedOptimum;
impl Problem for IsolatedOptimum {
    fn dim(&self) -> usize {
        1
    }
    fn eval(&self, x: &[f64]) -> Result<Evaluation, NotEvaluable> {
        if x[0] <= 0.0 || (x[0] - 1.0).abs() <= 1e-6 {
            Ok(Evaluation {
                f: (x[0] - 1.0).powi(2),
                eq: vec![],
                ineq: vec![],
            })
        } else {
            Err(NotEvaluable("outside the domain".into()))
        }
    }
}

#[test]
fn a_gradient_that_cannot_be_formed_ends_the_solve_at_the_accepted_iterate() {
    let s = SqpSettings {
        max_step: 1.0,
        fd_step: 1e-2,
        ..SqpSettings::default()
    };
    let r = solve(
        &IsolatedOptimum,
        &Start {
            x: vec![0.0],
            ..Start::default()
        },
        &s,
        &|_| {},
    )
    .expect("the solve returns its last accepted iterate");
    assert_eq!(r.status, SqpStatus::GradientFailed);
    // the accepted point and its own value, not the start's
    assert!((r.x[0] - 1.0).abs() <= 1e-6, "{:?}", r.x);
    assert_eq!(r.value.f, (r.x[0] - 1.0).powi(2));
}

/// min (x − 3)², not evaluable in two narrow bands at ±h = ±1e-2 around the start x = 0: the
/// first gradient needs the retried step h/10.
struct BandsAroundTheStart;
impl Problem for BandsAroundTheStart {
    fn dim(&self) -> usize {
        1
    }
    fn eval(&self, x: &[f64]) -> Result<Evaluation, NotEvaluable> {
        if (x[0].abs() - 1e-2).abs() < 2e-3 {
            return Err(NotEvaluable("in a band".into()));
        }
        Ok(Evaluation {
            f: (x[0] - 3.0).powi(2),
            eq: vec![],
            ineq: vec![],
        })
    }
}

#[test]
fn a_finite_difference_retries_a_smaller_step_where_both_sides_fail() {
    let s = SqpSettings {
        fd_step: 1e-2,
        ..SqpSettings::default()
    };
    let r = solve(
        &BandsAroundTheStart,
        &Start {
            x: vec![0.0],
            ..Start::default()
        },
        &s,
        &|_| {},
    )
    .expect("the first gradient is formed at h = 1e-3");
    assert_eq!(r.status, SqpStatus::Converged);
    assert!((r.x[0] - 3.0).abs() < 1e-6, "{:?}", r.x);
}
