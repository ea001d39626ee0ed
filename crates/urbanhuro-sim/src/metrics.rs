//! Metrics computed from events only (model-spec section 4; paper Sec. IV-A.2).
//!
//! * overdue orders: [`Event::OrderOverdue`], counted once in the hour the deadline passes, and
//!   split by who held the order then (a courier, a robot, nobody);
//! * sensing coverage: distinct cells sensed in each hour (by any agent; robots alone are kept
//!   too), summed over hours for the run total (`coverage_cells`, cell-hours) and distinct over
//!   the whole run (`coverage_cells_distinct`);
//! * average courier income: Eq. (1) rewards of couriers' deliveries / courier-hours on duty;
//! * delivered by couriers vs robots, mean delay, robot idle share.

use crate::events::{AgentIdx, Event};
use serde::Serialize;

/// Per-hour metrics.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HourMetrics {
    /// Hour index since minute 0 of the scenario.
    pub hour: u32,
    /// Orders whose deadline passed undelivered in the hour.
    pub overdue: u64,
    /// Distinct cells sensed in the hour (all agents).
    pub coverage_cells: u64,
    /// Distinct cells sensed in the hour by robots.
    pub rv_coverage_cells: u64,
    /// Eq. (1) rewards earned by couriers in the hour.
    pub courier_income: f64,
    /// Courier-minutes on duty in the hour.
    pub courier_minutes: u64,
    /// Orders created in the hour.
    pub orders_created: u64,
    /// Orders delivered in the hour.
    pub orders_delivered: u64,
}

impl HourMetrics {
    /// Courier income per courier-hour on duty.
    pub fn courier_income_per_hour(&self) -> f64 {
        if self.courier_minutes == 0 {
            0.0
        } else {
            self.courier_income / (self.courier_minutes as f64 / 60.0)
        }
    }
}

/// Whole-run metrics.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RunMetrics {
    /// Orders created.
    pub orders_created: u64,
    /// Delivered at or before the deadline.
    pub delivered_on_time: u64,
    /// Delivered after the deadline.
    pub delivered_late: u64,
    /// Cancelled.
    pub cancelled: u64,
    /// Overdue orders (deadline passed undelivered).
    pub overdue: u64,
    /// Of those, held by a courier when the deadline passed.
    pub overdue_by_couriers: u64,
    /// Held by a robot.
    pub overdue_by_rvs: u64,
    /// Not assigned to anyone.
    pub overdue_unassigned: u64,
    /// Sum over hours of distinct cells sensed in the hour.
    pub coverage_cells: u64,
    /// Same, robots only.
    pub rv_coverage_cells: u64,
    /// Distinct cells sensed over the run.
    pub coverage_cells_distinct: u64,
    /// Courier income (Eq. 1) over the run.
    pub courier_income: f64,
    /// Courier-minutes on duty.
    pub courier_minutes: u64,
    /// Deliveries by couriers.
    pub delivered_by_couriers: u64,
    /// Deliveries by robots.
    pub delivered_by_rvs: u64,
    /// Sum of delivery delays (minutes) over all deliveries.
    pub delay_sum_min: u64,
    /// Robot sub-steps spent moving.
    pub rv_moves: u64,
    /// Robot sub-steps spent staying.
    pub rv_idle: u64,
    /// Decisions rejected by the simulator.
    pub rejected: u64,
}

impl RunMetrics {
    /// Orders still pending or in transit, from the event counts.
    pub fn pending_at_end(&self) -> u64 {
        self.orders_created - self.delivered_on_time - self.delivered_late - self.cancelled
    }

    /// Courier income per courier-hour on duty.
    pub fn courier_income_per_hour(&self) -> f64 {
        if self.courier_minutes == 0 {
            0.0
        } else {
            self.courier_income / (self.courier_minutes as f64 / 60.0)
        }
    }

    /// Mean delivery delay in minutes.
    pub fn mean_delay_min(&self) -> f64 {
        let n = self.delivered_on_time + self.delivered_late;
        if n == 0 {
            0.0
        } else {
            self.delay_sum_min as f64 / n as f64
        }
    }

    /// Share of robot sub-steps without a move.
    pub fn rv_idle_share(&self) -> f64 {
        let n = self.rv_moves + self.rv_idle;
        if n == 0 {
            0.0
        } else {
            self.rv_idle as f64 / n as f64
        }
    }
}

/// Folds events into [`RunMetrics`] and [`HourMetrics`].
pub struct MetricsCollector {
    n_couriers: u32,
    run: RunMetrics,
    hours: Vec<HourMetrics>,
    // Per cell: last hour + 1 in which it was counted (0 = never), for all agents and robots.
    cell_hour: Vec<u32>,
    cell_hour_rv: Vec<u32>,
    cell_ever: Vec<bool>,
    deadline_of: Vec<u32>,
    heat: HeatMap,
    grid_width: u32,
}

/// Side of a heat-map block, in cells (10 cells = 500 m at the default cell size).
pub const HEAT_BLOCK: u32 = 10;

/// Cell-hours sensed per block of `HEAT_BLOCK x HEAT_BLOCK` cells (for the coverage heat map).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HeatMap {
    /// Blocks per row.
    pub width: u32,
    /// Block rows.
    pub height: u32,
    /// Cell-hours sensed per block, row-major from the south-west corner.
    pub cell_hours: Vec<u32>,
}

impl MetricsCollector {
    /// A collector for a run of the simulator whose city is `city` (its couriers, grid and
    /// every order's deadline).
    pub fn for_city(city: &crate::City) -> MetricsCollector {
        let deadlines = city.orders.iter().map(|o| o.spec.deadline).collect();
        MetricsCollector::new(city.n_couriers, &city.grid, deadlines)
    }

    /// A collector for a run with `n_couriers` couriers over `n_cells` cells; `deadlines[o]` is
    /// each order's deadline (to split on-time from late deliveries).
    pub fn new(n_couriers: usize, grid: &crate::Grid, deadlines: Vec<u32>) -> MetricsCollector {
        let n_cells = grid.len();
        let (bw, bh) = (
            grid.width.div_ceil(HEAT_BLOCK),
            grid.height.div_ceil(HEAT_BLOCK),
        );
        MetricsCollector {
            heat: HeatMap {
                width: bw,
                height: bh,
                cell_hours: vec![0; (bw * bh) as usize],
            },
            grid_width: grid.width,
            n_couriers: n_couriers as u32,
            run: RunMetrics::default(),
            hours: Vec::new(),
            cell_hour: vec![0; n_cells],
            cell_hour_rv: vec![0; n_cells],
            cell_ever: vec![false; n_cells],
            deadline_of: deadlines,
        }
    }

    fn hour(&mut self, t: u32) -> &mut HourMetrics {
        let h = t / 60;
        // Hours are created in order; the first event fixes the first hour.
        if self.hours.last().is_none_or(|x| x.hour < h) {
            let first = self.hours.last().map_or(h, |x| x.hour + 1);
            for hh in first..=h {
                self.hours.push(HourMetrics {
                    hour: hh,
                    ..Default::default()
                });
            }
        }
        let i = self
            .hours
            .iter()
            .rposition(|x| x.hour == h)
            .expect("hour exists after creation");
        &mut self.hours[i]
    }

    fn is_courier(&self, a: AgentIdx) -> bool {
        a < self.n_couriers
    }

    /// Adds one slot's events.
    pub fn observe(&mut self, events: &[Event]) {
        for e in events {
            match *e {
                Event::OrderCreated { t, .. } => {
                    self.run.orders_created += 1;
                    self.hour(t).orders_created += 1;
                }
                Event::OrderDelivered {
                    t,
                    order,
                    agent,
                    at,
                    delay_min,
                    reward,
                } => {
                    if at <= self.deadline_of[order as usize] {
                        self.run.delivered_on_time += 1;
                    } else {
                        self.run.delivered_late += 1;
                    }
                    self.run.delay_sum_min += delay_min as u64;
                    let courier = self.is_courier(agent);
                    if courier {
                        self.run.delivered_by_couriers += 1;
                        self.run.courier_income += reward;
                    } else {
                        self.run.delivered_by_rvs += 1;
                    }
                    let hm = self.hour(t);
                    hm.orders_delivered += 1;
                    if courier {
                        hm.courier_income += reward;
                    }
                }
                Event::OrderOverdue { t, agent, .. } => {
                    match agent {
                        None => self.run.overdue_unassigned += 1,
                        Some(a) if self.is_courier(a) => self.run.overdue_by_couriers += 1,
                        Some(_) => self.run.overdue_by_rvs += 1,
                    }
                    self.run.overdue += 1;
                    self.hour(t).overdue += 1;
                }
                Event::OrderCancelled { .. } => self.run.cancelled += 1,
                Event::Sensed { t, agent, cell, .. } => {
                    let stamp = t / 60 + 1;
                    let c = cell as usize;
                    if !self.cell_ever[c] {
                        self.cell_ever[c] = true;
                        self.run.coverage_cells_distinct += 1;
                    }
                    if self.cell_hour[c] != stamp {
                        self.cell_hour[c] = stamp;
                        self.run.coverage_cells += 1;
                        self.hour(t).coverage_cells += 1;
                        let (x, y) = (cell % self.grid_width, cell / self.grid_width);
                        let b = (y / HEAT_BLOCK) * self.heat.width + x / HEAT_BLOCK;
                        self.heat.cell_hours[b as usize] += 1;
                    }
                    if !self.is_courier(agent) && self.cell_hour_rv[c] != stamp {
                        self.cell_hour_rv[c] = stamp;
                        self.run.rv_coverage_cells += 1;
                        self.hour(t).rv_coverage_cells += 1;
                    }
                }
                Event::Rejected { .. } => self.run.rejected += 1,
                Event::SlotEnded {
                    t,
                    couriers_on_duty,
                    rv_moves,
                    rv_idle,
                } => {
                    self.run.courier_minutes += couriers_on_duty as u64;
                    self.run.rv_moves += rv_moves as u64;
                    self.run.rv_idle += rv_idle as u64;
                    self.hour(t).courier_minutes += couriers_on_duty as u64;
                }
                Event::OrderAssigned { .. }
                | Event::OrderPickedUp { .. }
                | Event::ShiftStarted { .. }
                | Event::ShiftEnded { .. } => {}
            }
        }
    }

    /// The whole-run metrics so far.
    pub fn run(&self) -> &RunMetrics {
        &self.run
    }

    /// Cell-hours sensed per block so far.
    pub fn heat(&self) -> &HeatMap {
        &self.heat
    }

    /// The per-hour metrics so far.
    pub fn hours(&self) -> &[HourMetrics] {
        &self.hours
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each overdue order is counted once, under whoever held it when its deadline passed.
    #[test]
    fn overdue_orders_are_split_by_holder() {
        let grid = crate::Grid::open(4, 4, 50.0);
        // Two couriers (agents 0 and 1), robots from agent 2 on; four orders.
        let mut m = MetricsCollector::new(2, &grid, vec![5, 5, 5, 5]);
        let overdue = |order, agent| Event::OrderOverdue { t: 5, order, agent };
        m.observe(&[
            overdue(0, Some(1)),
            overdue(1, Some(2)),
            overdue(2, None),
            overdue(3, Some(3)),
        ]);
        let r = m.run();
        assert_eq!(r.overdue, 4);
        assert_eq!(
            (
                r.overdue_by_couriers,
                r.overdue_by_rvs,
                r.overdue_unassigned
            ),
            (1, 2, 1)
        );
        assert_eq!(m.hours()[0].overdue, 4);
    }
}
