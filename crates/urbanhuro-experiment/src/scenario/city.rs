//! Stage 1 of a scenario (paper Sec. IV-A.3): the city and its demand from the source
//! `[scenario] kind` names (the synthetic city, or an orders file), with couriers synthesized
//! from `[scenario.couriers]` where the source has none ([`super::couriers`]).

use super::{couriers::synthesize_fleet, ScenarioInputs, Stage};
use crate::config::scenario::{MdrpRuleSet, ScenarioKind};
use crate::config::ExperimentConfig;
use crate::scenario::ScenarioError;
use urbanhuro_data::csv_orders::{self, BoxSpec, CsvOrdersOptions, LoadedOrders};
use urbanhuro_data::eleme::{self, ElemeOptions};
use urbanhuro_data::mdrplib::{self, MdrpOptions};
use urbanhuro_sim::Scenario;

fn box_spec(
    margin_m: f64,
    bbox_m: Option<[f64; 4]>,
    bbox_deg: Option<[f64; 4]>,
) -> Result<BoxSpec, String> {
    match (bbox_m, bbox_deg) {
        (Some(_), Some(_)) => Err("give `bbox_m` or `bbox_deg`, not both".into()),
        (Some([min_x, min_y, max_x, max_y]), None) => {
            Ok(BoxSpec::metres(min_x, min_y, max_x, max_y))
        }
        (None, Some([south, west, north, east])) => Ok(BoxSpec::Degrees {
            south,
            west,
            north,
            east,
        }),
        (None, None) => Ok(BoxSpec::FromData { margin_m }),
    }
}

/// The scenario of a loaded orders file, keeping the file (as its load report names it) and
/// each order's line in it in `source` for the road snapping's report.
fn orders_scenario(
    mut l: LoadedOrders,
    name: String,
    source: &mut Option<(std::path::PathBuf, Vec<u64>)>,
) -> Scenario {
    let file = std::path::PathBuf::from(&l.orders_report.file);
    *source = Some((file, std::mem::take(&mut l.order_lines)));
    l.into_scenario(name)
}

/// The scenario of `cfg`'s source for one seed with `rvs` robot start cells, and what loading
/// it did.
pub(super) fn load(cfg: &ExperimentConfig, seed: u64, rvs: usize) -> Result<Stage, ScenarioError> {
    let fail = |message: String| ScenarioError { seed, message };
    let sc = &cfg.scenario;
    let cell_m = sc.cell_m;
    let mut inputs = ScenarioInputs::default();
    let mut projection = None;
    let mut own_starts = false;
    let mut has_ready = false;
    let mut order_source = None;
    let missing = |k: &str| {
        fail(format!(
            "`scenario.kind = \"{k}\"` needs a `[scenario.{k}]` section"
        ))
    };
    let scenario = match sc.kind {
        ScenarioKind::Synthetic => {
            own_starts = true;
            urbanhuro_data::synthetic::generate(&sc.synthetic, &sc.couriers, cell_m, seed, rvs)
                .map_err(|e| fail(e.to_string()))?
        }
        ScenarioKind::Csv => {
            let c = sc.csv.as_ref().ok_or_else(|| missing("csv"))?;
            let opts = CsvOrdersOptions {
                cell_m,
                bbox: box_spec(c.margin_m, c.bbox_m, c.bbox_deg)
                    .map_err(|m| fail(format!("scenario.csv: {m}")))?,
                allow_extra_columns: c.allow_extra_columns,
                ..CsvOrdersOptions::default()
            };
            let l = csv_orders::load_orders_csv(&c.orders, c.couriers.as_deref(), &opts)
                .map_err(|e| fail(e.to_string()))?;
            projection = l.projection;
            inputs.reports.extend(l.reports().into_iter().cloned());
            let has_couriers = l.couriers.is_some();
            has_ready = l.has_ready_times;
            let mut s =
                orders_scenario(l, format!("csv({})", c.orders.display()), &mut order_source);
            if !has_couriers {
                synthesize_fleet(&mut s, &sc.couriers, seed, &mut inputs.notes);
            }
            s
        }
        ScenarioKind::Eleme => {
            let c = sc.eleme.as_ref().ok_or_else(|| missing("eleme"))?;
            let opts = ElemeOptions {
                cell_m,
                bbox: box_spec(c.margin_m, None, c.bbox_deg)
                    .map_err(|m| fail(format!("scenario.eleme: {m}")))?,
                allow_extra_columns: c.allow_extra_columns,
                fee_outlier_factor: c.fee_outlier_factor,
                min_promised_s: c.min_promised_s,
                max_promised_s: c.max_promised_s,
                max_radius_m: c.max_radius_m,
                max_trip_m: c.max_trip_m,
                ..ElemeOptions::default()
            };
            let l = eleme::load_eleme(&c.orders, &opts).map_err(|e| fail(e.to_string()))?;
            projection = l.projection;
            if let Some(d) = l.reference_date {
                inputs
                    .notes
                    .push(format!("minute 0 of the orders is midnight of {d}"));
            }
            inputs.reports.push(l.orders_report.clone());
            let mut s = orders_scenario(
                l,
                format!("eleme({})", c.orders.display()),
                &mut order_source,
            );
            synthesize_fleet(&mut s, &sc.couriers, seed, &mut inputs.notes);
            s
        }
        ScenarioKind::Mdrplib => {
            let c = sc.mdrplib.as_ref().ok_or_else(|| missing("mdrplib"))?;
            let opts = MdrpOptions {
                cell_m,
                bbox: box_spec(c.margin_m, c.bbox_m, None)
                    .map_err(|m| fail(format!("scenario.mdrplib: {m}")))?,
                fee: c.fee,
                assignment_update: c.assignment_update,
                ..MdrpOptions::default()
            };
            let l = mdrplib::load_mdrplib(&c.instance, &opts).map_err(|e| fail(e.to_string()))?;
            inputs.reports.extend(l.reports().into_iter().cloned());
            inputs
                .notes
                .extend(l.characteristics_mismatches.iter().cloned());
            inputs
                .notes
                .push(format!("instance parameters: {:?}", l.parameters));
            if c.use_instance_parameters {
                inputs.sim_overrides.merge(&l.overrides);
            }
            has_ready = l.loaded.has_ready_times;
            let mut s = orders_scenario(
                l.loaded,
                format!("mdrplib({})", c.instance.display()),
                &mut order_source,
            );
            if c.rules == MdrpRuleSet::Mdrp {
                inputs.notes.push(format!(
                    "MDRP rules: couriers travel ceil(euclidean / {} m/min) between the                      instance's points, one bundle of one restaurant at a time{}",
                    l.mdrp.meters_per_minute,
                    if c.assignment_update {
                        ", with assignment updates"
                    } else {
                        ""
                    }
                ));
                s.mdrp = Some(l.mdrp);
            }
            s
        }
    };

    Ok(Stage {
        scenario,
        inputs,
        projection,
        own_starts,
        has_ready,
        order_source,
    })
}
