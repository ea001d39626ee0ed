//! Stage 3 of a scenario: hourly weather (`[scenario.weather]`; `urbanhuro_data::weather`): speed
//! factors and robot grounding per hour, for as many days as the run and the scenario span.

use super::Stage;
use crate::config::ExperimentConfig;
use crate::scenario::ScenarioError;
use urbanhuro_data::weather;

/// Adds the weather of `w` to the scenario of `st`.
pub(super) fn add(
    cfg: &ExperimentConfig,
    st: &mut Stage,
    w: &crate::config::scenario::WeatherSourceConfig,
    fail: &dyn Fn(String) -> ScenarioError,
) -> Result<(), ScenarioError> {
    let date = weather::parse_date(&w.date).ok_or_else(|| {
        fail(format!(
            "st.scenario.weather.date: {:?} is not a date YYYY-MM-DD",
            w.date
        ))
    })?;
    let last = st
        .scenario
        .orders
        .iter()
        .map(|o| o.deadline)
        .chain(st.scenario.couriers.iter().map(|c| c.off))
        .chain(std::iter::once(
            cfg.sim.start_minute.saturating_add(cfg.sim.duration_min),
        ))
        .max()
        .unwrap_or(0);
    let days = last.div_ceil(1440).max(1);
    let (series, report) = weather::load_weather(&w.file, date, days, &w.options())
        .map_err(|e| fail(e.to_string()))?;
    st.scenario.environment = series.environment();
    st.inputs.reports.push(report);
    st.inputs.weather = Some(series);
    Ok(())
}
