//! Events: everything that happens in a run (the MATSim discipline: metrics and scores are
//! computed from events only). The simulator appends the events of one slot to a buffer and hands
//! them to observers; [`EventHasher`] folds them into a stable 64-bit digest for determinism checks.

use crate::grid::CellId;
use serde::{Deserialize, Serialize};

/// Index of an order in the run (position in the scenario's sorted order list, restricted to the run).
pub type OrderIdx = u32;
/// Index of an agent in the run: couriers first, then robots.
pub type AgentIdx = u32;

/// Why a decision of a policy was not applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum RejectReason {
    /// The order index does not exist.
    UnknownOrder,
    /// The agent index does not exist.
    UnknownAgent,
    /// The order is not pending (already assigned, delivered, cancelled, or not created yet).
    OrderNotPending,
    /// The agent is off duty or grounded.
    AgentUnavailable,
    /// The agent has no spare capacity.
    OverCapacity,
    /// The move leaves the grid or enters a cell closed to robots.
    BlockedMove,
    /// The move would make an order of this robot miss its deadline.
    UnsafeMove,
    /// A move was returned for an agent that is not a robot awaiting a move.
    NotAMover,
    /// MDRP rules: the courier's bundle is of another restaurant.
    OtherRestaurant,
    /// MDRP rules: the courier would pick the bundle up after its off time.
    PickupAfterShift,
}

/// One thing that happened, stamped with its slot `t` (minute).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Event {
    /// An order became known and pending.
    OrderCreated { t: u32, order: OrderIdx },
    /// The dispatch layer assigned an order to an agent. `expected_late`: the agent's plan, just
    /// after the assignment, hands the order over after its deadline ([`crate::City::plan_late_for`]),
    /// i.e. the order was given out already late by the plan (a diagnosis: it derives from the
    /// state the rest of the stream fixes, so [`EventHasher`] leaves it out and digests stay
    /// comparable with those of earlier builds).
    OrderAssigned {
        t: u32,
        order: OrderIdx,
        agent: AgentIdx,
        expected_late: bool,
    },
    /// The agent picked the order up.
    OrderPickedUp {
        t: u32,
        order: OrderIdx,
        agent: AgentIdx,
    },
    /// The agent handed the order over; `at` = handover minute, `reward` = Eq. (1).
    OrderDelivered {
        t: u32,
        order: OrderIdx,
        agent: AgentIdx,
        at: u32,
        delay_min: u32,
        reward: f64,
    },
    /// The order's deadline passed while it was undelivered (an overdue order).
    OrderOverdue {
        t: u32,
        order: OrderIdx,
        agent: Option<AgentIdx>,
    },
    /// The order stayed unassigned `max_wait` minutes past its deadline and was cancelled.
    OrderCancelled { t: u32, order: OrderIdx },
    /// An agent sensed a cell; `fresh` = nobody had sensed it within the sensing memory.
    Sensed {
        t: u32,
        agent: AgentIdx,
        cell: CellId,
        fresh: bool,
    },
    /// A courier's shift began.
    ShiftStarted { t: u32, agent: AgentIdx },
    /// A courier's shift ended (orders in hand are still delivered).
    ShiftEnded { t: u32, agent: AgentIdx },
    /// A decision was rejected.
    Rejected {
        t: u32,
        agent: Option<AgentIdx>,
        order: Option<OrderIdx>,
        reason: RejectReason,
    },
    /// End of a slot: on-duty couriers, robot moves made, robot move opportunities left unused.
    SlotEnded {
        t: u32,
        couriers_on_duty: u32,
        rv_moves: u32,
        rv_idle: u32,
    },
}

impl Event {
    /// The slot of the event.
    pub fn t(&self) -> u32 {
        match *self {
            Event::OrderCreated { t, .. }
            | Event::OrderAssigned { t, .. }
            | Event::OrderPickedUp { t, .. }
            | Event::OrderDelivered { t, .. }
            | Event::OrderOverdue { t, .. }
            | Event::OrderCancelled { t, .. }
            | Event::Sensed { t, .. }
            | Event::ShiftStarted { t, .. }
            | Event::ShiftEnded { t, .. }
            | Event::Rejected { t, .. }
            | Event::SlotEnded { t, .. } => t,
        }
    }
}

/// A stable digest of an event stream: xxh3-64 over a fixed little-endian encoding of each event,
/// so it does not depend on memory layout, compiler or platform.
pub struct EventHasher {
    h: xxhash_rust::xxh3::Xxh3,
    count: u64,
}

impl Default for EventHasher {
    fn default() -> Self {
        EventHasher {
            h: xxhash_rust::xxh3::Xxh3::new(),
            count: 0,
        }
    }
}

impl EventHasher {
    /// Adds events to the digest.
    pub fn update(&mut self, events: &[Event]) {
        let mut buf = [0u8; 40];
        for e in events {
            let n = encode(e, &mut buf);
            self.h.update(&buf[..n]);
        }
        self.count += events.len() as u64;
    }

    /// The digest so far.
    pub fn digest(&self) -> u64 {
        self.h.digest()
    }

    /// Number of events hashed.
    pub fn count(&self) -> u64 {
        self.count
    }
}

fn encode(e: &Event, b: &mut [u8; 40]) -> usize {
    let mut n = 0usize;
    let mut put = |bytes: &[u8]| {
        b[n..n + bytes.len()].copy_from_slice(bytes);
        n += bytes.len();
    };
    let opt = |o: Option<u32>| o.map_or(u32::MAX, |v| v);
    match *e {
        Event::OrderCreated { t, order } => {
            put(&[0]);
            put(&t.to_le_bytes());
            put(&order.to_le_bytes());
        }
        Event::OrderAssigned {
            t, order, agent, ..
        } => {
            put(&[1]);
            put(&t.to_le_bytes());
            put(&order.to_le_bytes());
            put(&agent.to_le_bytes());
        }
        Event::OrderPickedUp { t, order, agent } => {
            put(&[2]);
            put(&t.to_le_bytes());
            put(&order.to_le_bytes());
            put(&agent.to_le_bytes());
        }
        Event::OrderDelivered {
            t,
            order,
            agent,
            at,
            delay_min,
            reward,
        } => {
            put(&[3]);
            put(&t.to_le_bytes());
            put(&order.to_le_bytes());
            put(&agent.to_le_bytes());
            put(&at.to_le_bytes());
            put(&delay_min.to_le_bytes());
            put(&reward.to_bits().to_le_bytes());
        }
        Event::OrderOverdue { t, order, agent } => {
            put(&[4]);
            put(&t.to_le_bytes());
            put(&order.to_le_bytes());
            put(&opt(agent).to_le_bytes());
        }
        Event::OrderCancelled { t, order } => {
            put(&[5]);
            put(&t.to_le_bytes());
            put(&order.to_le_bytes());
        }
        Event::Sensed {
            t,
            agent,
            cell,
            fresh,
        } => {
            put(&[6, fresh as u8]);
            put(&t.to_le_bytes());
            put(&agent.to_le_bytes());
            put(&cell.to_le_bytes());
        }
        Event::ShiftStarted { t, agent } => {
            put(&[7]);
            put(&t.to_le_bytes());
            put(&agent.to_le_bytes());
        }
        Event::ShiftEnded { t, agent } => {
            put(&[8]);
            put(&t.to_le_bytes());
            put(&agent.to_le_bytes());
        }
        Event::Rejected {
            t,
            agent,
            order,
            reason,
        } => {
            put(&[9, reason as u8]);
            put(&t.to_le_bytes());
            put(&opt(agent).to_le_bytes());
            put(&opt(order).to_le_bytes());
        }
        Event::SlotEnded {
            t,
            couriers_on_duty,
            rv_moves,
            rv_idle,
        } => {
            put(&[10]);
            put(&t.to_le_bytes());
            put(&couriers_on_duty.to_le_bytes());
            put(&rv_moves.to_le_bytes());
            put(&rv_idle.to_le_bytes());
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_depends_on_content_and_order() {
        let a = Event::OrderCreated { t: 1, order: 2 };
        let b = Event::OrderCreated { t: 1, order: 3 };
        let mut h1 = EventHasher::default();
        h1.update(&[a, b]);
        let mut h2 = EventHasher::default();
        h2.update(&[b, a]);
        let mut h3 = EventHasher::default();
        h3.update(&[a, b]);
        assert_ne!(h1.digest(), h2.digest());
        assert_eq!(h1.digest(), h3.digest());
        assert_eq!(h1.count(), 2);
    }
}
