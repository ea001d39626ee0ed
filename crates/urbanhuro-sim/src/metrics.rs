//! Metrics computed from events only (model-spec section 4; paper Sec. IV-A.2).
//!
//! * overdue orders: [`Event::OrderOverdue`], counted once in the hour the deadline passes, and
//!   split by who held the order then (a courier, a robot, nobody);
//! * sensing coverage: distinct cells sensed in each hour (by any agent; robots alone are kept
//!   too), summed over hours for the run total (`coverage_cells`, cell-hours) and distinct over
//!   the whole run (`coverage_cells_distinct`);
//! * courier revenue: Eq. (1) rewards of couriers' deliveries / courier-hours on duty
//!   ([`CourierPay::courier_revenue_per_hour`]);
//! * average courier income as the paper defines it (Sec. IV-A.3: "total revenue from assigned
//!   orders minus overdue penalties"): couriers' Eq. (1) revenue minus `sim.overdue_penalty` per
//!   overdue order a courier held, per courier-hour on duty
//!   ([`CourierPay::courier_income_per_hour`]);
//! * the paper's units: overdue orders per hour of the run window
//!   ([`RunMetrics::overdue_per_hour`], Table I's unit), and coverage cell-hours as a share of
//!   their ceiling, every cell open to some agent sensed in every hour of the window
//!   ([`RunMetrics::coverage_ceiling_share`]; 1 = saturated);
//! * delivered by couriers vs robots, mean delay, robot idle share.

use crate::events::{AgentIdx, Event};
use serde::{Deserialize, Serialize};

/// Per-hour metrics.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HourMetrics {
    /// Hour index since minute 0 of the scenario.
    pub hour: u32,
    /// Orders whose deadline passed undelivered in the hour.
    pub overdue: u64,
    /// Distinct cells sensed in the hour (all agents).
    pub coverage_cells: u64,
    /// Distinct cells sensed in the hour by robots.
    pub rv_coverage_cells: u64,
    /// Eq. (1) rewards earned by couriers in the hour (revenue, before overdue penalties).
    pub courier_revenue: f64,
    /// Of the hour's overdue orders, those held by a courier when the deadline passed.
    pub overdue_by_couriers: u64,
    /// Penalty per courier-held overdue order (`sim.overdue_penalty`) for the income metric.
    pub overdue_penalty: f64,
    /// Courier-minutes on duty in the hour.
    pub courier_minutes: u64,
    /// Orders created in the hour.
    pub orders_created: u64,
    /// Orders delivered in the hour.
    pub orders_delivered: u64,
    /// Of them, orders delivered by robots.
    pub delivered_by_rvs: u64,
}

/// `amount` per courier-hour of `courier_minutes` (0 with no courier on duty).
fn per_courier_hour(amount: f64, courier_minutes: u64) -> f64 {
    if courier_minutes == 0 {
        0.0
    } else {
        amount / (courier_minutes as f64 / 60.0)
    }
}

/// Courier pay per courier-hour on duty, the same for an hour ([`HourMetrics`]) and a run
/// ([`RunMetrics`]): both keep couriers' Eq. (1) revenue, their minutes on duty, their overdue
/// orders and the penalty per overdue order.
pub trait CourierPay {
    /// `(courier revenue, courier-minutes on duty, courier-held overdue orders, penalty each)`.
    fn courier_totals(&self) -> (f64, u64, u64, f64);

    /// Couriers' Eq. (1) revenue per courier-hour on duty (no overdue penalty).
    fn courier_revenue_per_hour(&self) -> f64 {
        let (revenue, minutes, _, _) = self.courier_totals();
        per_courier_hour(revenue, minutes)
    }

    /// Courier income as the paper defines it (Sec. IV-A.3): (couriers' Eq. (1) revenue minus
    /// `overdue_penalty` per overdue order a courier held when its deadline passed) per
    /// courier-hour on duty.
    fn courier_income_per_hour(&self) -> f64 {
        let (revenue, minutes, overdue, penalty) = self.courier_totals();
        per_courier_hour(revenue - penalty * overdue as f64, minutes)
    }
}

/// [`CourierPay`] of the structs that keep its four totals under the same field names.
macro_rules! courier_pay_from_fields {
    ($($t:ty),*) => {$(
        impl CourierPay for $t {
            fn courier_totals(&self) -> (f64, u64, u64, f64) {
                let m = self;
                (m.courier_revenue, m.courier_minutes, m.overdue_by_couriers, m.overdue_penalty)
            }
        }
    )*};
}

courier_pay_from_fields!(HourMetrics, RunMetrics);

/// Whole-run metrics.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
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
    /// Assignments whose agent's plan, just after the assignment, hands the order over after
    /// its deadline (`Event::OrderAssigned`'s `expected_late`): orders given out already late.
    #[serde(default)]
    pub assigned_late: u64,
    /// Of `overdue_by_couriers`, orders that were given out already late.
    #[serde(default)]
    pub overdue_by_couriers_assigned_late: u64,
    /// Of `overdue_by_rvs`, orders that were given out already late (the rest were lost on the
    /// way, by routing or weather).
    #[serde(default)]
    pub overdue_by_rvs_assigned_late: u64,
    /// Sum over hours of distinct cells sensed in the hour.
    pub coverage_cells: u64,
    /// Same, robots only.
    pub rv_coverage_cells: u64,
    /// Distinct cells sensed over the run.
    pub coverage_cells_distinct: u64,
    /// Couriers' Eq. (1) revenue over the run (before overdue penalties).
    pub courier_revenue: f64,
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
    /// Penalty per courier-held overdue order (`sim.overdue_penalty`) for the income metric.
    pub overdue_penalty: f64,
    /// Minutes of the run window (`sim.duration_min`): the hours the per-hour rates divide by.
    pub window_min: u64,
    /// Cells open to some agent ([`crate::Grid::open_to_any`]), counted once per run.
    pub open_cells: u64,
}

impl RunMetrics {
    /// Orders still pending or in transit, from the event counts.
    pub fn pending_at_end(&self) -> u64 {
        self.orders_created - self.delivered_on_time - self.delivered_late - self.cancelled
    }

    /// Hours of the run window (`window_min / 60`, fractional for a window of part hours).
    pub fn window_hours(&self) -> f64 {
        self.window_min as f64 / 60.0
    }

    /// Overdue orders per hour of the run window: the mean over the run's hours, Table I's unit
    /// (0 for an empty window).
    pub fn overdue_per_hour(&self) -> f64 {
        let h = self.window_hours();
        if h > 0.0 {
            self.overdue as f64 / h
        } else {
            0.0
        }
    }

    /// Coverage cell-hours over their ceiling: every cell open to some agent sensed in every
    /// hour of the window (`coverage_cells / (open_cells * window_hours)`; 0 when either is 0).
    /// Near 1 the coverage figure is saturated and cannot tell models apart. Cell-hours count
    /// clock hours, so a window that starts or ends mid-hour can go a little above 1.
    pub fn coverage_ceiling_share(&self) -> f64 {
        self.ceiling_share(self.coverage_cells)
    }

    /// Robot coverage cell-hours over the same ceiling (`rv_coverage_cells / (open_cells *
    /// window_hours)`; 0 when either is 0).
    pub fn rv_coverage_ceiling_share(&self) -> f64 {
        self.ceiling_share(self.rv_coverage_cells)
    }

    fn ceiling_share(&self, cell_hours: u64) -> f64 {
        let ceiling = self.open_cells as f64 * self.window_hours();
        if ceiling > 0.0 {
            cell_hours as f64 / ceiling
        } else {
            0.0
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
    // Per order: the latest assignment of it was flagged `expected_late`.
    assigned_late: Vec<bool>,
    overdue_penalty: f64,
    heat: HeatMap,
    grid_width: u32,
}

/// Side of a heat-map block, in cells (10 cells = 500 m at the default cell size).
pub const HEAT_BLOCK: u32 = 10;

/// Cell-hours sensed per block of `HEAT_BLOCK x HEAT_BLOCK` cells (for the coverage heat map),
/// with the block's open cell-hours (its cells open to any agent times the clock hours of the
/// run window), so that a block's value is the share of its open cell-hours sensed.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HeatMap {
    /// Blocks per row.
    pub width: u32,
    /// Block rows.
    pub height: u32,
    /// Cell-hours sensed per block, row-major from the south-west corner.
    pub cell_hours: Vec<u32>,
    /// Cells open to any agent per block.
    pub open_cells: Vec<u32>,
    /// Clock hours the run window touches (a cell counts once per clock hour).
    pub hours: u32,
}

impl HeatMap {
    /// Share of block `b`'s open cell-hours that were sensed (0 for a block with no open cell).
    pub fn share(&self, b: usize) -> f64 {
        let open = u64::from(self.open_cells[b]) * u64::from(self.hours);
        if open == 0 {
            0.0
        } else {
            f64::from(self.cell_hours[b]) / open as f64
        }
    }
}

impl MetricsCollector {
    /// A collector for a run of the simulator whose city is `city` (its couriers, grid, every
    /// order's deadline and its `[sim]` parameters).
    pub fn for_city(city: &crate::City) -> MetricsCollector {
        let deadlines = city.orders.iter().map(|o| o.spec.deadline).collect();
        MetricsCollector::new(city.n_couriers, &city.grid, deadlines, &city.cfg)
    }

    /// A collector for a run with `n_couriers` couriers over `grid`; `deadlines[o]` is each
    /// order's deadline (to split on-time from late deliveries); `cfg` gives the run window
    /// (`duration_min`) and the income metric's `overdue_penalty`.
    pub fn new(
        n_couriers: usize,
        grid: &crate::Grid,
        deadlines: Vec<u32>,
        cfg: &crate::SimConfig,
    ) -> MetricsCollector {
        let n_cells = grid.len();
        let (bw, bh) = (
            grid.width.div_ceil(HEAT_BLOCK),
            grid.height.div_ceil(HEAT_BLOCK),
        );
        let mut open_cells = vec![0u32; (bw * bh) as usize];
        for c in 0..n_cells as crate::CellId {
            if grid.open_to_any(c) {
                let (x, y) = grid.xy(c);
                open_cells[((y as u32 / HEAT_BLOCK) * bw + x as u32 / HEAT_BLOCK) as usize] += 1;
            }
        }
        let (first, end) = (cfg.start_minute, cfg.start_minute + cfg.duration_min.max(1));
        // The ceiling's open cells are the heat blocks' (one pass over the grid, not two).
        let open_total: u64 = open_cells.iter().map(|&n| u64::from(n)).sum();
        MetricsCollector {
            heat: HeatMap {
                width: bw,
                height: bh,
                cell_hours: vec![0; (bw * bh) as usize],
                open_cells,
                hours: (end - 1) / 60 - first / 60 + 1,
            },
            grid_width: grid.width,
            n_couriers: n_couriers as u32,
            run: RunMetrics {
                overdue_penalty: cfg.overdue_penalty,
                window_min: u64::from(cfg.duration_min),
                open_cells: open_total,
                ..RunMetrics::default()
            },
            overdue_penalty: cfg.overdue_penalty,
            hours: Vec::new(),
            cell_hour: vec![0; n_cells],
            cell_hour_rv: vec![0; n_cells],
            cell_ever: vec![false; n_cells],
            assigned_late: vec![false; deadlines.len()],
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
                    overdue_penalty: self.overdue_penalty,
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
                        self.run.courier_revenue += reward;
                    } else {
                        self.run.delivered_by_rvs += 1;
                    }
                    let hm = self.hour(t);
                    hm.orders_delivered += 1;
                    if courier {
                        hm.courier_revenue += reward;
                    } else {
                        hm.delivered_by_rvs += 1;
                    }
                }
                Event::OrderOverdue { t, order, agent } => {
                    let by_courier = agent.is_some_and(|a| self.is_courier(a));
                    let late = u64::from(self.assigned_late[order as usize]);
                    match agent {
                        None => self.run.overdue_unassigned += 1,
                        Some(_) if by_courier => {
                            self.run.overdue_by_couriers += 1;
                            self.run.overdue_by_couriers_assigned_late += late;
                        }
                        Some(_) => {
                            self.run.overdue_by_rvs += 1;
                            self.run.overdue_by_rvs_assigned_late += late;
                        }
                    }
                    self.run.overdue += 1;
                    let hm = self.hour(t);
                    hm.overdue += 1;
                    hm.overdue_by_couriers += u64::from(by_courier);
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
                Event::OrderAssigned {
                    order,
                    expected_late,
                    ..
                } => {
                    self.assigned_late[order as usize] = expected_late;
                    self.run.assigned_late += u64::from(expected_late);
                }
                Event::OrderPickedUp { .. }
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
        let mut m = MetricsCollector::new(2, &grid, vec![5, 5, 5, 5], &crate::SimConfig::default());
        let overdue = |order, agent| Event::OrderOverdue { t: 5, order, agent };
        let assigned = |order, agent, expected_late| Event::OrderAssigned {
            t: 1,
            order,
            agent,
            expected_late,
        };
        m.observe(&[
            assigned(0, 1, true),
            assigned(1, 2, false),
            assigned(3, 3, true),
        ]);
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
        assert_eq!(
            (
                r.assigned_late,
                r.overdue_by_couriers_assigned_late,
                r.overdue_by_rvs_assigned_late
            ),
            (2, 1, 1)
        );
        assert_eq!(m.hours()[0].overdue, 4);
        assert_eq!(m.hours()[0].overdue_by_couriers, 1);
    }

    /// A 2-hour run with one courier (agent 0; agent 1 is a robot): one delivery worth 7 by the
    /// courier in hour 0, and one slot in each hour with 60 couriers on duty, so 60
    /// courier-minutes per hour and 2 courier-hours in all; then `extra`.
    fn two_courier_hours(extra: &[Event], penalty: f64) -> MetricsCollector {
        let grid = crate::Grid::open(4, 4, 50.0);
        let cfg = crate::SimConfig {
            duration_min: 120,
            overdue_penalty: penalty,
            ..Default::default()
        };
        let mut m = MetricsCollector::new(1, &grid, vec![5, 5], &cfg);
        let slot = |t| Event::SlotEnded {
            t,
            couriers_on_duty: 60,
            rv_moves: 0,
            rv_idle: 0,
        };
        m.observe(&[
            Event::OrderDelivered {
                t: 3,
                order: 0,
                agent: 0,
                at: 3,
                delay_min: 0,
                reward: 7.0,
            },
            slot(10),
            slot(70),
        ]);
        m.observe(extra);
        m
    }

    /// A courier-held overdue order lowers the income by exactly penalty / courier-hours and
    /// leaves the revenue alone; a robot-held or unassigned one changes neither.
    #[test]
    fn courier_held_overdue_costs_the_penalty_per_courier_hour() {
        let penalty = 10.0;
        let base = two_courier_hours(&[], penalty);
        let r0 = base.run().clone();
        assert_eq!(r0.courier_minutes, 120);
        assert_eq!(r0.courier_revenue_per_hour(), 7.0 / 2.0);
        assert_eq!(r0.courier_income_per_hour(), r0.courier_revenue_per_hour());
        let late = two_courier_hours(
            &[Event::OrderOverdue {
                t: 65,
                order: 1,
                agent: Some(0),
            }],
            penalty,
        );
        let r1 = late.run();
        assert_eq!(r1.courier_revenue_per_hour(), r0.courier_revenue_per_hour());
        assert_eq!(
            r1.courier_income_per_hour(),
            r0.courier_income_per_hour() - penalty / 2.0
        );
        // Per hour: hour 1 (60 courier-minutes) holds the overdue order, hour 0 does not.
        let (h0, h1) = (&late.hours()[0], &late.hours()[1]);
        assert_eq!((h0.overdue_by_couriers, h1.overdue_by_couriers), (0, 1));
        assert_eq!(h0.courier_income_per_hour(), 7.0);
        assert_eq!(h1.courier_revenue_per_hour(), 0.0);
        assert_eq!(h1.courier_income_per_hour(), -penalty);
        // A robot (agent 1 here: one courier) or nobody holding it costs the couriers nothing.
        for agent in [Some(1), None] {
            let other = two_courier_hours(
                &[Event::OrderOverdue {
                    t: 65,
                    order: 1,
                    agent,
                }],
                penalty,
            );
            assert_eq!(
                other.run().courier_income_per_hour(),
                r0.courier_income_per_hour()
            );
        }
        // Penalty 0 gives the revenue back.
        let free = two_courier_hours(
            &[Event::OrderOverdue {
                t: 65,
                order: 1,
                agent: Some(0),
            }],
            0.0,
        );
        assert_eq!(
            free.run().courier_income_per_hour(),
            free.run().courier_revenue_per_hour()
        );
    }

    /// Overdue per hour is the run's overdue orders over the window's hours; the ceiling share
    /// divides cell-hours by open cells x window hours.
    #[test]
    fn overdue_per_hour_is_overdue_over_window_hours() {
        let grid = crate::Grid::open(4, 4, 50.0);
        let cfg = crate::SimConfig {
            duration_min: 90,
            ..Default::default()
        };
        let mut m = MetricsCollector::new(1, &grid, vec![5; 3], &cfg);
        m.observe(&[
            Event::OrderOverdue {
                t: 5,
                order: 0,
                agent: None,
            },
            Event::OrderOverdue {
                t: 61,
                order: 1,
                agent: Some(0),
            },
            Event::OrderOverdue {
                t: 62,
                order: 2,
                agent: Some(1),
            },
        ]);
        let r = m.run();
        assert_eq!(r.window_min, 90);
        assert_eq!(r.overdue, 3);
        assert_eq!(r.overdue_per_hour(), 3.0 / 1.5);
        assert_eq!(r.open_cells, 16);
        assert_eq!(r.coverage_ceiling_share(), 0.0);
        m.observe(&[
            Event::Sensed {
                t: 1,
                agent: 0,
                cell: 3,
                fresh: true,
            },
            Event::Sensed {
                t: 70,
                agent: 0,
                cell: 3,
                fresh: true,
            },
        ]);
        assert_eq!(m.run().coverage_cells, 2);
        assert_eq!(m.run().coverage_ceiling_share(), 2.0 / (16.0 * 1.5));
        assert_eq!(
            m.run().rv_coverage_ceiling_share(),
            m.run().rv_coverage_cells as f64 / (16.0 * 1.5)
        );
    }
}
