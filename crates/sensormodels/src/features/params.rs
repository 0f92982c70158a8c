//! The feature extraction's parameters.

use crate::error::{Error, Result};

/// The extraction's parameters (lengths in m, angles in rad), with their defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureParams {
    /// Readings outside [min_range, max_range) are not points (max_range: no return).
    pub min_range: f64,
    pub max_range: f64,
    /// Neighbouring points farther apart than break_distance + break_ratio * range start a new
    /// cluster (the spacing of the beams grows with the range).
    pub break_distance: f64,
    pub break_ratio: f64,
    /// A segment splits where a point lies farther than this from its chord; neighbours merge
    /// when one line fits both within it.
    pub split_distance: f64,
    /// A line needs this many points and this length.
    pub min_points: usize,
    pub min_length: f64,
    /// Corners: the angle between the two lines within [min, max], the lines' near ends within
    /// corner_gap of their intersection.
    pub corner_angle: (f64, f64),
    pub corner_gap: f64,
    /// Doors: the gap between two collinear segments (normals within door_alignment rad, offsets
    /// within door_offset m) of a width in door_width.
    pub door_width: (f64, f64),
    pub door_alignment: f64,
    pub door_offset: f64,
}

impl Default for FeatureParams {
    fn default() -> Self {
        FeatureParams {
            min_range: 0.0,
            max_range: f64::INFINITY,
            break_distance: 0.2,
            break_ratio: 0.05,
            split_distance: 0.05,
            min_points: 5,
            min_length: 0.3,
            corner_angle: (60f64.to_radians(), 120f64.to_radians()),
            corner_gap: 0.3,
            door_width: (0.7, 1.2),
            door_alignment: 5f64.to_radians(),
            door_offset: 0.1,
        }
    }
}

impl FeatureParams {
    /// Every parameter in its domain, or an error naming it.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("break_distance", self.break_distance),
            ("split_distance", self.split_distance),
            ("min_length", self.min_length),
            ("corner_gap", self.corner_gap),
            ("door_alignment", self.door_alignment),
            ("door_offset", self.door_offset),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("{v}; expected a positive number"),
                ));
            }
        }
        let ordered = [
            (
                "min_range, max_range",
                self.min_range,
                self.max_range,
                f64::INFINITY,
            ),
            (
                "corner_angle",
                self.corner_angle.0,
                self.corner_angle.1,
                std::f64::consts::PI,
            ),
            (
                "door_width",
                self.door_width.0,
                self.door_width.1,
                f64::INFINITY,
            ),
        ];
        for (name, lo, hi, most) in ordered {
            if !(lo >= 0.0 && lo < hi && hi <= most) {
                return Err(Error::invalid(
                    name,
                    format!("({lo}, {hi}); expected 0 <= low < high <= {most}"),
                ));
            }
        }
        if !(self.break_ratio.is_finite() && self.break_ratio >= 0.0) {
            return Err(Error::invalid("break_ratio", "expected a number >= 0"));
        }
        if self.min_points < 3 {
            return Err(Error::invalid(
                "min_points",
                format!("{}; expected at least 3", self.min_points),
            ));
        }
        Ok(())
    }
}
