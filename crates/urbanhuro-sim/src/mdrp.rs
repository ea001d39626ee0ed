//! MDRP rules for couriers: the Meal Delivery Routing Problem of Reyes, Erera, Savelsbergh,
//! Sahasrabudhe and O'Neil (2018), the problem the MDRPLIB instances and their solution evaluator
//! define. Beyond the paper (UrbanHuRo has no such mode); chosen per scenario by
//! [`crate::Scenario::mdrp`] (`[scenario.mdrplib] rules = "mdrp"`).
//!
//! Under these rules a courier, instead of stepping cell by cell on the grid:
//!
//! - **travels point to point** between the instance's own points (its start, restaurants,
//!   diners) in straight lines, `ceil(euclidean metres / meters_per_minute)` minutes per leg;
//! - **carries one bundle at a time**: orders of one restaurant given to it in one slot, or, with
//!   `assignment_update`, also later while it has not picked them up (the MDRP paper's
//!   "assignment update"); it takes its next assignment only once the bundle is delivered, from
//!   the slot after its last drop-off;
//! - **leaves for the restaurant at the assignment minute** and picks up at
//!   `max(arrival + pickup service, latest ready time of the bundle)`, at least one minute after
//!   arriving (the evaluator reads a pickup at the arrival minute as "still travelling");
//! - **drops the orders off** in the sequence with the least summed drop-off minute (every
//!   sequence of up to [`EXACT_SEQUENCE`] orders, ties to the first in assignment order;
//!   nearest-neighbour beyond), each drop-off `max(drop-off service, 1)` minutes after arriving
//!   at the diner, leaving at once for the next diner;
//! - **takes no bundle it would pick up after its off time** (MDRP: no pickup after the shift);
//!   drop-offs may come later;
//! - **senses every cell its straight line crosses**, minute by minute, as couriers on the grid
//!   sense the cells they enter.
//!
//! The instance's service minutes and speed come with the rules (not `[sim]`), so the
//! simulated times are those the evaluator recomputes. Robots are unchanged: they move on the grid
//! under the simulator's rules and may hold orders of several restaurants (an extension the
//! benchmark does not have).

use crate::city::{AgentKind, City, Order};
use crate::events::{AgentIdx, OrderIdx, RejectReason};
use crate::grid::{CellId, Grid};
use serde::{Deserialize, Serialize};

/// Largest bundle whose drop-off sequence is chosen by trying every order (6! = 720 sequences).
pub const EXACT_SEQUENCE: usize = 6;

/// A named point of an instance, in the instance's metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MdrpPoint {
    /// The instance's name (`r1`, `c1`).
    pub name: String,
    /// Metres east.
    pub x: f64,
    /// Metres north.
    pub y: f64,
}

/// An order's MDRP data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MdrpOrder {
    /// The instance's name (`o1`).
    pub name: String,
    /// Index into [`MdrpRules::restaurants`].
    pub restaurant: u32,
    /// Diner (drop-off) metres east.
    pub x: f64,
    /// Diner metres north.
    pub y: f64,
}

/// The MDRP rules of a scenario and the instance's points they need.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MdrpRules {
    /// Courier speed of the travel model.
    pub meters_per_minute: f64,
    /// Minutes at a restaurant (before the pickup).
    pub pickup_service_min: u32,
    /// Minutes at a diner (before the drop-off).
    pub dropoff_service_min: u32,
    /// Whether a courier on its way to a restaurant may be given more orders of it.
    pub assignment_update: bool,
    /// The instance's target click-to-door minutes (for the benchmark's metrics).
    pub target_click_to_door_min: f64,
    /// Pay per delivered order (for the benchmark's courier payment).
    pub pay_per_order: f64,
    /// Guaranteed pay per shift hour (for the benchmark's courier payment).
    pub guaranteed_pay_per_hour: f64,
    /// Restaurants.
    pub restaurants: Vec<MdrpPoint>,
    /// One per [`crate::Scenario::orders`], same order.
    pub orders: Vec<MdrpOrder>,
    /// Courier start points, one per [`crate::Scenario::couriers`], same order.
    pub couriers: Vec<MdrpPoint>,
}

impl MdrpRules {
    /// Rules with courier speed `meters_per_minute` and the service times, target and pay that
    /// every instance of the MDRPLIB benchmark has (4 minutes at a restaurant and at a diner, a
    /// 40-minute click-to-door target, 10 per order and 15 guaranteed per hour), no assignment
    /// updates and no points yet.
    pub fn benchmark(meters_per_minute: f64) -> MdrpRules {
        MdrpRules {
            meters_per_minute,
            pickup_service_min: 4,
            dropoff_service_min: 4,
            assignment_update: false,
            target_click_to_door_min: 40.0,
            pay_per_order: 10.0,
            guaranteed_pay_per_hour: 15.0,
            restaurants: vec![],
            orders: vec![],
            couriers: vec![],
        }
    }

    /// Minutes of a leg: `ceil(euclidean metres / meters_per_minute)`, as the evaluator computes
    /// it (exact for integer metres, which the instances have).
    pub fn travel_min(&self, a: (f64, f64), b: (f64, f64)) -> u32 {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        ((dx * dx + dy * dy).sqrt() / self.meters_per_minute).ceil() as u32
    }

    /// Minutes between the arrival at a diner and the drop-off.
    pub fn dropoff_after_arrival(&self) -> u32 {
        self.dropoff_service_min.max(1)
    }

    /// Checks the rules against a scenario of `orders` orders and `couriers` couriers.
    pub fn validate(&self, orders: usize, couriers: usize) -> Result<(), String> {
        if !(self.meters_per_minute.is_finite() && self.meters_per_minute > 0.0) {
            return Err(format!(
                "meters_per_minute {} is not a positive number",
                self.meters_per_minute
            ));
        }
        if self.orders.len() != orders {
            return Err(format!(
                "{} MDRP orders for {orders} scenario orders",
                self.orders.len()
            ));
        }
        if self.couriers.len() != couriers {
            return Err(format!(
                "{} MDRP couriers for {couriers} scenario couriers",
                self.couriers.len()
            ));
        }
        let finite = |x: f64, y: f64| x.is_finite() && y.is_finite();
        for o in &self.orders {
            if o.restaurant as usize >= self.restaurants.len() {
                return Err(format!("order {}: unknown restaurant", o.name));
            }
            if !finite(o.x, o.y) {
                return Err(format!("order {}: coordinates not finite", o.name));
            }
        }
        for p in self.restaurants.iter().chain(&self.couriers) {
            if !finite(p.x, p.y) {
                return Err(format!("{}: coordinates not finite", p.name));
            }
        }
        Ok(())
    }
}

/// Where a courier stands or last arrived.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    /// Its start point.
    Start,
    /// A restaurant (index into [`MdrpRules::restaurants`]).
    Restaurant(u32),
    /// The diner of an order.
    Diner(OrderIdx),
}

/// One drop-off of a bundle: `(order, arrival at the diner, drop-off minute)`.
pub type Stop = (OrderIdx, u32, u32);

/// The timetable of one bundle, all in minutes of the day.
#[derive(Clone, Debug, PartialEq)]
pub struct BundlePlan {
    /// The bundle's restaurant.
    pub restaurant: u32,
    /// Departure toward the restaurant.
    pub depart: u32,
    /// Arrival at the restaurant.
    pub arrive: u32,
    /// Pickup, and departure toward the first diner.
    pub pickup: u32,
    /// Drop-off sequence: `(order, arrival at the diner, drop-off)`; each drop-off is also the
    /// departure toward the next diner.
    pub stops: Vec<Stop>,
}

impl BundlePlan {
    /// The drop-off minute of `o`, if in the bundle.
    pub fn dropoff_of(&self, o: OrderIdx) -> Option<u32> {
        self.stops.iter().find(|s| s.0 == o).map(|s| s.2)
    }

    /// The last drop-off minute.
    pub fn end(&self) -> u32 {
        self.stops.last().map_or(self.pickup, |s| s.2)
    }
}

/// A courier's bundle in progress.
#[derive(Clone, Debug)]
pub(crate) struct Bundle {
    pub(crate) plan: BundlePlan,
    /// Where it departed from.
    pub(crate) from: Place,
    /// Slot of the latest order added.
    pub(crate) updated_at: u32,
    pub(crate) picked: bool,
    /// Stops delivered so far.
    pub(crate) delivered: usize,
}

/// One courier under MDRP rules.
#[derive(Clone, Debug)]
pub(crate) struct CourierRun {
    pub(crate) place: Place,
    pub(crate) bundle: Option<Bundle>,
}

/// The MDRP state of a run: the rules with orders indexed like `City::orders`, and each
/// courier's bundle.
#[derive(Clone, Debug)]
pub struct MdrpState {
    /// The rules (orders re-indexed to the run's orders).
    pub rules: MdrpRules,
    pub(crate) couriers: Vec<CourierRun>,
}

impl MdrpState {
    /// The state at the start of a run; `kept[i]` is the scenario order index of run order `i`.
    pub(crate) fn new(rules: &MdrpRules, kept: &[usize]) -> MdrpState {
        let mut r = rules.clone();
        r.orders = kept.iter().map(|&i| rules.orders[i].clone()).collect();
        MdrpState {
            couriers: vec![
                CourierRun {
                    place: Place::Start,
                    bundle: None,
                };
                rules.couriers.len()
            ],
            rules: r,
        }
    }

    /// The metres of a place of courier `a`.
    pub fn point(&self, a: AgentIdx, p: Place) -> (f64, f64) {
        match p {
            Place::Start => {
                let c = &self.rules.couriers[a as usize];
                (c.x, c.y)
            }
            Place::Restaurant(r) => {
                let c = &self.rules.restaurants[r as usize];
                (c.x, c.y)
            }
            Place::Diner(o) => {
                let c = &self.rules.orders[o as usize];
                (c.x, c.y)
            }
        }
    }

    /// The restaurant of run order `o`.
    pub fn restaurant_of(&self, o: OrderIdx) -> u32 {
        self.rules.orders[o as usize].restaurant
    }

    /// Where courier `a` stands or last arrived.
    pub fn place(&self, a: AgentIdx) -> Place {
        self.couriers[a as usize].place
    }

    /// Courier `a`'s bundle timetable, if it has one.
    pub fn bundle(&self, a: AgentIdx) -> Option<&BundlePlan> {
        self.couriers[a as usize].bundle.as_ref().map(|b| &b.plan)
    }

    /// The timetable of a bundle of `orders` (one restaurant) for courier `a` leaving `from` at
    /// `depart`.
    pub(crate) fn plan(
        &self,
        city_orders: &[Order],
        a: AgentIdx,
        from: Place,
        depart: u32,
        restaurant: u32,
        orders: &[OrderIdx],
    ) -> BundlePlan {
        let r = &self.rules;
        let rp = self.point(a, Place::Restaurant(restaurant));
        let arrive = depart + r.travel_min(self.point(a, from), rp);
        let ready = orders
            .iter()
            .map(|&o| city_orders[o as usize].spec.ready)
            .max()
            .unwrap_or(0);
        let pickup = (arrive + r.pickup_service_min).max(ready).max(arrive + 1);
        let serve = r.dropoff_after_arrival();
        let stops_of = |seq: &[OrderIdx]| {
            let (mut at, mut t) = (rp, pickup);
            let mut stops = Vec::with_capacity(seq.len());
            for &o in seq {
                let p = self.point(a, Place::Diner(o));
                let arr = t + r.travel_min(at, p);
                t = arr + serve;
                at = p;
                stops.push((o, arr, t));
            }
            stops
        };
        let stops = if orders.len() <= EXACT_SEQUENCE {
            let mut best: Option<(u64, Vec<Stop>)> = None;
            for_each_permutation(orders, |seq| {
                let stops = stops_of(seq);
                let sum: u64 = stops.iter().map(|s| u64::from(s.2)).sum();
                if best.as_ref().is_none_or(|(b, _)| sum < *b) {
                    best = Some((sum, stops));
                }
            });
            best.map(|b| b.1).unwrap_or_default()
        } else {
            let mut left: Vec<OrderIdx> = orders.to_vec();
            let mut seq = Vec::with_capacity(left.len());
            let mut at = rp;
            while !left.is_empty() {
                let (i, _) = left
                    .iter()
                    .enumerate()
                    .map(|(i, &o)| (i, r.travel_min(at, self.point(a, Place::Diner(o)))))
                    .min_by_key(|&(i, m)| (m, i))
                    .expect("non-empty");
                let o = left.remove(i);
                at = self.point(a, Place::Diner(o));
                seq.push(o);
            }
            stops_of(&seq)
        };
        BundlePlan {
            restaurant,
            depart,
            arrive,
            pickup,
            stops,
        }
    }

    /// The courier's position at minute `m` of its bundle (waiting where it stands between legs).
    pub(crate) fn position(&self, a: AgentIdx, b: &Bundle, m: f64) -> (f64, f64) {
        let p = &b.plan;
        let rp = self.point(a, Place::Restaurant(p.restaurant));
        let lerp = |from: (f64, f64), to: (f64, f64), t0: u32, t1: u32| {
            if m <= t0 as f64 {
                from
            } else if m >= t1 as f64 || t1 == t0 {
                to
            } else {
                let f = (m - t0 as f64) / (t1 - t0) as f64;
                (from.0 + f * (to.0 - from.0), from.1 + f * (to.1 - from.1))
            }
        };
        if m <= p.pickup as f64 {
            return lerp(self.point(a, b.from), rp, p.depart, p.arrive);
        }
        let (mut at, mut t) = (rp, p.pickup);
        for &(o, arr, drop) in &p.stops {
            let d = self.point(a, Place::Diner(o));
            if m <= drop as f64 {
                return lerp(at, d, t, arr);
            }
            at = d;
            t = drop;
        }
        at
    }
}

/// Calls `f` on every permutation of `items`, in lexicographic order of positions.
fn for_each_permutation(items: &[OrderIdx], mut f: impl FnMut(&[OrderIdx])) {
    fn rec(
        items: &[OrderIdx],
        used: &mut Vec<bool>,
        seq: &mut Vec<OrderIdx>,
        f: &mut dyn FnMut(&[OrderIdx]),
    ) {
        if seq.len() == items.len() {
            f(seq);
            return;
        }
        for i in 0..items.len() {
            if !used[i] {
                used[i] = true;
                seq.push(items[i]);
                rec(items, used, seq, f);
                seq.pop();
                used[i] = false;
            }
        }
    }
    rec(
        items,
        &mut vec![false; items.len()],
        &mut Vec::with_capacity(items.len()),
        &mut f,
    );
}

/// Calls `f` on every cell the segment `a -> b` (metres) crosses, in order, excluding the cell of
/// `a` (a grid traversal: every cell the line passes through, corners included once).
pub fn for_each_crossed_cell(grid: &Grid, a: (f64, f64), b: (f64, f64), mut f: impl FnMut(CellId)) {
    let to_local = |p: (f64, f64)| {
        (
            (p.0 - grid.origin_x) / grid.cell_m,
            (p.1 - grid.origin_y) / grid.cell_m,
        )
    };
    let (ax, ay) = to_local(a);
    let (bx, by) = to_local(b);
    if !(ax.is_finite() && ay.is_finite() && bx.is_finite() && by.is_finite()) {
        return;
    }
    let (mut x, mut y) = (ax.floor() as i64, ay.floor() as i64);
    let (ex, ey) = (bx.floor() as i64, by.floor() as i64);
    let (dx, dy) = (bx - ax, by - ay);
    let step_x = if dx > 0.0 { 1 } else { -1 };
    let step_y = if dy > 0.0 { 1 } else { -1 };
    // Parameter t in [0, 1] along the segment where the next vertical / horizontal boundary is met.
    let next = |p: f64, d: f64, c: i64| {
        if d > 0.0 {
            ((c + 1) as f64 - p) / d
        } else if d < 0.0 {
            (c as f64 - p) / d
        } else {
            f64::INFINITY
        }
    };
    let mut t_x = next(ax, dx, x);
    let mut t_y = next(ay, dy, y);
    let d_x = if dx != 0.0 {
        1.0 / dx.abs()
    } else {
        f64::INFINITY
    };
    let d_y = if dy != 0.0 {
        1.0 / dy.abs()
    } else {
        f64::INFINITY
    };
    let max_steps = (ex - x).unsigned_abs() + (ey - y).unsigned_abs();
    for _ in 0..max_steps {
        if (x, y) == (ex, ey) {
            break;
        }
        if t_x < t_y {
            x += step_x;
            t_x += d_x;
        } else {
            y += step_y;
            t_y += d_y;
        }
        if let (Ok(cx), Ok(cy)) = (i32::try_from(x), i32::try_from(y)) {
            if let Some(c) = grid.cell(cx, cy) {
                f(c);
            }
        }
    }
}

impl City {
    /// The MDRP state when the scenario runs under MDRP rules.
    pub fn mdrp(&self) -> Option<&MdrpState> {
        self.mdrp.as_ref()
    }

    /// Whether agent `a` is a courier under MDRP rules.
    pub fn is_mdrp_courier(&self, a: AgentIdx) -> bool {
        self.mdrp.is_some() && (a as usize) < self.n_couriers
    }

    /// The bundle courier `a` would have with `extra` added to what it holds (MDRP rules), or why
    /// it may not take them.
    pub fn mdrp_try_bundle(
        &self,
        a: AgentIdx,
        extra: &[OrderIdx],
    ) -> Result<BundlePlan, RejectReason> {
        let st = self.mdrp.as_ref().ok_or(RejectReason::AgentUnavailable)?;
        let ag = self.agent(a);
        if ag.kind != AgentKind::Courier || !ag.on_duty {
            return Err(RejectReason::AgentUnavailable);
        }
        let run = &st.couriers[a as usize];
        let (from, depart, mut orders) = match &run.bundle {
            None => (run.place, self.now, Vec::new()),
            Some(b) => {
                if b.picked || !(st.rules.assignment_update || b.updated_at == self.now) {
                    return Err(RejectReason::AgentUnavailable);
                }
                (b.from, b.plan.depart, ag.orders.clone())
            }
        };
        let Some(&first) = orders.first().or(extra.first()) else {
            return Err(RejectReason::UnknownOrder);
        };
        let restaurant = st.restaurant_of(first);
        if extra.iter().any(|&o| st.restaurant_of(o) != restaurant) {
            return Err(RejectReason::OtherRestaurant);
        }
        orders.extend_from_slice(extra);
        if orders.len() > self.capacity(AgentKind::Courier) as usize {
            return Err(RejectReason::OverCapacity);
        }
        let plan = st.plan(&self.orders, a, from, depart, restaurant, &orders);
        if plan.pickup > ag.shift_off {
            return Err(RejectReason::PickupAfterShift);
        }
        Ok(plan)
    }

    /// MDRP courier: `(cell where it ends, minutes from now)` of what it holds.
    pub(crate) fn mdrp_finish(&self, a: AgentIdx) -> (CellId, f64) {
        let st = self.mdrp.as_ref().expect("MDRP rules");
        match st.bundle(a) {
            Some(p) => {
                let (o, _, end) = *p.stops.last().expect("a bundle has orders");
                (
                    self.order(o).spec.dropoff,
                    end.saturating_sub(self.now) as f64,
                )
            }
            None => (self.agent(a).cell, 0.0),
        }
    }

    /// MDRP courier: minutes from now until it reaches `o`'s diner if given `o` (and `slot`, the
    /// orders given to it earlier in this dispatch); infinite when it may not take them.
    pub fn mdrp_delivery_with(&self, a: AgentIdx, slot: &[OrderIdx], o: OrderIdx) -> f64 {
        let mut extra = slot.to_vec();
        extra.push(o);
        match self.mdrp_try_bundle(a, &extra) {
            Ok(p) => p
                .stops
                .iter()
                .find(|s| s.0 == o)
                .map_or(f64::INFINITY, |s| s.1 as f64 - self.now as f64),
            Err(_) => f64::INFINITY,
        }
    }

    /// Whether agent `a` may take `o` now besides `slot` (orders given to it earlier in the same
    /// dispatch): spare capacity for all of them and, for a courier under MDRP rules, one
    /// restaurant and a pickup inside its shift.
    pub fn can_take_with(&self, a: AgentIdx, slot: &[OrderIdx], o: OrderIdx) -> bool {
        if self.is_mdrp_courier(a) {
            let mut extra = slot.to_vec();
            extra.push(o);
            return self.mdrp_try_bundle(a, &extra).is_ok();
        }
        (slot.len() as u32) < self.spare_capacity(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossed_cells_follow_the_line_and_skip_the_start() {
        let g = Grid::open(10, 10, 50.0);
        let mut seen = Vec::new();
        for_each_crossed_cell(&g, (25.0, 25.0), (225.0, 25.0), |c| seen.push(c));
        assert_eq!(seen, vec![1, 2, 3, 4]);
        seen.clear();
        // A diagonal through cell corners and a shallow slope: every cell is 4-adjacent to the
        // previous one and the last is the end cell.
        for_each_crossed_cell(&g, (10.0, 10.0), (480.0, 130.0), |c| seen.push(c));
        let end = g.cell_of_point(480.0, 130.0).unwrap();
        assert_eq!(*seen.last().unwrap(), end);
        let mut prev = g.cell_of_point(10.0, 10.0).unwrap();
        for &c in &seen {
            let (a, b) = (g.xy(prev), g.xy(c));
            assert_eq!((a.0 - b.0).abs() + (a.1 - b.1).abs(), 1, "{prev} -> {c}");
            prev = c;
        }
        seen.clear();
        for_each_crossed_cell(&g, (10.0, 10.0), (20.0, 40.0), |c| seen.push(c));
        assert!(seen.is_empty());
    }

    #[test]
    fn travel_minutes_are_the_ceiling_of_euclidean_over_speed() {
        let r = MdrpRules::benchmark(320.0);
        assert_eq!(r.travel_min((0.0, 0.0), (640.0, 0.0)), 2);
        assert_eq!(r.travel_min((0.0, 0.0), (641.0, 0.0)), 3);
        assert_eq!(r.travel_min((0.0, 0.0), (300.0, 400.0)), 2);
        assert_eq!(r.travel_min((5.0, 5.0), (5.0, 5.0)), 0);
    }
}
