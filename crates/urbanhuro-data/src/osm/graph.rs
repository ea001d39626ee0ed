//! Graph algorithms on the road graph, by `petgraph`: the largest strongly connected component
//! (the loader's accept stage) and fastest paths (the calibrated courier speed).

use super::RoadEdge;
use petgraph::algo::{dijkstra, tarjan_scc};
use petgraph::graph::{DiGraph, NodeIndex};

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

/// The road graph weighted by travel minutes (`len_m / speed_m_per_min`).
pub(super) fn travel_minutes(n: usize, edges: &[RoadEdge]) -> DiGraph<(), f64, u32> {
    road_graph(n, edges, |e| e.len_m / e.speed_m_per_min)
}

/// Fastest travel minutes from `source` to every node (infinite where unreachable).
pub(super) fn fastest_minutes_from(g: &DiGraph<(), f64, u32>, source: usize) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; g.node_count()];
    for (v, d) in dijkstra(g, NodeIndex::new(source), None, |e| *e.weight()) {
        dist[v.index()] = d;
    }
    dist
}
