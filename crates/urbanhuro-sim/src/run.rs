//! Running a model from the first slot to the last: metrics from events, the event digest, and
//! the order-conservation check (every order of the run is delivered on time, late, cancelled, or
//! still pending/in transit, and the event counts agree with the simulator's state).

use crate::events::EventHasher;
use crate::metrics::{HeatMap, HourMetrics, MetricsCollector, RunMetrics};
use crate::policy::Model;
use crate::sim::{OrderCounts, Simulator, SlotTiming};

/// What a finished run produced.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct RunOutcome {
    /// Whole-run metrics (from events).
    pub metrics: RunMetrics,
    /// Per-hour metrics (from events).
    pub hours: Vec<HourMetrics>,
    /// xxh3 digest of the event stream.
    pub event_hash: u64,
    /// Number of events.
    pub events: u64,
    /// Order accounting from the simulator state.
    pub counts: OrderCounts,
    /// Per-slot wall times.
    pub timings: Vec<SlotTiming>,
    /// Cell-hours sensed per block of the city.
    pub heat: HeatMap,
}

/// Orders were lost or double counted: a bug, reported as an error, never a warning.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("order conservation violated: state {state:?}, events {events:?}")]
pub struct ConservationError {
    /// Counts from the simulator state.
    pub state: OrderCounts,
    /// Counts from the event stream.
    pub events: OrderCounts,
}

/// Runs every remaining slot; `on_slot` sees the simulator after each slot (progress bars, logs).
pub fn run_to_end(
    sim: &mut Simulator,
    model: &mut Model,
    on_slot: impl FnMut(&Simulator, &SlotTiming),
) -> Result<RunOutcome, ConservationError> {
    run_until(sim, model, on_slot, || false).map(|o| o.expect("never stopped"))
}

/// [`run_to_end`] that gives up before a slot when `stop` says so (`Ok(None)`: an abandoned
/// run, with no outcome and no conservation check).
pub fn run_until(
    sim: &mut Simulator,
    model: &mut Model,
    mut on_slot: impl FnMut(&Simulator, &SlotTiming),
    mut stop: impl FnMut() -> bool,
) -> Result<Option<RunOutcome>, ConservationError> {
    let mut metrics = MetricsCollector::for_city(sim.city());
    let mut hasher = EventHasher::default();
    let mut timings = Vec::with_capacity((sim.end() - sim.city().now) as usize);
    while !sim.is_done() {
        if stop() {
            return Ok(None);
        }
        let timing = sim.step(model);
        metrics.observe(sim.events());
        hasher.update(sim.events());
        on_slot(sim, &timing);
        timings.push(timing);
    }
    let counts = sim.order_counts();
    let m = metrics.run();
    check_conservation(counts, m)?;
    Ok(Some(RunOutcome {
        metrics: m.clone(),
        hours: metrics.hours().to_vec(),
        event_hash: hasher.digest(),
        events: hasher.count(),
        counts,
        timings,
        heat: metrics.heat().clone(),
    }))
}

/// The order-conservation check of a finished run (or training episode): the simulator's
/// `counts` add up and agree with the counts `metrics` took from the event stream.
pub fn check_conservation(counts: OrderCounts, m: &RunMetrics) -> Result<(), ConservationError> {
    let from_events = OrderCounts {
        total: m.orders_created,
        delivered_on_time: m.delivered_on_time,
        delivered_late: m.delivered_late,
        cancelled: m.cancelled,
        pending_at_end: m.pending_at_end(),
    };
    let sums =
        counts.delivered_on_time + counts.delivered_late + counts.cancelled + counts.pending_at_end;
    if from_events != counts || sums != counts.total {
        return Err(ConservationError {
            state: counts,
            events: from_events,
        });
    }
    Ok(())
}
