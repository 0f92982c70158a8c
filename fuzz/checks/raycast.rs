// Every caster on an arbitrary small grid, policy and range, on arbitrary rays (NaN, inf and
// huge numbers among them): no panic; every range NaN (for a non-finite ray) or in
// [0, max_range]; marching equal to exact.
// Shared by the cargo-fuzz target and the stable smoke test
// (`crates/sensormodels/tests/fuzz_smoke.rs`), which `include!` it.

use sensormodels::grid::{Grid, GridSpec};
use sensormodels::raycast::{
    bresenham::Bresenham, cddt::Cddt, exact::Exact, lut::Lut, marching::Marching, Obstacles,
    OffMap, RayCast, Unknown,
};

/// The next f64 of the input, any bit pattern.
fn number(bytes: &mut &[u8]) -> f64 {
    let mut b = [0u8; 8];
    let n = bytes.len().min(8);
    b[..n].copy_from_slice(&bytes[..n]);
    *bytes = &bytes[n..];
    f64::from_le_bytes(b)
}

/// Panics on a finding.
pub fn check(data: &[u8]) {
    if data.len() < 4 {
        return;
    }
    let (w, h) = (1 + data[0] as usize % 24, 1 + data[1] as usize % 24);
    let unknown = if data[2] & 1 == 0 {
        Unknown::Occupied
    } else {
        Unknown::Free
    };
    let off_map = if data[2] & 2 == 0 {
        OffMap::MaxRange
    } else {
        OffMap::Hit
    };
    let bins = 1 + data[3] as usize % 40;
    let mut rest = &data[4..];
    let codes: Vec<u8> = (0..w * h)
        .map(|k| rest.get(k).map_or(0, |c| c % 3))
        .collect();
    rest = &rest[rest.len().min(w * h)..];
    let resolution = 0.01 + number(&mut rest).abs().min(1.0);
    let max_range = number(&mut rest).abs().clamp(1e-3, 50.0);
    let Ok(spec) = GridSpec::new(w, h, resolution, -0.3, 0.7) else {
        return;
    };
    let Ok(grid) = Grid::from_codes(spec, &codes) else {
        return;
    };
    let Ok(obs) = Obstacles::new(&grid, max_range, unknown, off_map) else {
        return;
    };
    let exact = Exact::new(obs.clone());
    let casters: Vec<Box<dyn RayCast>> = vec![
        Box::new(Marching::new(obs.clone())),
        Box::new(Bresenham::new(obs.clone())),
        Box::new(Cddt::new(obs.clone(), bins, false, 1 << 26).unwrap()),
        Box::new(Cddt::new(obs.clone(), bins, true, 1 << 26).unwrap()),
        Box::new(Lut::new(obs.clone(), bins, 1 << 26).unwrap()),
    ];
    let mut rays = Vec::new();
    while rest.len() >= 8 && rays.len() < 3 * 64 {
        rays.push(number(&mut rest));
    }
    rays.truncate(rays.len() / 3 * 3);
    let mut want = vec![0.0; rays.len() / 3];
    exact.cast_many(&rays, &mut want);
    for (c, caster) in casters.iter().enumerate() {
        let mut got = vec![0.0; rays.len() / 3];
        caster.cast_many(&rays, &mut got);
        for (k, (g, r)) in got.iter().zip(rays.chunks_exact(3)).enumerate() {
            let finite = r.iter().all(|v| v.is_finite());
            assert!(
                if finite {
                    (0.0..=max_range).contains(g)
                } else {
                    g.is_nan()
                },
                "caster {c} (marching, bresenham, cddt, pcddt, lut): range {g} of ray {r:?}"
            );
            if caster.as_any().is::<Marching>() && finite {
                assert!(
                    (g - want[k]).abs() <= 1e-9 * max_range.max(1.0),
                    "{g} vs {}",
                    want[k]
                );
            }
        }
    }
}
