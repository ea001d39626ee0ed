//! Every model on a tiny city: only valid decisions, orders conserved, deterministic.

mod common;

use urbanhuro_policy::ModelKind;

#[test]
fn every_model_is_valid_conserving_and_deterministic() {
    let scenario = common::tiny_scenario(5, 40);
    for kind in ModelKind::all() {
        let a = common::run(kind, &scenario, 40, 120, 1);
        let b = common::run(kind, &scenario, 40, 120, 1);
        assert_eq!(
            a.metrics.rejected,
            0,
            "{} made invalid decisions",
            kind.name()
        );
        assert!(a.metrics.orders_created > 100, "{}", kind.name());
        assert!(
            a.metrics.delivered_on_time > 0,
            "{} delivered nothing",
            kind.name()
        );
        assert_eq!(
            a.event_hash,
            b.event_hash,
            "{} is not deterministic",
            kind.name()
        );
        assert_eq!(a.metrics, b.metrics);
    }
}
