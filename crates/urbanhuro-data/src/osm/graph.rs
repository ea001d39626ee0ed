//! Graph algorithms on the road graph (paper Sec. III-A; model-spec section 2), by `petgraph`: the
//! largest strongly connected component (the loader's accept stage), fastest paths (the calibrated
//! courier speed), and the couriers' cell-move graph as the Dijkstra reference for the grid's
//! courier routing.

use super::RoadEdge;
use petgraph::algo::{dijkstra, tarjan_scc};
use petgraph::graph::{DiGraph, NodeIndex};
use petgraph::visit::EdgeRef;

/// The largest strongly connected component of the directed road graph.
pub(super) struct Largest {
    /// Per node: in the largest component.
    pub(super) member: Vec<bool>,
    /// Nodes of the largest component.
    pub(super) nodes: u64,
    /// Nodes touched by some edge.
    pub(super) graph_nodes: u64,
    /// Components over all nodes (a node no edge touches is one by itself).
    pub(super) components: u64,
}

/// The graph of `n` nodes and `edges`, weighted by `weight`, node `i` at index `i`.
fn road_graph<W>(
    n: usize,
    edges: &[RoadEdge],
    weight: impl Fn(&RoadEdge) -> W,
) -> DiGraph<(), W, u32> {
    let mut g = DiGraph::with_capacity(n, edges.len());
    for _ in 0..n {
        g.add_node(());
    }
    for e in edges {
        g.add_edge(
            NodeIndex::new(e.from as usize),
            NodeIndex::new(e.to as usize),
            weight(e),
        );
    }
    g
}

/// The largest component among the nodes some edge touches: most nodes, ties to the component
/// holding the smallest node index (so the choice does not depend on the algorithm's order).
pub(super) fn largest_component(n: usize, edges: &[RoadEdge]) -> Largest {
    let mut touched = vec![false; n];
    for e in edges {
        touched[e.from as usize] = true;
        touched[e.to as usize] = true;
    }
    let g = road_graph(n, edges, |_| ());
    let mut best: Option<(usize, usize, Vec<NodeIndex>)> = None; // (size, smallest node, nodes)
    let mut components = 0u64;
    for comp in tarjan_scc(&g) {
        components += 1;
        if !touched[comp[0].index()] {
            continue; // a lone node: every node of a component with an edge is touched
        }
        let (size, first) = (
            comp.len(),
            comp.iter().map(|v| v.index()).min().unwrap_or(0),
        );
        if best
            .as_ref()
            .is_none_or(|(bs, bf, _)| size > *bs || (size == *bs && first < *bf))
        {
            best = Some((size, first, comp));
        }
    }
    let mut member = vec![false; n];
    if let Some((_, _, comp)) = &best {
        for v in comp {
            member[v.index()] = true;
        }
    }
    Largest {
        member,
        nodes: best.map_or(0, |(s, _, _)| s as u64),
        graph_nodes: touched.iter().filter(|&&t| t).count() as u64,
        components,
    }
}

/// The road graph weighted by length in metres (at the couriers' one speed, travel time).
pub(super) fn lengths(n: usize, edges: &[RoadEdge]) -> DiGraph<(), f64, u32> {
    road_graph(n, edges, |e| e.len_m)
}

/// The least total weight from `source` to every node (infinite where unreachable), or from
/// every node to `source` when `reversed`: on [`lengths`], the shortest road metres.
pub(super) fn least_costs(g: &DiGraph<(), f64, u32>, source: usize, reversed: bool) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; g.node_count()];
    let s = NodeIndex::new(source);
    let found = if reversed {
        dijkstra(petgraph::visit::Reversed(g), s, None, |e| *e.weight())
    } else {
        dijkstra(g, s, None, |e| *e.weight())
    };
    for (v, d) in found {
        dist[v.index()] = d;
    }
    dist
}

/// The grid's courier moves as a petgraph graph weighted by their costs at `ref_m_per_min`
/// (`CourierRoads::move_cost`): the plain-Dijkstra reference that `Grid::courier_path` (and
/// any faster router) must match.
pub struct CourierMoveGraph {
    graph: DiGraph<(), f64, u32>,
}

impl CourierMoveGraph {
    /// The move graph of `grid` under `roads` (8 moves per cell, inside the grid).
    pub fn new(
        grid: &urbanhuro_sim::Grid,
        roads: &urbanhuro_sim::CourierRoads,
        ref_m_per_min: f64,
    ) -> CourierMoveGraph {
        let mut graph = DiGraph::with_capacity(grid.len(), grid.len() * 8);
        for _ in 0..grid.len() {
            graph.add_node(());
        }
        for c in 0..grid.len() as urbanhuro_sim::CellId {
            for d in urbanhuro_sim::Dir::ALL {
                if let Some(n) = grid.neighbour(c, d) {
                    let cost = roads.move_cost(c, d, ref_m_per_min);
                    graph.add_edge(NodeIndex::new(c as usize), NodeIndex::new(n as usize), cost);
                }
            }
        }
        CourierMoveGraph { graph }
    }

    /// The least cost from `a` to `b` by Dijkstra, `None` when unreachable.
    pub fn cost(&self, a: urbanhuro_sim::CellId, b: urbanhuro_sim::CellId) -> Option<f64> {
        let (a, b) = (NodeIndex::new(a as usize), NodeIndex::new(b as usize));
        dijkstra(&self.graph, a, Some(b), |e| *e.weight())
            .get(&b)
            .copied()
    }
}

/// `roads` with landmark costs for the couriers' A* (`urbanhuro_sim::Landmarks`): 8 landmarks
/// (4 above 250,000 cells), chosen farthest-first (the cell farthest from cell 0, then each time
/// the cell whose nearest chosen landmark is farthest; ties to the lowest cell), with Dijkstra
/// costs from and to each at 1 m/min.
pub fn with_landmarks(
    mut roads: urbanhuro_sim::CourierRoads,
    grid: &urbanhuro_sim::Grid,
) -> urbanhuro_sim::CourierRoads {
    let n = grid.len();
    if n < 2 {
        return roads;
    }
    let graph = CourierMoveGraph::new(grid, &roads, 1.0).graph;
    // The first cell with the largest value (finite values only).
    let farthest = |v: &[f64]| -> usize {
        let mut best = 0;
        for (i, &x) in v.iter().enumerate() {
            if x.is_finite() && (!v[best].is_finite() || x > v[best]) {
                best = i;
            }
        }
        best
    };
    let k = if n <= 250_000 { 8 } else { 4 };
    let mut nearest = least_costs(&graph, 0, false);
    let (mut from, mut to) = (Vec::new(), Vec::new());
    for _ in 0..k.min(n) {
        let c = farthest(&nearest);
        let f = least_costs(&graph, c, false);
        for (m, x) in nearest.iter_mut().zip(&f) {
            *m = m.min(*x);
        }
        to.push(least_costs(&graph, c, true));
        from.push(f);
    }
    roads.landmarks = Some(urbanhuro_sim::Landmarks::new(&from, &to));
    roads
}
