//! A precomputed cone: for every unblocked cell and every one of `theta_bins` axis headings,
//! the exact [`Cone`] range from the cell's centre, quantised to u16 as the ray lookup table
//! ([`crate::raycast::lut`]). A query reads the entry of the cell holding the transducer and of
//! its nearest heading: the origin moves by up to 0.71 cell and the axis by up to
//! pi / theta_bins, which the benchmark measures against the exact cone.

use rayon::prelude::*;

use super::cone::Cone;
use crate::error::{Error, Result};
use crate::interrupt::Interrupt;
use crate::raycast::lut::{estimate_bytes, quantum_for};
use crate::raycast::{check_bins, RayCast};

/// The cone table.
#[derive(Debug, Clone)]
pub struct ConeTable {
    cone: Cone,
    theta_bins: usize,
    quantum: f64,
    /// Per cell: its row in the table (0 for blocked cells, whose row is all zeros).
    index: Vec<u32>,
    table: Vec<u16>,
    bins_per_radian: f64,
}

impl ConeTable {
    /// Builds the table in parallel, refusing above `memory_limit` bytes.
    pub fn new(cone: Cone, theta_bins: usize, memory_limit: u64) -> Result<Self> {
        check_bins(theta_bins)?;
        let obs = cone.obstacles();
        let need = estimate_bytes(obs, theta_bins);
        if need > memory_limit {
            return Err(Error::invalid(
                "memory_limit",
                format!(
                    "the cone table would need {:.1} MB, above the limit of {:.1} MB",
                    need as f64 / 1e6,
                    memory_limit as f64 / 1e6
                ),
            ));
        }
        let mut index = vec![0u32; obs.blocked().len()];
        let mut cells = Vec::new();
        for (k, (slot, blocked)) in index.iter_mut().zip(obs.blocked()).enumerate() {
            if !blocked {
                cells.push(k);
                *slot = cells.len() as u32;
            }
        }
        let spec = *obs.spec();
        let quantum = quantum_for(obs.max_range());
        let mut table = vec![0u16; (cells.len() + 1) * theta_bins];
        let step = std::f64::consts::TAU / theta_bins as f64;
        let stop = Interrupt::current();
        table[theta_bins..]
            .par_chunks_mut(theta_bins)
            .zip(cells.par_iter())
            .try_for_each(|(row, &k)| {
                stop.check()?;
                let (i, j) = (k % spec.width, k / spec.width);
                let x = spec.origin_x + (i as f64 + 0.5) * spec.resolution;
                let y = spec.origin_y + (j as f64 + 0.5) * spec.resolution;
                for (b, v) in row.iter_mut().enumerate() {
                    let r = cone.cast(x, y, b as f64 * step);
                    *v = (r / quantum).round().min(f64::from(u16::MAX)) as u16;
                }
                Ok(())
            })?;
        Ok(ConeTable {
            cone,
            theta_bins,
            quantum,
            index,
            table,
            bins_per_radian: theta_bins as f64 / std::f64::consts::TAU,
        })
    }

    /// The exact cone the table was built from.
    pub fn cone(&self) -> &Cone {
        &self.cone
    }

    /// Number of heading bins.
    pub fn theta_bins(&self) -> usize {
        self.theta_bins
    }
}

impl RayCast for ConeTable {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn bytes(&self) -> usize {
        self.table.len() * 2 + self.index.len() * 4 + self.cone.bytes()
    }

    /// The entry of the cell holding (x, y) and the heading bin nearest `theta`; off the map,
    /// the cone's own answer.
    fn cast(&self, x: f64, y: f64, theta: f64) -> f64 {
        let spec = self.cone.obstacles().spec();
        let (gx, gy) = spec.world_to_grid(x, y);
        let Some((i, j)) = spec.cell_at(gx, gy) else {
            return self.cone.cast(x, y, theta);
        };
        if !theta.is_finite() {
            return f64::NAN;
        }
        let row = self.index[spec.index(i, j)] as usize;
        let bin = ((theta * self.bins_per_radian).round() as i64).rem_euclid(self.theta_bins as i64)
            as usize;
        f64::from(self.table[row * self.theta_bins + bin]) * self.quantum
    }
}
