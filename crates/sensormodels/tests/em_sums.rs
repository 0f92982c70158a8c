//! The beam EM over readings in pieces (a pooled fit's logs, the fleet's chunks on Dask)
//! against the EM over the same readings in one slice: the same fit, to the bit, when the
//! pieces are cut at whole blocks.

use sensormodels::models::beam::em::{fit, fit_with, Pooled, Readings, Sums, Totals, BLOCK};
use sensormodels::models::beam::{BeamParams, MaxRange};

fn params(max_range: f64) -> BeamParams {
    BeamParams {
        z_hit: 0.6,
        z_short: 0.1,
        z_max: 0.1,
        z_rand: 0.2,
        sigma_hit: 0.5,
        sigma_hit_slope: 0.0,
        lambda_short: 1.0,
        max_range,
        max_mode: MaxRange::Uniform(0.05),
    }
}

/// Readings of a mixture drawn by a fixed linear congruential stream: hits near z*, short
/// readings before it, max readings, random ones (no crate of random numbers needed).
fn readings(n: usize, max_range: f64) -> (Vec<f64>, Vec<f64>) {
    let mut state: u64 = 12345;
    let mut uniform = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut z, mut z_exp) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let e = 0.5 + 8.0 * uniform();
        let cause = uniform();
        let v = if cause < 0.7 {
            // A sum of four uniforms: near-Gaussian with sd 0.1 * sqrt(4 / 12).
            e + 0.1 * (uniform() + uniform() + uniform() + uniform() - 2.0)
        } else if cause < 0.8 {
            -(1.0 - uniform() * (1.0 - (-0.8 * e).exp())).ln() / 0.8
        } else if cause < 0.9 {
            max_range
        } else {
            max_range * uniform()
        };
        z.push(v.clamp(0.0, max_range));
        z_exp.push(e);
    }
    (z, z_exp)
}

#[test]
fn a_fit_over_pieces_is_the_fit_over_the_whole() {
    let r = 10.0;
    let (z, z_exp) = readings(30_000, r);
    for accelerate in [false, true] {
        let whole = fit(&z, &z_exp, params(r), 200, 1e-10, accelerate).unwrap();
        let bounds = [0, 2 * BLOCK, 5 * BLOCK, 30_000];
        let pieces = bounds
            .windows(2)
            .map(|w| Readings::new(&z[w[0]..w[1]], &z_exp[w[0]..w[1]], r).unwrap())
            .collect();
        let split = fit_with(&mut Pooled::new(pieces), params(r), 200, 1e-10, accelerate).unwrap();
        assert!(whole.converged && split.converged);
        assert_eq!(whole.iterations, split.iterations);
        // Cut at whole blocks, the sums are the same to the bit: so is every step of the fit.
        assert_eq!(whole.params, split.params);
        assert_eq!(whole.trace, split.trace);
        let a = whole.params;
        // And a real fit: the mixture's weights come back near those drawn.
        assert!((a.z_hit - 0.7).abs() < 0.03, "{a:?}");
        assert!((a.z_max - 0.1).abs() < 0.01, "{a:?}");
    }
}

#[test]
fn stats_add_and_round_trip_as_numbers() {
    let (z, z_exp) = readings(1_000, 10.0);
    let mut whole = Readings::new(&z, &z_exp, 10.0).unwrap();
    let total = whole.expectation(&params(10.0)).unwrap();
    let mut a = Readings::new(&z[..400], &z_exp[..400], 10.0).unwrap();
    let mut b = Readings::new(&z[400..], &z_exp[400..], 10.0).unwrap();
    let sum = a
        .expectation(&params(10.0))
        .unwrap()
        .add(b.expectation(&params(10.0)).unwrap());
    for (x, y) in total.to_array().iter().zip(sum.to_array()).step_by(2) {
        assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "{x} vs {y}");
    }
    assert_eq!(Totals::from_array(total.to_array()), total);
    // Responsibilities sum to one per reading.
    let r = total.responsibilities();
    assert!((r.iter().sum::<f64>() - 1_000.0).abs() < 1e-9, "{r:?}");
    assert!(total.log_likelihood().is_finite());
    // Readings keep their laser's max range (a pooled fit shares the other parameters).
    assert_eq!(whole.expectation(&params(20.0)).unwrap(), total);
    let mut other = Readings::new(&z, &z_exp, 30.0).unwrap();
    assert_ne!(other.expectation(&params(10.0)).unwrap(), total);
}
