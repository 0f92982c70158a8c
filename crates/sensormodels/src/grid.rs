//! The occupancy grid: one type for every model of the core.
//!
//! Cells are indexed `(i, j)`, column `i` along x and row `j` along y, stored row-major from the
//! bottom row (`index = j * width + i`), as in nav_msgs/OccupancyGrid. `origin` is the world
//! position of the lower-left corner of cell (0, 0), as in ROS map_server; rotated origins are
//! refused by the readers, so the grid's axes are the world's.

use crate::error::{check_len, Error, Result};

/// The state of a cell after map_server's thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum CellState {
    /// Occupancy probability below `free_thresh`.
    Free = 0,
    /// Occupancy probability above `occupied_thresh`.
    Occupied = 1,
    /// In between, or never observed.
    Unknown = 2,
}

impl CellState {
    /// The state for its `u8` code (0 free, 1 occupied, 2 unknown).
    pub fn from_code(code: u8) -> Option<CellState> {
        match code {
            0 => Some(CellState::Free),
            1 => Some(CellState::Occupied),
            2 => Some(CellState::Unknown),
            _ => None,
        }
    }
}

/// Size, resolution and placement of a grid, without its cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    /// Number of columns (cells along x).
    pub width: usize,
    /// Number of rows (cells along y).
    pub height: usize,
    /// Cell side in metres.
    pub resolution: f64,
    /// World x of the lower-left corner of cell (0, 0), metres.
    pub origin_x: f64,
    /// World y of the lower-left corner of cell (0, 0), metres.
    pub origin_y: f64,
}

impl GridSpec {
    /// A validated spec: positive finite resolution, finite origin, at least one cell.
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        origin_x: f64,
        origin_y: f64,
    ) -> Result<Self> {
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(Error::invalid(
                "resolution",
                format!("{resolution} m per cell; expected a positive finite number"),
            ));
        }
        if !(origin_x.is_finite() && origin_y.is_finite()) {
            return Err(Error::invalid(
                "origin",
                format!("({origin_x}, {origin_y}); expected finite numbers"),
            ));
        }
        if width == 0 || height == 0 {
            return Err(Error::invalid(
                "shape",
                format!("{width} x {height} cells; expected at least 1 x 1"),
            ));
        }
        Ok(GridSpec {
            width,
            height,
            resolution,
            origin_x,
            origin_y,
        })
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// Whether the grid has no cells (never true for a validated spec).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// World position in grid units: cell (i, j) spans [i, i + 1) x [j, j + 1).
    pub fn world_to_grid(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.origin_x) / self.resolution,
            (y - self.origin_y) / self.resolution,
        )
    }

    /// The cell containing a world position, or None off the map.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let (gx, gy) = self.world_to_grid(x, y);
        self.cell_at(gx, gy)
    }

    /// The cell containing grid position (gx, gy), or None off the map.
    pub fn cell_at(&self, gx: f64, gy: f64) -> Option<(usize, usize)> {
        let (i, j) = (gx.floor(), gy.floor());
        let inside = i >= 0.0 && j >= 0.0 && i < self.width as f64 && j < self.height as f64;
        inside.then_some((i as usize, j as usize))
    }

    /// Whether cell (i, j), possibly off the map, lies on it.
    pub fn contains(&self, i: i64, j: i64) -> bool {
        i >= 0 && j >= 0 && (i as usize) < self.width && (j as usize) < self.height
    }

    /// Row-major index of cell (i, j).
    pub fn index(&self, i: usize, j: usize) -> usize {
        j * self.width + i
    }
}

/// An occupancy grid of cell states.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    spec: GridSpec,
    cells: Vec<CellState>,
}

impl Grid {
    /// A grid from its spec and `width * height` state codes (0 free, 1 occupied, 2 unknown).
    pub fn from_codes(spec: GridSpec, codes: &[u8]) -> Result<Self> {
        check_len("states", codes, spec.len())?;
        let cells = codes
            .iter()
            .enumerate()
            .map(|(k, &c)| {
                CellState::from_code(c).ok_or_else(|| {
                    Error::invalid(
                        "states",
                        format!("code {c} at flat index {k}; expected 0, 1 or 2"),
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Grid { spec, cells })
    }

    /// Size, resolution and origin.
    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }

    /// All cells, row-major from the bottom row.
    pub fn cells(&self) -> &[CellState] {
        &self.cells
    }

    /// The state of cell (i, j); the caller keeps (i, j) on the map.
    pub fn state(&self, i: usize, j: usize) -> CellState {
        self.cells[self.spec.index(i, j)]
    }

    /// How many cells are free, occupied and unknown.
    pub fn counts(&self) -> [usize; 3] {
        let mut counts = [0; 3];
        for c in &self.cells {
            counts[*c as usize] += 1;
        }
        counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_of_respects_origin_and_bounds() {
        let spec = GridSpec::new(4, 3, 0.5, -1.0, 2.0).unwrap();
        assert_eq!(spec.cell_of(-1.0, 2.0), Some((0, 0)));
        assert_eq!(spec.cell_of(0.99, 3.49), Some((3, 2)));
        assert_eq!(spec.cell_of(1.0, 2.0), None);
        assert_eq!(spec.cell_of(-1.01, 2.0), None);
        assert_eq!(spec.cell_of(0.0, 3.5), None);
    }

    #[test]
    fn rejects_bad_specs_and_codes() {
        assert!(
            matches!(GridSpec::new(2, 2, -0.1, 0.0, 0.0), Err(Error::InvalidArgument { ref name, .. }) if name == "resolution")
        );
        assert!(GridSpec::new(0, 2, 0.1, 0.0, 0.0).is_err());
        let spec = GridSpec::new(2, 1, 0.1, 0.0, 0.0).unwrap();
        assert!(matches!(
            Grid::from_codes(spec, &[0, 3]),
            Err(Error::InvalidArgument { .. })
        ));
        assert!(matches!(
            Grid::from_codes(spec, &[0]),
            Err(Error::Shape {
                expected: 2,
                got: 1,
                ..
            })
        ));
        assert_eq!(Grid::from_codes(spec, &[0, 1]).unwrap().counts(), [1, 1, 0]);
    }
}
