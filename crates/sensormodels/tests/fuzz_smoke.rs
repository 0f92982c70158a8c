//! The cargo-fuzz targets' checks (`fuzz/checks/`) for a short time on stable, in CI: random
//! byte strings, half of them built to reach the casts and the EM (a grid's bytes, then
//! numbers). The long runs (1e6 executions each) are `cargo +nightly fuzz run` (docs/fuzz.md).

mod raycast {
    include!("../../../fuzz/checks/raycast.rs");
}
mod beam_em {
    include!("../../../fuzz/checks/beam_em.rs");
}

use proptest::prelude::*;

/// Bytes that decode to ordinary numbers as often as to odd ones: f64s from a mix of
/// ordinary values and any bit pattern.
fn numbers(max: usize) -> impl Strategy<Value = Vec<u8>> {
    let value = prop_oneof![
        3 => (-60.0f64..60.0).prop_map(f64::to_le_bytes),
        1 => any::<u64>().prop_map(u64::to_le_bytes),
        1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, -f64::INFINITY, 0.0, 1e308])
            .prop_map(f64::to_le_bytes),
    ];
    prop::collection::vec(value, 0..max).prop_map(|v| v.concat())
}

/// The inputs the long runs found (docs/fuzz.md), each a regression test.
#[test]
fn raycast_findings() {
    // A 1 x 1 map and a ray from about -1.6e148 m: Bresenham's end-cell sum overflowed i64.
    let bresenham_overflow: [u8; 45] = [
        0x00, 0x00, 0x00, 0x2d, 0x00, 0x00, 0x00, 0x2d, 0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0xde,
        0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0x5e, 0xde, 0xde, 0xde, 0xde, 0xde,
        0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0xde, 0x5e, 0x5e, 0x5e, 0x5e,
    ];
    raycast::check(&bresenham_overflow);
    // A 1 x 5 map and a heading near 1e300 rad: the lut's bin came out past the table.
    let lut_heading: [u8; 54] = [
        0x00, 0x04, 0x04, 0x36, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x04, 0x00, 0x40, 0xc2,
        0xc4, 0xe3, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04,
        0x04, 0x04, 0x00, 0x40, 0xc2, 0xc4, 0xe3, 0xed, 0xc7, 0x00, 0x40, 0x04, 0xed, 0xc6, 0xc7,
        0x00, 0x40, 0x89, 0xc7, 0x04, 0xc7, 0xc7, 0x89, 0x04,
    ];
    raycast::check(&lut_heading);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn raycast_on_arbitrary_bytes(data in prop::collection::vec(any::<u8>(), 0..2000)) {
        raycast::check(&data);
    }

    #[test]
    fn raycast_on_a_grid_then_numbers(
        head in prop::collection::vec(any::<u8>(), 4..600),
        tail in numbers(200),
    ) {
        raycast::check(&[head, tail].concat());
    }

    #[test]
    fn beam_em_on_numbers(data in numbers(400)) {
        beam_em::check(&data);
    }
}
