//! Where a loader puts things (model-spec section 1): the box of a scenario (given or taken from
//! the data), the equirectangular projection of degrees to metres, the 50 m grid over the box and
//! the placement of a point in its cell. Shared by every loader of orders.

use crate::report::{LoadError, LoadErrorKind};
use serde::{Deserialize, Serialize};
use std::path::Path;
use urbanhuro_sim::{CellId, Grid};

/// Margin added on every side of the data's bounding box by [`BoxSpec::FromData`]'s default.
pub const DEFAULT_MARGIN_M: f64 = 200.0;

/// Default limit on the number of grid cells (e.g. 200 km x 200 km at 50 m).
pub const DEFAULT_MAX_CELLS: u64 = 16_000_000;

/// Radius of the sphere used by the equirectangular projection (IUGG mean Earth radius), metres.
pub const EARTH_RADIUS_M: f64 = 6_371_008.8;

/// Where the scenario's box comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum BoxSpec {
    /// The bounding box of the orders' points, enlarged by `margin_m` metres on every side.
    FromData {
        /// Margin in metres (finite, non-negative).
        margin_m: f64,
    },
    /// A box in the data's metre coordinates.
    Metres {
        /// West edge.
        min_x: f64,
        /// South edge.
        min_y: f64,
        /// East edge.
        max_x: f64,
        /// North edge.
        max_y: f64,
    },
    /// A box in degrees, by its south-west and north-east corners.
    Degrees {
        /// South edge (latitude).
        south: f64,
        /// West edge (longitude).
        west: f64,
        /// North edge (latitude).
        north: f64,
        /// East edge (longitude).
        east: f64,
    },
}

impl BoxSpec {
    /// [`BoxSpec::Metres`] from its west, south, east and north edges.
    pub fn metres(min_x: f64, min_y: f64, max_x: f64, max_y: f64) -> BoxSpec {
        BoxSpec::Metres {
            min_x,
            min_y,
            max_x,
            max_y,
        }
    }
}

impl Default for BoxSpec {
    fn default() -> Self {
        BoxSpec::FromData {
            margin_m: DEFAULT_MARGIN_M,
        }
    }
}

/// The coordinate system of a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CoordSystem {
    /// Planar metres (`x`, `y`).
    Metres,
    /// Latitude and longitude in degrees.
    Degrees,
}

/// A box in metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetreBox {
    /// West edge.
    pub min_x: f64,
    /// South edge.
    pub min_y: f64,
    /// East edge.
    pub max_x: f64,
    /// North edge.
    pub max_y: f64,
}

impl MetreBox {
    /// Width in metres.
    pub fn width(&self) -> f64 {
        self.max_x - self.min_x
    }

    /// Height in metres.
    pub fn height(&self) -> f64 {
        self.max_y - self.min_y
    }

    /// Whether a point lies in the closed box.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.min_x && x <= self.max_x && y >= self.min_y && y <= self.max_y
    }
}

/// Equirectangular projection about `(lat0, lng0)`:
/// `x = R (lng - lng0) cos(lat0)`, `y = R (lat - lat0)`, angles in radians, `R` =
/// [`EARTH_RADIUS_M`]. Accurate to well under 1 % over a city-sized box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Equirectangular {
    /// Latitude of the centre, degrees.
    pub lat0: f64,
    /// Longitude of the centre, degrees.
    pub lng0: f64,
}

impl Equirectangular {
    /// Metres east and north of the centre.
    pub fn project(&self, lat: f64, lng: f64) -> (f64, f64) {
        let k = std::f64::consts::PI / 180.0;
        (
            EARTH_RADIUS_M * (lng - self.lng0) * k * (self.lat0 * k).cos(),
            EARTH_RADIUS_M * (lat - self.lat0) * k,
        )
    }

    /// Latitude and longitude of a projected point (inverse of [`Equirectangular::project`]).
    pub fn unproject(&self, x: f64, y: f64) -> (f64, f64) {
        let k = std::f64::consts::PI / 180.0;
        (
            self.lat0 + y / (EARTH_RADIUS_M * k),
            self.lng0 + x / (EARTH_RADIUS_M * k * (self.lat0 * k).cos()),
        )
    }
}

/// Component-wise minimum and maximum of a set of points.
pub(crate) fn bounds(points: impl Iterator<Item = (f64, f64)>) -> Option<((f64, f64), (f64, f64))> {
    points.fold(None, |acc, (a, b)| match acc {
        None => Some(((a, b), (a, b))),
        Some((lo, hi)) => Some(((lo.0.min(a), lo.1.min(b)), (hi.0.max(a), hi.1.max(b)))),
    })
}

/// The grid of `cell_m` cells over a box, origin at its south-west corner; a
/// [`LoadErrorKind::TooLarge`] error (naming `file`) above `max_cells` cells.
pub(crate) fn make_grid(
    file: &Path,
    b: &MetreBox,
    cell_m: f64,
    max_cells: u64,
) -> Result<Grid, LoadError> {
    let (w, h) = (b.width(), b.height());
    let nx = (w / cell_m).ceil().max(1.0);
    let ny = (h / cell_m).ceil().max(1.0);
    let cells = nx * ny;
    let limit = (max_cells as f64).min(f64::from(u32::MAX));
    let side = f64::from(i32::MAX);
    if !(w.is_finite() && h.is_finite() && cells.is_finite() && cells <= limit)
        || nx > side
        || ny > side
    {
        return Err(LoadError::new(
            LoadErrorKind::TooLarge,
            file,
            format!(
                "the box is {w:.0} m x {h:.0} m, which needs {cells:.0} cells of {} m, more than \
                 the limit of {limit:.0}; give an explicit box (far-away outliers are then \
                 rejected as out of box), a larger cell or a larger max_cells",
                cell_m
            ),
        ));
    }
    let mut grid = Grid::covering(w, h, cell_m);
    grid.origin_x = b.min_x;
    grid.origin_y = b.min_y;
    Ok(grid)
}

/// Maps a raw point to its cell.
pub(crate) struct Placer<'a> {
    pub(crate) grid: &'a Grid,
    pub(crate) bbox: MetreBox,
    pub(crate) projection: Option<Equirectangular>,
}

impl Placer<'_> {
    /// The cell of a raw point (`(x, y)` or `(lat, lng)`), or `None` when outside the box.
    pub(crate) fn cell(&self, p: (f64, f64)) -> Option<CellId> {
        let (x, y) = match &self.projection {
            Some(proj) => proj.project(p.0, p.1),
            None => p,
        };
        if !self.bbox.contains(x, y) {
            return None;
        }
        let g = self.grid;
        g.cell_of_point(x, y).or_else(|| {
            // On the north or east edge (or a rounding hair past a cell boundary): clamp.
            let cx = ((x - g.origin_x) / g.cell_m).floor();
            let cy = ((y - g.origin_y) / g.cell_m).floor();
            let cx = cx.clamp(0.0, f64::from(g.width.saturating_sub(1)));
            let cy = cy.clamp(0.0, f64::from(g.height.saturating_sub(1)));
            g.cell(cx as i32, cy as i32)
        })
    }
}

/// The metre box of a box in degrees, projected about its centre, and that projection.
pub(crate) fn degree_box(
    south: f64,
    west: f64,
    north: f64,
    east: f64,
) -> (MetreBox, Equirectangular) {
    let p = Equirectangular {
        lat0: (south + north) / 2.0,
        lng0: (west + east) / 2.0,
    };
    let (min_x, min_y) = p.project(south, west);
    let (max_x, max_y) = p.project(north, east);
    (
        MetreBox {
            min_x,
            min_y,
            max_x,
            max_y,
        },
        p,
    )
}

/// The box around points in degrees whose bounds are `lo`, `hi` (`(lat, lng)`), projected about
/// the bounds' centre and enlarged by `margin_m` on every side. The projection is monotone in
/// each coordinate, so the projected corners bound the projected points.
pub(crate) fn degree_box_around(
    lo: (f64, f64),
    hi: (f64, f64),
    margin_m: f64,
) -> (MetreBox, Equirectangular) {
    let (b, p) = degree_box(lo.0, lo.1, hi.0, hi.1);
    (
        MetreBox {
            min_x: b.min_x - margin_m,
            min_y: b.min_y - margin_m,
            max_x: b.max_x + margin_m,
            max_y: b.max_y + margin_m,
        },
        p,
    )
}
