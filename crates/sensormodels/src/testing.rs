//! Helpers of the unit tests: a seeded uniform generator and cluttered grids.

use crate::grid::{Grid, GridSpec};

/// Uniform numbers in [0, 1) from a 64-bit linear congruential generator (Knuth's MMIX
/// constants): reproducible without a dependency in each test.
pub struct Uniform(u64);

impl Uniform {
    pub fn new(seed: u64) -> Self {
        Uniform(seed)
    }

    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A grid of `spec`'s size whose cells are occupied with probability `share`, else free.
pub fn cluttered(spec: GridSpec, share: f64, random: &mut Uniform) -> Grid {
    let codes: Vec<u8> = (0..spec.len())
        .map(|_| u8::from(random.next() < share))
        .collect();
    Grid::from_codes(spec, &codes).unwrap()
}
