//! A street lattice (model-spec section 1, "roads"; the generated street network of the
//! synthetic city): streets one cell wide along every `spacing`-th column and row
//! (`x % spacing == 0` or `y % spacing == 0`); the cells between them are blocks. Agents move
//! along streets, one cell at a time north, south, east or west: no diagonal moves, so no agent
//! cuts through a block or across a corner. Blocks are entered by nobody.
//!
//! On such a lattice shortest paths have a closed form, so every distance and next step here is
//! O(1) instead of a search over the grid (written by hand: it is a few lines of case analysis
//! on the lattice, which no graph crate offers without building and searching the graph).
//! Between two street cells `a` and `b`, with `dx`, `dy` the column and row differences:
//!
//! * on one street: the straight distance;
//! * `a` on a vertical street and `b` on a horizontal one (or the other way round): `dx + dy`,
//!   turning once where the two streets cross;
//! * both on vertical streets (different columns): `dx + dy` when a horizontal street lies
//!   between their rows (inclusive), else `dx` plus the shorter detour to the street just above
//!   or just below both (both on horizontal streets: the same with the roles swapped).
//!
//! Tested against a breadth-first search of the lattice on random pairs
//! (`tests::closed_form_equals_breadth_first_search`).

use crate::grid::Dir;

/// A street lattice over a `width x height` grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct StreetLattice {
    /// Cells from one street to the next (>= 2).
    pub spacing: u32,
}

impl StreetLattice {
    /// Whether column `x` is a vertical street.
    #[inline]
    fn col(self, x: i32) -> bool {
        x.rem_euclid(self.spacing as i32) == 0
    }

    /// Whether row `y` is a horizontal street.
    #[inline]
    fn row(self, y: i32) -> bool {
        y.rem_euclid(self.spacing as i32) == 0
    }

    /// Whether `(x, y)` is a street cell.
    #[inline]
    pub fn is_street(self, x: i32, y: i32) -> bool {
        self.col(x) || self.row(y)
    }

    /// The street cell nearest to `(x, y)` on a `width x height` grid: the cell itself, or the
    /// nearer of the closest vertical and horizontal street (ties: the vertical one).
    pub fn nearest_street(self, x: i32, y: i32, width: i32, height: i32) -> (i32, i32) {
        if self.is_street(x, y) {
            return (x, y);
        }
        let s = self.spacing as i32;
        let line = |v: i32, limit: i32| {
            let lo = v.div_euclid(s) * s;
            let hi = lo + s;
            if hi < limit && hi - v < v - lo {
                hi
            } else {
                lo
            }
        };
        let (cx, cy) = (line(x, width), line(y, height));
        if (cx - x).abs() <= (cy - y).abs() {
            (cx, y)
        } else {
            (x, cy)
        }
    }

    /// The first street line (multiple of the spacing) met going from `from` toward `to`,
    /// `from` included, if it is not past `to`.
    fn first_line_between(self, from: i32, to: i32) -> Option<i32> {
        let s = self.spacing as i32;
        let r = if to >= from {
            from.div_euclid(s) * s + if from.rem_euclid(s) == 0 { 0 } else { s }
        } else {
            from.div_euclid(s) * s
        };
        let between = if to >= from { r <= to } else { r >= to };
        between.then_some(r)
    }

    /// The detour line when no street line lies between `a` and `b` (both strictly inside one
    /// block span): the line below or above, whichever is shorter (ties: below), within
    /// `0..limit`; its extra length and position.
    fn detour(self, a: i32, b: i32, limit: i32) -> (i32, i32) {
        let s = self.spacing as i32;
        let lo = a.min(b).div_euclid(s) * s;
        let hi = lo + s;
        let down = (a - lo) + (b - lo);
        let up = (hi - a) + (hi - b);
        if hi < limit && up < down {
            (up, hi)
        } else {
            (down, lo)
        }
    }

    /// Length in cells of the shortest street path between two street cells of a
    /// `width x height` grid.
    pub fn dist(self, a: (i32, i32), b: (i32, i32), width: i32, height: i32) -> f64 {
        let (dx, dy) = ((a.0 - b.0).abs(), (a.1 - b.1).abs());
        let (av, ah, bv, bh) = (self.col(a.0), self.row(a.1), self.col(b.0), self.row(b.1));
        let len = if a.0 == b.0 && av {
            dy
        } else if a.1 == b.1 && ah {
            dx
        } else if av && bv {
            match self.first_line_between(a.1, b.1) {
                Some(_) => dx + dy,
                None => dx + self.detour(a.1, b.1, height).0,
            }
        } else if ah && bh {
            match self.first_line_between(a.0, b.0) {
                Some(_) => dx + dy,
                None => dy + self.detour(a.0, b.0, width).0,
            }
        } else {
            dx + dy
        };
        f64::from(len)
    }

    /// The first move of the shortest street path from `a` to `b` (see the module doc for the
    /// route: along `a`'s street to the first crossing that leads to `b`); `None` when `a == b`.
    pub fn next_step(self, a: (i32, i32), b: (i32, i32), width: i32, height: i32) -> Option<Dir> {
        if a == b {
            return None;
        }
        let vert = |to: i32| Dir::from_delta(0, (to - a.1).signum());
        let horiz = |to: i32| Dir::from_delta((to - a.0).signum(), 0);
        let (av, ah, bv, bh) = (self.col(a.0), self.row(a.1), self.col(b.0), self.row(b.1));
        if a.0 == b.0 && av {
            return vert(b.1);
        }
        if a.1 == b.1 && ah {
            return horiz(b.0);
        }
        if av && bv {
            // Reach a horizontal street between the rows (or the detour row), then cross.
            let r = self
                .first_line_between(a.1, b.1)
                .unwrap_or_else(|| self.detour(a.1, b.1, height).1);
            return if a.1 != r { vert(r) } else { horiz(b.0) };
        }
        if ah && bh {
            let c = self
                .first_line_between(a.0, b.0)
                .unwrap_or_else(|| self.detour(a.0, b.0, width).1);
            return if a.0 != c { horiz(c) } else { vert(b.1) };
        }
        // One vertical, one horizontal: along a's street to the crossing.
        if av {
            if a.1 != b.1 {
                vert(b.1)
            } else {
                horiz(b.0)
            }
        } else if a.0 != b.0 {
            horiz(b.0)
        } else {
            vert(b.1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;

    fn bfs(l: StreetLattice, w: i32, h: i32, from: (i32, i32)) -> Vec<i32> {
        let mut d = vec![-1; (w * h) as usize];
        let mut q = VecDeque::new();
        d[(from.1 * w + from.0) as usize] = 0;
        q.push_back(from);
        while let Some((x, y)) = q.pop_front() {
            for (dx, dy) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= w || ny >= h || !l.is_street(nx, ny) {
                    continue;
                }
                let i = (ny * w + nx) as usize;
                if d[i] < 0 {
                    d[i] = d[(y * w + x) as usize] + 1;
                    q.push_back((nx, ny));
                }
            }
        }
        d
    }

    #[test]
    fn nearest_street_is_a_street_at_the_least_distance() {
        for (s, w, h) in [(4, 17, 13), (3, 10, 11)] {
            let l = StreetLattice { spacing: s };
            for y in 0..h {
                for x in 0..w {
                    let (sx, sy) = l.nearest_street(x, y, w, h);
                    assert!(l.is_street(sx, sy) && sx < w && sy < h);
                    let d = (sx - x).abs() + (sy - y).abs();
                    let best = (0..h)
                        .flat_map(|yy| (0..w).map(move |xx| (xx, yy)))
                        .filter(|&(xx, yy)| l.is_street(xx, yy))
                        .map(|(xx, yy)| (xx - x).abs() + (yy - y).abs())
                        .min()
                        .unwrap();
                    assert_eq!(d, best, "({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn closed_form_equals_breadth_first_search() {
        // Sizes whose last column / row is and is not a street (dead-end stubs at the edge).
        for (s, w, h) in [
            (4, 17, 13),
            (4, 19, 15),
            (3, 10, 11),
            (5, 21, 23),
            (2, 9, 8),
        ] {
            let l = StreetLattice { spacing: s };
            let streets: Vec<(i32, i32)> = (0..h)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .filter(|&(x, y)| l.is_street(x, y))
                .collect();
            for &a in &streets {
                let d = bfs(l, w, h, a);
                for &b in &streets {
                    let want = d[(b.1 * w + b.0) as usize];
                    assert_eq!(l.dist(a, b, w, h), f64::from(want), "s={s} {a:?}->{b:?}");
                    // Following next_step reaches b in exactly that many moves, on streets.
                    let mut c = a;
                    let mut n = 0;
                    while let Some(dir) = l.next_step(c, b, w, h) {
                        let (dx, dy) = dir.delta();
                        assert!(dx == 0 || dy == 0, "no diagonal moves");
                        c = (c.0 + dx, c.1 + dy);
                        assert!(c.0 >= 0 && c.1 >= 0 && c.0 < w && c.1 < h);
                        assert!(
                            l.is_street(c.0, c.1),
                            "s={s} {a:?}->{b:?} left the street at {c:?}"
                        );
                        n += 1;
                        assert!(n <= want, "s={s} {a:?}->{b:?} longer than {want}");
                    }
                    assert_eq!((c, n), (b, want), "s={s} {a:?}->{b:?}");
                }
            }
        }
    }
}
