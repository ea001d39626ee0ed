//! MDRPLIB solutions: the three files the benchmark's own solution evaluator reads
//! (`compute_performance_summary.py`, published with the instances), folded from the event stream
//! of a run under MDRP rules ([`urbanhuro_sim::mdrp`]), and the evaluator's headline metrics
//! computed the way it computes them.
//!
//! | file | one line per | columns (one header line, space-separated) |
//! |---|---|---|
//! | `solution_info_assignments.txt` | bundle | `assignment_time pickup_time courier order [order ...]` (orders in drop-off sequence) |
//! | `solution_info_orders.txt` | delivered order | `order placement_time ready_time pickup_time dropoff_time courier` |
//! | `solution_info_couriers.txt` | courier move | `courier departure_time origin destination` (grouped by courier, in the order made; origin `0` = the start point, otherwise a restaurant or an order, the diner) |
//!
//! Only couriers' deliveries are exported (the benchmark has no robots); robots' are counted in
//! [`MdrpMetrics::robot_deliveries`]. A bundle's assignment time is the slot of its latest order
//! (the evaluator requires every order placed by then); its pickup time the minute the simulator
//! picked it up. A bundle the run ended before delivering in full is exported with the orders it
//! did deliver (counted in [`MdrpMetrics::unfinished_orders`]); orders never delivered by a
//! courier do not appear.
//!
//! The metrics: orders delivered; click-to-door (drop-off minus placement) mean and 90th
//! percentile over delivered orders (linear interpolation, as pandas' `describe`); the share over
//! the target click-to-door; total courier payment: per courier of the scenario,
//! `max(orders delivered x pay per order, shift minutes x guaranteed pay per hour / 60)`, summed.

use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;
use urbanhuro_sim::{AgentIdx, CourierSpec, Event, MdrpRules, Order, OrderIdx};

/// Assignments file name.
pub const ASSIGNMENTS_TXT: &str = "solution_info_assignments.txt";
/// Orders file name.
pub const ORDERS_TXT: &str = "solution_info_orders.txt";
/// Couriers (moves) file name.
pub const COURIERS_TXT: &str = "solution_info_couriers.txt";

/// One bundle line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AssignmentRow {
    /// Slot of the bundle's latest order.
    pub assignment_time: u32,
    /// Pickup minute.
    pub pickup_time: u32,
    /// Courier name.
    pub courier: String,
    /// Order names, in drop-off sequence.
    pub orders: Vec<String>,
}

/// One delivered order line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OrderRow {
    /// Order name.
    pub order: String,
    /// Placement minute.
    pub placement_time: u32,
    /// Ready minute.
    pub ready_time: u32,
    /// Pickup minute.
    pub pickup_time: u32,
    /// Drop-off minute.
    pub dropoff_time: u32,
    /// Courier name.
    pub courier: String,
}

/// One courier move line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MoveRow {
    /// Courier name.
    pub courier: String,
    /// Departure minute.
    pub departure_time: u32,
    /// `0` (start), a restaurant or an order name.
    pub origin: String,
    /// A restaurant or an order name.
    pub destination: String,
}

/// The evaluator's headline metrics of a solution, as this crate computes them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MdrpMetrics {
    /// Orders of the run (created inside its window).
    pub orders_total: u64,
    /// Orders couriers delivered (lines of the orders file).
    pub orders_delivered: u64,
    /// Mean click-to-door minutes of delivered orders.
    pub click_to_door_mean: f64,
    /// 90th percentile click-to-door minutes (linear interpolation).
    pub click_to_door_p90: f64,
    /// Share of delivered orders over the target click-to-door.
    pub share_over_target: f64,
    /// Total courier payment.
    pub total_payment: f64,
    /// Bundles exported.
    pub bundles: u64,
    /// Orders robots delivered (not exported).
    pub robot_deliveries: u64,
    /// Orders of bundles the run ended before delivering in full (exported ones excluded).
    pub unfinished_orders: u64,
}

/// The three files' rows and the metrics.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MdrpSolution {
    /// Bundles, in the order they were completed.
    pub assignments: Vec<AssignmentRow>,
    /// Delivered orders, in drop-off order.
    pub orders: Vec<OrderRow>,
    /// Moves, grouped by courier.
    pub moves: Vec<MoveRow>,
    /// The metrics.
    pub metrics: MdrpMetrics,
}

#[derive(Default)]
struct Open {
    orders: Vec<OrderIdx>,
    last_assigned: u32,
    picked_at: Option<u32>,
    /// Delivered orders in sequence.
    dropped: Vec<OrderIdx>,
    last_drop: u32,
}

#[derive(Default)]
struct CourierLog {
    place: String,
    open: Option<Open>,
    moves: Vec<MoveRow>,
    delivered: u64,
}

/// Folds a run's events into an [`MdrpSolution`].
pub struct SolutionRecorder {
    rules: MdrpRules,
    /// Run orders: (placement, ready).
    orders: Vec<(u32, u32)>,
    couriers: Vec<CourierLog>,
    /// Shift minutes per courier.
    shift_min: Vec<u32>,
    assignments: Vec<AssignmentRow>,
    rows: Vec<OrderRow>,
    robot_deliveries: u64,
}

impl SolutionRecorder {
    /// A recorder for a run whose MDRP rules (orders indexed like the run's) are `rules`, with
    /// these run orders and the scenario's couriers (agents `0..couriers.len()`).
    pub fn new(rules: &MdrpRules, orders: &[Order], couriers: &[CourierSpec]) -> Self {
        SolutionRecorder {
            rules: rules.clone(),
            orders: orders
                .iter()
                .map(|o| (o.spec.created, o.spec.ready))
                .collect(),
            couriers: (0..couriers.len())
                .map(|_| CourierLog {
                    place: "0".into(),
                    ..Default::default()
                })
                .collect(),
            shift_min: couriers.iter().map(|c| c.off - c.on).collect(),
            assignments: Vec::new(),
            rows: Vec::new(),
            robot_deliveries: 0,
        }
    }

    fn courier_name(&self, a: AgentIdx) -> String {
        self.rules.couriers[a as usize].name.clone()
    }

    fn order_name(&self, o: OrderIdx) -> String {
        self.rules.orders[o as usize].name.clone()
    }

    /// Takes one slot's events.
    pub fn observe(&mut self, events: &[Event]) {
        let n = self.couriers.len() as AgentIdx;
        for e in events {
            match *e {
                Event::OrderAssigned {
                    t, order, agent, ..
                } if agent < n => {
                    let courier = self.courier_name(agent);
                    let r = self.rules.orders[order as usize].restaurant;
                    let restaurant = self.rules.restaurants[r as usize].name.clone();
                    let log = &mut self.couriers[agent as usize];
                    let open = log.open.get_or_insert_with(|| {
                        log.moves.push(MoveRow {
                            courier,
                            departure_time: t,
                            origin: std::mem::replace(&mut log.place, restaurant.clone()),
                            destination: restaurant,
                        });
                        Open::default()
                    });
                    open.orders.push(order);
                    open.last_assigned = t;
                }
                Event::OrderPickedUp { t, agent, .. } if agent < n => {
                    if let Some(open) = &mut self.couriers[agent as usize].open {
                        open.picked_at = Some(t);
                    }
                }
                Event::OrderDelivered {
                    order, agent, at, ..
                } if agent < n => self.delivered(agent, order, at),
                Event::OrderDelivered { .. } => self.robot_deliveries += 1,
                _ => {}
            }
        }
    }

    fn delivered(&mut self, a: AgentIdx, o: OrderIdx, at: u32) {
        let (courier, name) = (self.courier_name(a), self.order_name(o));
        let (placement, ready) = self.orders[o as usize];
        let log = &mut self.couriers[a as usize];
        let Some(open) = &mut log.open else {
            return;
        };
        let pickup = open.picked_at.unwrap_or(at);
        let departure = if open.dropped.is_empty() {
            pickup
        } else {
            open.last_drop
        };
        log.moves.push(MoveRow {
            courier: courier.clone(),
            departure_time: departure,
            origin: std::mem::replace(&mut log.place, name.clone()),
            destination: name.clone(),
        });
        log.delivered += 1;
        open.dropped.push(o);
        open.last_drop = at;
        self.rows.push(OrderRow {
            order: name,
            placement_time: placement,
            ready_time: ready,
            pickup_time: pickup,
            dropoff_time: at,
            courier,
        });
        if open.dropped.len() == open.orders.len() {
            let open = log.open.take().expect("open");
            self.close(a, open);
        }
    }

    fn close(&mut self, a: AgentIdx, open: Open) {
        if open.dropped.is_empty() {
            return;
        }
        let row = AssignmentRow {
            assignment_time: open.last_assigned,
            pickup_time: open.picked_at.unwrap_or(open.last_drop),
            courier: self.courier_name(a),
            orders: open.dropped.iter().map(|&o| self.order_name(o)).collect(),
        };
        self.assignments.push(row);
    }

    /// The solution and its metrics.
    pub fn finish(mut self) -> MdrpSolution {
        let mut unfinished = 0u64;
        for a in 0..self.couriers.len() {
            if let Some(open) = self.couriers[a].open.take() {
                unfinished += (open.orders.len() - open.dropped.len()) as u64;
                self.close(a as AgentIdx, open);
            }
        }
        let mut ctd: Vec<f64> = self
            .rows
            .iter()
            .map(|r| f64::from(r.dropoff_time) - f64::from(r.placement_time))
            .collect();
        ctd.sort_by(f64::total_cmp);
        let n = ctd.len();
        let mean = if n == 0 {
            f64::NAN
        } else {
            ctd.iter().sum::<f64>() / n as f64
        };
        let target = self.rules.target_click_to_door_min;
        let over = ctd.iter().filter(|&&c| c > target).count();
        let payment: f64 = self
            .couriers
            .iter()
            .zip(&self.shift_min)
            .map(|(log, &shift)| {
                (log.delivered as f64 * self.rules.pay_per_order)
                    .max(f64::from(shift) * self.rules.guaranteed_pay_per_hour / 60.0)
            })
            .sum();
        let metrics = MdrpMetrics {
            orders_total: self.orders.len() as u64,
            orders_delivered: n as u64,
            click_to_door_mean: mean,
            click_to_door_p90: quantile_linear(&ctd, 0.9),
            share_over_target: if n == 0 { 0.0 } else { over as f64 / n as f64 },
            total_payment: payment,
            bundles: self.assignments.len() as u64,
            robot_deliveries: self.robot_deliveries,
            unfinished_orders: unfinished,
        };
        MdrpSolution {
            assignments: self.assignments,
            orders: self.rows,
            moves: self.couriers.into_iter().flat_map(|c| c.moves).collect(),
            metrics,
        }
    }
}

/// The `q` quantile of sorted `v` with linear interpolation between order statistics (NaN when
/// empty).
pub fn quantile_linear(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let pos = q * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(v.len() - 1);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

impl MdrpSolution {
    /// Writes the three files into `dir` (created if missing).
    pub fn write_dir(&self, dir: &Path) -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        let mut w = std::io::BufWriter::new(std::fs::File::create(dir.join(ASSIGNMENTS_TXT))?);
        writeln!(w, "assignment_time pickup_time courier orders")?;
        for a in &self.assignments {
            writeln!(
                w,
                "{} {} {} {}",
                a.assignment_time,
                a.pickup_time,
                a.courier,
                a.orders.join(" ")
            )?;
        }
        w.flush()?;
        let mut w = std::io::BufWriter::new(std::fs::File::create(dir.join(ORDERS_TXT))?);
        writeln!(
            w,
            "order placement_time ready_time pickup_time dropoff_time courier"
        )?;
        for o in &self.orders {
            writeln!(
                w,
                "{} {} {} {} {} {}",
                o.order, o.placement_time, o.ready_time, o.pickup_time, o.dropoff_time, o.courier
            )?;
        }
        w.flush()?;
        let mut w = std::io::BufWriter::new(std::fs::File::create(dir.join(COURIERS_TXT))?);
        writeln!(w, "courier departure_time origin destination")?;
        for m in &self.moves {
            writeln!(
                w,
                "{} {} {} {}",
                m.courier, m.departure_time, m.origin, m.destination
            )?;
        }
        w.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_quantile_matches_numpy() {
        // numpy.percentile([1, 2, 3, 4, 10], 90) = 7.6
        let v = [1.0, 2.0, 3.0, 4.0, 10.0];
        assert!((quantile_linear(&v, 0.9) - 7.6).abs() < 1e-12);
        assert_eq!(quantile_linear(&[5.0], 0.9), 5.0);
        assert!(quantile_linear(&[], 0.9).is_nan());
    }
}
