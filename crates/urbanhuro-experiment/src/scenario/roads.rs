//! Stage 2 of a scenario: an OSM road extract (`[scenario] roads`, `[scenario.road_options]`;
//! `urbanhuro_data::osm`): robot-open road cells, points snapped to roads, the open grid outside
//! the extract, couriers routed on the road graph, route tables.

use super::Stage;
use crate::config::scenario::{CourierRouting, OutsideExtract};
use crate::config::ExperimentConfig;
use crate::scenario::ScenarioError;
use std::path::Path;
use urbanhuro_data::osm;
use urbanhuro_data::overrides::SimOverrides;

/// Adds the road extract at `path` to the scenario of `st`.
pub(super) fn add(
    cfg: &ExperimentConfig,
    st: &mut Stage,
    path: &Path,
    fail: &dyn Fn(String) -> ScenarioError,
) -> Result<(), ScenarioError> {
    let sc = &cfg.scenario;
    if st.scenario.mdrp.is_some() {
        return Err(fail(
            "st.scenario.roads: couriers under st.scenario.mdrplib.rules = \"mdrp\" travel the \
             benchmark's straight legs and use no roads; set rules = \"urbanhuro\" to route \
             them on the road network"
                .into(),
        ));
    }
    let net = osm::load_osm(path).map_err(|e| fail(e.to_string()))?;
    let ns = &net.stats;
    st.inputs.notes.push(format!(
        "roads {}: {} nodes, {} ways ({} roads), {} directed edges, {} strongly connected \
         components, largest {} nodes, {} directed edges kept",
        path.display(),
        ns.nodes,
        ns.ways,
        ns.road_ways,
        ns.directed_edges,
        ns.components,
        ns.largest_component_nodes,
        ns.kept_edges
    ));
    st.inputs.reports.push(net.report.clone());
    let g = &st.scenario.grid;
    let to_metres: Box<dyn Fn(f64, f64) -> (f64, f64)> = match st.projection {
        Some(p) => Box::new(move |lat, lon| p.project(lat, lon)),
        None => {
            let p = net.centre_projection();
            let cx = g.origin_x + f64::from(g.width) * g.cell_m / 2.0;
            let cy = g.origin_y + f64::from(g.height) * g.cell_m / 2.0;
            st.inputs.notes.push(
                "the scenario is in metres: the road extract's centre is placed at the centre \
                 of the scenario's box"
                    .into(),
            );
            Box::new(move |lat, lon| {
                let (x, y) = p.project(lat, lon);
                (x + cx, y + cy)
            })
        }
    };
    let cells = net.road_cells(g, &*to_metres);
    st.inputs.notes.push(format!(
        "road cells open to robots: {} of {} ({} cells in smaller islands closed, {} kept \
         edges outside the box)",
        cells.count(),
        g.len(),
        cells.dropped_island_cells,
        cells.edges_outside_grid
    ));
    let outside = (sc.road_options.outside == OutsideExtract::OpenGrid)
        .then(|| net.cells_outside(g, &*to_metres));
    if let Some(out) = &outside {
        st.inputs.notes.push(format!(
            "cells outside the extract's box (open grid): {} of {}",
            out.iter().filter(|&&o| o).count(),
            g.len()
        ));
    }
    let snap = osm::snap_scenario(
        &mut st.scenario,
        &cells.open,
        outside.as_deref(),
        sc.road_options.max_snap_m,
        path,
        st.order_source
            .as_ref()
            .map(|(f, lines)| (f.as_path(), lines.as_slice())),
    )
    .map_err(|e| fail(e.to_string()))?;
    st.inputs.notes.push(format!(
        "orders with a point outside the extract (kept on the open grid): {} of {}",
        snap.noted(osm::rules::OUTSIDE_EXTRACT),
        st.scenario.orders.len()
    ));
    st.inputs.reports.push(snap);
    st.own_starts = false;
    let calibrated = net.calibrated_courier_speed(cfg.sim.courier_speed_m_per_min);
    if let Some(v) = calibrated {
        st.inputs.notes.push(format!(
            "courier speed calibrated on the road graph (open-grid equivalent): {v:.1} m/min"
        ));
    }
    match sc.road_options.courier_routing {
        CourierRouting::Roads => {
            let mut roads = net.courier_roads(
                &st.scenario.grid,
                &*to_metres,
                cfg.sim.courier_speed_m_per_min,
            );
            if let Some(out) = &outside {
                // Outside the extract, the open grid at the couriers' speed, as on the
                // synthetic city (DESIGN.md, "Courier speed on roads").
                let open_speed = cfg.sim.courier_speed_m_per_min as f32;
                roads = osm::open_outside(roads, &st.scenario.grid, out, open_speed);
            }
            let roads = roads.with_table(&st.scenario.grid, sc.road_options.route_table_max_cells);
            st.inputs.notes.push(match &roads.table {
                Some(t) => format!(
                    "courier routes by table: {} core cells (the road extract's box and a \
                     ring), staircases outside",
                    t.core_cells()
                ),
                None => "courier routes by A* (no uniform outside, or a core over \
                         scenario.road_options.route_table_max_cells)"
                    .into(),
            });
            let roads = if roads.table.is_none() {
                osm::with_landmarks(roads, &st.scenario.grid)
            } else {
                roads
            };
            st.inputs.notes.push(format!(
                "couriers routed on the road graph: {} cell moves on roads, fastest {:.0} \
                 m/min, off-road moves {:.1} m/min",
                roads.road_moves(),
                roads.max_m_per_min,
                roads.offroad_m_per_min
            ));
            st.scenario.grid.courier_roads = Some(roads);
        }
        CourierRouting::Calibrated => {
            if let Some(v) = calibrated {
                st.inputs.sim_overrides.merge(&SimOverrides {
                    courier_speed_m_per_min: Some(v),
                    ..SimOverrides::default()
                });
            }
        }
        CourierRouting::Grid => {}
    }
    st.scenario
        .grid
        .build_rv_table(sc.road_options.route_table_max_cells);
    st.inputs.notes.push(match &st.scenario.grid.rv_table {
        Some(t) => format!("robot routes by table: {} core cells", t.core_cells()),
        None => "robot routes by A*".into(),
    });
    Ok(())
}
