//! Scan matching on the likelihood field: a correlative search with branch and bound
//! ([`correlative`]), then Gauss-Newton refinement on the interpolated field
//! ([`gauss_newton`]). One file per method; [`match_scan`] runs the two in turn.

pub mod correlative;
pub mod gauss_newton;
pub mod local_grid;

use crate::error::{Error, Result};
use crate::geometry::Pose2;
use crate::grid::GridSpec;
use crate::models::likelihood_field::{FieldParams, LikelihoodField, ScanPoints};
use correlative::{Discretised, Pyramid, Window};

/// How a scan is matched: the window, exhaustive search or branch and bound, and the
/// Gauss-Newton steps after it (0: none).
#[derive(Debug, Clone, Copy)]
pub struct Search {
    /// The correlative window around the guess.
    pub window: Window,
    /// Score every candidate instead of branch and bound (the same answer, for checking).
    pub exhaustive: bool,
    /// Gauss-Newton steps at most; 0 reports the correlative pose.
    pub iterations: usize,
}

/// What [`match_scan`] finds.
#[derive(Debug, Clone, Copy)]
pub struct Match {
    /// The window's best robot pose, its score (sum of log p, nearest cell) and covariance
    /// from the score distribution around it.
    pub coarse: Pose2,
    /// Score of `coarse`.
    pub score: f64,
    /// Covariance of `coarse`.
    pub coarse_covariance: [[f64; 3]; 3],
    /// The refined robot pose, with its covariance and steps.
    pub refined: gauss_newton::Refined,
    /// Candidate poses scored, at any level of the search.
    pub candidates: usize,
}

/// Matches the end points `points` on `field` around robot pose `guess` (the sensor mounted at
/// `mount`): the correlative search on `pyramid`, then the refinement.
pub fn match_scan(
    field: &LikelihoodField,
    pyramid: &Pyramid,
    points: &ScanPoints,
    guess: Pose2,
    mount: Pose2,
    search: &Search,
) -> Result<Match> {
    if points.is_empty() {
        return Err(Error::invalid(
            "scan",
            "no end points to match (all readings max-range or invalid)",
        ));
    }
    let sensor = guess.compose(&mount);
    let scan = Discretised::new(field, points, sensor, &search.window)?;
    let (best, candidates) = if search.exhaustive {
        let cells = 2 * (search.window.linear / field.spec().resolution).round() as usize + 1;
        (
            scan.exhaustive(pyramid)?,
            scan.angle_count() * cells * cells,
        )
    } else {
        scan.branch_and_bound(pyramid)?
    };
    let coarse_covariance = scan.covariance(pyramid, field, &best, 3);
    let coarse = scan.pose(field, sensor, &best).compose(&mount.inverse());
    let refined = if search.iterations > 0 {
        gauss_newton::refine(field, points, coarse, mount, search.iterations)
    } else {
        gauss_newton::Refined {
            pose: coarse,
            covariance: coarse_covariance,
            iterations: 0,
        }
    };
    Ok(Match {
        coarse,
        score: best.score,
        coarse_covariance,
        refined,
        candidates,
    })
}

/// Scan-to-scan matching in one call: the readings `angles`, `ranges` matched as
/// [`match_scan`] does on the field of a grid of `spec` whose `blocked` cells (a reference
/// scan's end points) are occupied and everything else free
/// ([`LikelihoodField::of_blocked`]), with a `depth`-level stack. The field and the stack are
/// built for this one scan: a local grid's would be more than the match itself.
#[allow(clippy::too_many_arguments)]
pub fn match_on_blocked(
    spec: GridSpec,
    blocked: &[bool],
    params: FieldParams,
    depth: usize,
    angles: &[f64],
    ranges: &[f64],
    guess: Pose2,
    mount: Pose2,
    search: &Search,
) -> Result<Match> {
    let field = LikelihoodField::of_blocked(spec, blocked, params)?;
    let pyramid = Pyramid::new(&field, depth);
    let points = field.scan_points(angles, ranges)?;
    match_scan(&field, &pyramid, &points, guess, mount, search)
}
