//! Tests of the grid: moves, octile distances, the A* and courier roads.

use super::*;

#[test]
fn rv_neighbours_are_the_accessible_neighbours() {
    let mut lattice = Grid::open(13, 11, 50.0);
    lattice.streets = Some(StreetLattice { spacing: 4 });
    let mut closed = Grid::open(6, 5, 50.0);
    closed.rv_open = Some((0..30).map(|i| i % 7 != 3).collect());
    for g in [Grid::open(5, 4, 50.0), lattice, closed] {
        for c in 0..g.len() as CellId {
            for d in Dir::ALL {
                let want = g.neighbour(c, d).filter(|&n| g.rv_accessible(n));
                assert_eq!(g.rv_neighbours(c)[d.index()], want, "cell {c} {d:?}");
                assert_eq!(
                    g.neighbours(c)[d.index()],
                    g.neighbour(c, d),
                    "cell {c} {d:?}"
                );
            }
        }
    }
}

#[test]
fn octile_matches_hand_values() {
    let g = Grid::open(10, 10, 50.0);
    let a = g.cell(0, 0).unwrap();
    let b = g.cell(3, 1).unwrap();
    assert!((g.octile(a, b) - (DIAG + 2.0)).abs() < 1e-12);
    assert_eq!(g.rv_path_len(a, b), Some(g.octile(a, b)));
}

#[test]
fn open_path_has_octile_length() {
    let g = Grid::open(20, 20, 50.0);
    let a = g.cell(2, 3).unwrap();
    let b = g.cell(15, 7).unwrap();
    let mut len = 0.0;
    let mut prev = a;
    g.for_each_open_path_cell(a, b, |c| {
        let (px, py) = g.xy(prev);
        let (cx, cy) = g.xy(c);
        len += Dir::from_delta(cx - px, cy - py).unwrap().len();
        prev = c;
    });
    assert_eq!(prev, b);
    assert!((len - g.octile(a, b)).abs() < 1e-9);
}

#[test]
fn astar_goes_around_a_wall() {
    let mut g = Grid::open(5, 5, 50.0);
    let mut open = vec![true; 25];
    // Wall on column 2, rows 0..4 (row 4 open).
    for y in 0..4 {
        open[g.cell(2, y).unwrap() as usize] = false;
    }
    g.rv_open = Some(open);
    let a = g.cell(0, 0).unwrap();
    let b = g.cell(4, 0).unwrap();
    let len = g.rv_path_len(a, b).unwrap();
    assert!(len > g.octile(a, b));
    // Walk the path step by step and check it stays on open cells.
    let mut c = a;
    let mut steps = 0;
    while let Some(d) = g.rv_next_step(c, b) {
        c = g.neighbour(c, d).unwrap();
        assert!(g.rv_accessible(c));
        steps += 1;
        assert!(steps < 50);
    }
    assert_eq!(c, b);
}

#[test]
fn unreachable_cell_gives_none() {
    let mut g = Grid::open(3, 1, 50.0);
    g.rv_open = Some(vec![true, false, true]);
    assert_eq!(g.rv_path_len(0, 2), None);
    assert_eq!(g.rv_next_step(0, 2), None);
}

/// A 10 x 3 grid with a fast one-way road eastward along row 2, off-road moves at a tenth of
/// the reference speed elsewhere.
fn road_grid() -> Grid {
    let mut g = Grid::open(10, 3, 50.0);
    let mut speed = vec![[0.0f32; 8]; g.len()];
    for x in 0..9 {
        speed[g.cell(x, 2).unwrap() as usize][Dir::E.index()] = 600.0;
    }
    g.courier_roads = Some(CourierRoads::new(speed, 30.0));
    g
}

#[test]
fn courier_takes_the_fast_road_and_honours_one_way() {
    let g = road_grid();
    let roads = g.courier_roads.as_ref().unwrap();
    assert_eq!(roads.max_m_per_min, 600.0);
    assert_eq!(roads.road_moves(), 9);
    let (a, b) = (g.cell(0, 0).unwrap(), g.cell(9, 0).unwrap());
    // Eastward: up to the road (2 off-road moves), 9 road moves, down (2 off-road moves) is
    // far cheaper than 9 off-road moves along row 0.
    let p = g.courier_path(a, b, 300.0).unwrap();
    assert!(p.moves.contains(&Dir::E));
    let off = 300.0 / 30.0;
    let expect = 2.0 * off + 9.0 * 0.5 + 2.0 * off;
    assert!(p.cost <= expect + 1e-9, "{} > {expect}", p.cost);
    assert!(p.cost < 9.0 * off);
    // Walking the moves from `a` ends at `b` and costs what the path says.
    let mut c = a;
    let mut cost = 0.0;
    for &d in &p.moves {
        cost += d.len() * 300.0 / roads.move_speed(c, d);
        c = g.neighbour(c, d).unwrap();
    }
    assert_eq!(c, b);
    assert!((cost - p.cost).abs() < 1e-9);
    // Westward the one-way road does not help: the cost is the off-road one.
    let back = g.courier_path(b, a, 300.0).unwrap();
    assert!((back.cost - 9.0 * off).abs() < 1e-9, "{}", back.cost);
    // Without roads there is no courier path (the open grid is used).
    assert!(Grid::open(3, 3, 50.0).courier_path(0, 8, 300.0).is_none());
}
