// The beam model's EM on arbitrary readings and expected ranges (NaN, inf, negative, huge):
// an error or a fit, never a panic; a fit's parameters valid (both sigma laws).
// Shared by the cargo-fuzz target and the stable smoke test
// (`crates/sensormodels/tests/fuzz_smoke.rs`), which `include!` it.

use sensormodels::models::beam::em::fit;
use sensormodels::models::beam::{BeamParams, MaxRange};

/// Panics on a finding.
pub fn check(data: &[u8]) {
    let values: Vec<f64> = data
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let half = values.len() / 2;
    let (z, z_exp) = (&values[..half], &values[half..2 * half]);
    let start = BeamParams {
        z_hit: 0.7,
        z_short: 0.1,
        z_max: 0.1,
        z_rand: 0.1,
        sigma_hit: 0.2,
        sigma_hit_slope: 0.0,
        lambda_short: 0.5,
        max_range: 10.0,
        max_mode: MaxRange::Uniform(0.05),
    };
    for (accelerate, slope) in [(false, 0.0), (true, 0.0), (true, 0.01)] {
        let start = BeamParams {
            sigma_hit_slope: slope,
            ..start
        };
        if let Ok(result) = fit(z, z_exp, start, 50, 1e-6, accelerate) {
            assert!(result.params.validate().is_ok(), "{:?}", result.params);
        }
    }
}
