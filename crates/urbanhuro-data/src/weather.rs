//! Hourly weather (paper Sec. III-A, "Environment": weather affects travel speed and
//! accessibility), from a CSV file in the format of `shared/data/README.md` (UCI "PM2.5 Data of
//! Five Chinese Cities", Shanghai), for a calendar day chosen by the scenario.
//!
//! # File format
//!
//! Comma-separated with a header; the loader uses the columns `year`, `month`, `day`, `hour`
//! (local time, 0..23) and `precipitation` (mm in the hour) and ignores the others of the format
//! (`No`, `season`, `PM_US Post`, `DEWP`, `HUMI`, `PRES`, `TEMP`, `cbwd`, `Iws`, `Iprec`); any
//! other column is listed in the report as ignored. Structural faults (missing column, wrong
//! number of fields, a year/month/day/hour that is not an integer, a precipitation that is neither
//! a number nor `NA`/empty, bytes that are not UTF-8) stop the load with file, line and column.
//!
//! # The series
//!
//! The scenario's minute 0 is midnight of [`WeatherOptions`]'s date; hour `h` of the series covers
//! minutes `[60 h, 60 h + 60)` and is the file's row for that date plus `h` hours. The series has
//! `24 * days` hours.
//!
//! # Classes and factors
//!
//! | class | precipitation `p` (mm/h) | speed factor (couriers and robots) | robots |
//! |---|---|---|---|
//! | dry | `p < rain_mm_per_h` (default 0.1) | 1.0 | move |
//! | rain | `rain_mm_per_h <= p < heavy_mm_per_h` (default 8, the CMA hourly heavy-rain threshold) | `rain_speed_factor` (default 0.85) | move |
//! | heavy rain | `p >= heavy_mm_per_h` | `heavy_speed_factor` (default 0.7) | grounded when `ground_rvs_in_heavy_rain` (default true) |
//!
//! The factors are documented assumptions (e-bikes and sidewalk robots slow down in rain; robots
//! are not run in heavy rain), not values fitted to a data set.
//!
//! # Rules (counted in the report)
//!
//! | key | policy |
//! |---|---|
//! | `rejected.invalid_time` | month, day or hour out of range (e.g. 2014-02-30, hour 24): not used |
//! | `rejected.not_in_window` | the row's hour is outside the scenario's days: not used (the file covers years; a scenario uses some days) |
//! | `rejected.duplicate_hour` | a second row for an hour already taken: not used (the first row is kept) |
//! | `repaired.na_precipitation` | precipitation `NA` or empty: filled with the last known value before it in time (forward fill; the previous hour's weather is the best guess of this one), or with the first known value after it when none is before, or 0 when the file has none |
//! | `repaired.invalid_precipitation` | precipitation negative, NaN or infinite: filled like `NA` |
//!
//! Hours of the window with no row at all are filled the same way and counted in
//! [`WeatherSeries::missing_hours`] (they are not rows, so not in the report).

use crate::report::{LoadError, LoadErrorKind, LoadReport};
use crate::table::{Columns, Reader};
pub use crate::time::parse_date;
use crate::time::CivilDate;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use urbanhuro_sim::Environment;

/// Rule names of this loader.
pub mod rules {
    /// Month, day or hour out of range.
    pub const INVALID_TIME: &str = "invalid_time";
    /// Row outside the scenario's days.
    pub const NOT_IN_WINDOW: &str = "not_in_window";
    /// Second row for an hour.
    pub const DUPLICATE_HOUR: &str = "duplicate_hour";
    /// `NA` precipitation filled.
    pub const NA_PRECIPITATION: &str = "na_precipitation";
    /// Negative or non-finite precipitation filled.
    pub const INVALID_PRECIPITATION: &str = "invalid_precipitation";
}

/// Thresholds and factors (see the module doc).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WeatherOptions {
    /// Precipitation (mm/h) from which an hour is rainy.
    pub rain_mm_per_h: f64,
    /// Precipitation (mm/h) from which an hour is heavy rain.
    pub heavy_mm_per_h: f64,
    /// Speed multiplier in rain.
    pub rain_speed_factor: f64,
    /// Speed multiplier in heavy rain.
    pub heavy_speed_factor: f64,
    /// Whether robots are grounded in heavy rain.
    pub ground_rvs_in_heavy_rain: bool,
}

impl Default for WeatherOptions {
    fn default() -> Self {
        WeatherOptions {
            rain_mm_per_h: 0.1,
            heavy_mm_per_h: 8.0,
            rain_speed_factor: 0.85,
            heavy_speed_factor: 0.7,
            ground_rvs_in_heavy_rain: true,
        }
    }
}

impl WeatherOptions {
    /// Rejects thresholds and factors no run can use; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.rain_mm_per_h.is_finite() && self.rain_mm_per_h > 0.0) {
            return Err(("rain_mm_per_h", "must be a positive number".into()));
        }
        if !(self.heavy_mm_per_h.is_finite() && self.heavy_mm_per_h >= self.rain_mm_per_h) {
            return Err(("heavy_mm_per_h", "must be a number >= rain_mm_per_h".into()));
        }
        for (k, v) in [
            ("rain_speed_factor", self.rain_speed_factor),
            ("heavy_speed_factor", self.heavy_speed_factor),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                return Err((k, "must be in (0, 1]".into()));
            }
        }
        Ok(())
    }
}

/// Weather class of an hour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeatherClass {
    /// No (or negligible) precipitation.
    Dry,
    /// Rain.
    Rain,
    /// Heavy rain.
    HeavyRain,
}

impl WeatherClass {
    /// Name used in `weather.csv`.
    pub fn name(self) -> &'static str {
        match self {
            WeatherClass::Dry => "dry",
            WeatherClass::Rain => "rain",
            WeatherClass::HeavyRain => "heavy_rain",
        }
    }
}

/// One hour of the series.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WeatherHour {
    /// Hour since the scenario's minute 0.
    pub hour: u32,
    /// Calendar date of the hour.
    pub date: CivilDate,
    /// Hour of the day, 0..23.
    pub hour_of_day: u32,
    /// Precipitation used, mm in the hour.
    pub precipitation_mm: f64,
    /// Whether the value was filled (NA, invalid or missing row).
    pub filled: bool,
    /// Class.
    pub class: WeatherClass,
    /// Speed multiplier.
    pub speed_factor: f64,
    /// Whether robots are grounded.
    pub rv_grounded: bool,
}

/// The hourly series used by a scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WeatherSeries {
    /// Date of minute 0.
    pub date: CivilDate,
    /// One entry per hour, from hour 0.
    pub hours: Vec<WeatherHour>,
    /// Hours of the window that had no row in the file (filled).
    pub missing_hours: u32,
}

impl WeatherSeries {
    /// The simulator's hourly environment.
    pub fn environment(&self) -> Environment {
        Environment {
            speed_factor_by_hour: self.hours.iter().map(|h| h.speed_factor).collect(),
            rv_grounded_by_hour: self.hours.iter().map(|h| h.rv_grounded).collect(),
        }
    }

    /// The series as CSV (`hour,date,hour_of_day,precipitation_mm,filled,class,speed_factor,
    /// rv_grounded`), written beside the results.
    pub fn to_csv(&self) -> String {
        let mut s = String::from(
            "hour,date,hour_of_day,precipitation_mm,filled,class,speed_factor,rv_grounded\n",
        );
        for h in &self.hours {
            s.push_str(&format!(
                "{},{},{},{},{},{},{},{}\n",
                h.hour,
                h.date,
                h.hour_of_day,
                h.precipitation_mm,
                h.filled,
                h.class.name(),
                h.speed_factor,
                h.rv_grounded
            ));
        }
        s
    }

    /// Hours per class: (dry, rain, heavy rain).
    pub fn class_counts(&self) -> (usize, usize, usize) {
        let n = |c| self.hours.iter().filter(|h| h.class == c).count();
        (
            n(WeatherClass::Dry),
            n(WeatherClass::Rain),
            n(WeatherClass::HeavyRain),
        )
    }
}

const COLUMNS: &[&str] = &[
    "no",
    "year",
    "month",
    "day",
    "hour",
    "season",
    "pm_us post",
    "dewp",
    "humi",
    "pres",
    "temp",
    "cbwd",
    "iws",
    "precipitation",
    "iprec",
];

/// Loads the series of `days` days from `date` (see the module doc).
pub fn load_weather(
    path: &Path,
    date: CivilDate,
    days: u32,
    opts: &WeatherOptions,
) -> Result<(WeatherSeries, LoadReport), LoadError> {
    let bytes =
        std::fs::read(path).map_err(|e| LoadError::new(LoadErrorKind::Io, path, e.to_string()))?;
    load_weather_bytes(path, &bytes, date, days, opts)
}

/// Like [`load_weather`], from bytes in memory (`file` names the input in errors and reports).
pub fn load_weather_bytes(
    file: &Path,
    data: &[u8],
    date: CivilDate,
    days: u32,
    opts: &WeatherOptions,
) -> Result<(WeatherSeries, LoadReport), LoadError> {
    opts.validate().map_err(|(k, m)| {
        LoadError::new(
            LoadErrorKind::Config,
            file,
            format!("weather option `{k}` {m}"),
        )
    })?;
    if days == 0 || days > 3660 {
        return Err(LoadError::new(
            LoadErrorKind::Config,
            file,
            format!("the weather window must be 1..=3660 days, got {days}"),
        ));
    }
    let (rows, mut report) = read_rows(file, data)?;
    let start_hour = date.days_since_epoch() * 24;
    let end_hour = start_hour + i64::from(days) * 24;

    // Accept: known values by absolute hour (first row of an hour wins), for filling.
    let mut known: BTreeMap<i64, f64> = BTreeMap::new();
    for r in &rows {
        if let Some(v) = r.value {
            known.entry(r.abs).or_insert(v);
        }
    }
    let fill = |abs: i64| -> f64 {
        known
            .range(..abs)
            .next_back()
            .or_else(|| known.range(abs..).next())
            .map_or(0.0, |(_, &v)| v)
    };

    let n = (end_hour - start_hour) as usize;
    let mut slot: Vec<Option<(f64, bool)>> = vec![None; n];
    for r in &rows {
        if r.abs < start_hour || r.abs >= end_hour {
            report.reject_at(rules::NOT_IN_WINDOW, r.line);
            continue;
        }
        let i = (r.abs - start_hour) as usize;
        if slot[i].is_some() {
            report.reject_at(rules::DUPLICATE_HOUR, r.line);
            continue;
        }
        let v = match r.value {
            Some(v) => (v, false),
            None => {
                let rule = if r.invalid {
                    rules::INVALID_PRECIPITATION
                } else {
                    rules::NA_PRECIPITATION
                };
                report.repair_at(rule, r.line);
                (fill(r.abs), true)
            }
        };
        slot[i] = Some(v);
        report.rows_accepted += 1;
    }
    let mut missing = 0;
    let hours = slot
        .into_iter()
        .enumerate()
        .map(|(i, s)| {
            let abs = start_hour + i as i64;
            let (p, filled) = s.unwrap_or_else(|| {
                missing += 1;
                (fill(abs), true)
            });
            let class = if p >= opts.heavy_mm_per_h {
                WeatherClass::HeavyRain
            } else if p >= opts.rain_mm_per_h {
                WeatherClass::Rain
            } else {
                WeatherClass::Dry
            };
            let (speed_factor, rv_grounded) = match class {
                WeatherClass::Dry => (1.0, false),
                WeatherClass::Rain => (opts.rain_speed_factor, false),
                WeatherClass::HeavyRain => (opts.heavy_speed_factor, opts.ground_rvs_in_heavy_rain),
            };
            WeatherHour {
                hour: i as u32,
                date: CivilDate::from_days_since_epoch(abs.div_euclid(24)),
                hour_of_day: abs.rem_euclid(24) as u32,
                precipitation_mm: p,
                filled,
                class,
                speed_factor,
                rv_grounded,
            }
        })
        .collect();
    Ok((
        WeatherSeries {
            date,
            hours,
            missing_hours: missing,
        },
        report,
    ))
}

/// A row that passed the per-row rules: its absolute hour (since 1970-01-01), precipitation if
/// known, whether the value was invalid, line.
struct Row {
    abs: i64,
    value: Option<f64>,
    invalid: bool,
    line: u64,
}

/// Reads the rows and applies the per-row rule (a real date and hour).
fn read_rows(file: &Path, data: &[u8]) -> Result<(Vec<Row>, LoadReport), LoadError> {
    let mut report = LoadReport::new(file);
    let mut recs = Reader::new(file, data);
    let header = recs.header(COLUMNS, true, &mut report)?;
    let columns = Columns {
        file,
        header: &header,
    };
    let col = |name: &str| columns.require(name);
    let (cy, cm, cd, ch, cp) = (
        col("year")?,
        col("month")?,
        col("day")?,
        col("hour")?,
        col("precipitation")?,
    );
    let mut rows: Vec<Row> = Vec::new();
    while let Some(line) = recs.next()? {
        let f = recs.fields(line, Some(&header))?;
        report.rows_read += 1;
        let int = |c: usize| -> Result<i64, LoadError> {
            let v = columns.get(&f, c);
            v.parse::<i64>()
                .map_err(|_| columns.unparsable(line, c, v, "an integer"))
        };
        let (y, m, d, h) = (int(cy)?, int(cm)?, int(cd)?, int(ch)?);
        let pv = f.get(cp).copied().unwrap_or("");
        let (value, invalid) = if pv.is_empty() || pv.eq_ignore_ascii_case("na") {
            (None, false)
        } else {
            match pv.parse::<f64>() {
                Ok(v) if v.is_finite() && v >= 0.0 => (Some(v), false),
                Ok(_) => (None, true),
                Err(_) => {
                    return Err(columns.unparsable(
                        line,
                        cp,
                        pv,
                        "a precipitation (a number or NA)",
                    ))
                }
            }
        };
        let date_ok = u32::try_from(m)
            .ok()
            .zip(u32::try_from(d).ok())
            .and_then(|(m, d)| {
                if (1..=9999).contains(&y) {
                    CivilDate::new(y, m, d)
                } else {
                    None
                }
            });
        let Some(day) = date_ok.filter(|_| (0..24).contains(&h)) else {
            report.reject_at(rules::INVALID_TIME, line);
            continue;
        };
        rows.push(Row {
            abs: day.days_since_epoch() * 24 + h,
            value,
            invalid,
            line,
        });
    }

    Ok((rows, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: &str = "No,year,month,day,hour,season,PM_US Post,DEWP,HUMI,PRES,TEMP,cbwd,Iws,precipitation,Iprec\n";

    fn row(no: u32, y: i32, m: u32, d: u32, h: u32, p: &str) -> String {
        format!("{no},{y},{m},{d},{h},1,NA,1,50,1000,20,NE,3,{p},0\n")
    }

    fn day(date: &str) -> CivilDate {
        parse_date(date).unwrap()
    }

    /// `s` loaded for `days` days from 2013-07-08 with the default options.
    fn load_days(s: &str, days: u32) -> (WeatherSeries, LoadReport) {
        let d = day("2013-07-08");
        load_weather_bytes(
            Path::new("w.csv"),
            s.as_bytes(),
            d,
            days,
            &WeatherOptions::default(),
        )
        .unwrap()
    }

    #[test]
    fn classes_factors_and_fill() {
        let mut s = H.to_string();
        s += &row(1, 2013, 7, 7, 23, "0.5");
        let values = ["0", "NA", "0.3", "9.5", "-1", "NA"];
        for (h, v) in values.iter().enumerate() {
            s += &row(2 + h as u32, 2013, 7, 8, h as u32, v);
        }
        s += &row(9, 2013, 7, 8, 6, "0.2"); // hour 6
        s += &row(10, 2013, 7, 8, 6, "5"); // duplicate of hour 6
        s += &row(11, 2013, 2, 30, 0, "0"); // impossible date
        s += &row(12, 2013, 7, 9, 0, "0"); // next day, outside a 1-day window
        let (w, r) = load_days(&s, 1);
        r.check().unwrap();
        assert_eq!(r.rows_read, 11);
        assert_eq!(r.rows_accepted, 7);
        assert_eq!(r.rejected(rules::NOT_IN_WINDOW), 2);
        assert_eq!(r.rejected(rules::DUPLICATE_HOUR), 1);
        assert_eq!(r.rejected(rules::INVALID_TIME), 1);
        assert_eq!(r.repaired(rules::NA_PRECIPITATION), 2);
        assert_eq!(r.repaired(rules::INVALID_PRECIPITATION), 1);
        assert_eq!(w.hours.len(), 24);
        assert_eq!(w.missing_hours, 17);
        let p: Vec<f64> = w.hours[..8].iter().map(|h| h.precipitation_mm).collect();
        // Hour 1 NA -> previous known (hour 0: 0); hour 4 invalid -> hour 3 (9.5); hour 5 NA -> 9.5;
        // hours 7.. missing -> last known (hour 6: 0.2).
        assert_eq!(p, vec![0.0, 0.0, 0.3, 9.5, 9.5, 9.5, 0.2, 0.2]);
        assert_eq!(w.hours[0].class, WeatherClass::Dry);
        assert_eq!(w.hours[2].class, WeatherClass::Rain);
        assert_eq!(w.hours[2].speed_factor, 0.85);
        assert_eq!(w.hours[3].class, WeatherClass::HeavyRain);
        assert!(w.hours[3].rv_grounded && !w.hours[2].rv_grounded);
        let env = w.environment();
        assert_eq!(env.speed_factor(3 * 60 + 5), 0.7);
        assert!(env.rv_grounded(3 * 60));
        assert!(!env.rv_grounded(2 * 60));
        assert!(w.to_csv().starts_with("hour,date,"));
        assert!(w
            .to_csv()
            .contains("\n3,2013-07-08,3,9.5,false,heavy_rain,0.7,true\n"));
    }

    #[test]
    fn fill_before_first_known_uses_next_and_empty_file_is_dry() {
        let s = format!(
            "{H}{}{}",
            row(1, 2013, 7, 8, 0, "NA"),
            row(2, 2013, 7, 8, 1, "2")
        );
        let (w, _) = load_days(&s, 1);
        assert_eq!(w.hours[0].precipitation_mm, 2.0);
        let (w, r) = load_days(H, 2);
        assert_eq!((r.rows_read, w.hours.len(), w.missing_hours), (0, 48, 48));
        assert!(w.hours.iter().all(|h| h.class == WeatherClass::Dry));
    }

    #[test]
    fn structural_faults_name_line_and_column() {
        let opts = WeatherOptions::default();
        let d = day("2013-07-08");
        let s = format!("{H}1,2013,7,x,0,1,NA,1,50,1000,20,NE,3,0,0\n");
        let e = load_weather_bytes(Path::new("w.csv"), s.as_bytes(), d, 1, &opts).unwrap_err();
        assert_eq!(e.kind, LoadErrorKind::Unparsable);
        assert_eq!((e.line, e.column.as_deref()), (Some(2), Some("day")));
        let s = format!("{H}1,2013,7,8,0,1,NA,1,50,1000,20,NE,3,lots,0\n");
        let e = load_weather_bytes(Path::new("w.csv"), s.as_bytes(), d, 1, &opts).unwrap_err();
        assert_eq!(e.column.as_deref(), Some("precipitation"));
        let e = load_weather_bytes(Path::new("w.csv"), b"year,month,day,hour\n", d, 1, &opts)
            .unwrap_err();
        assert_eq!(e.kind, LoadErrorKind::MissingColumn);
        assert_eq!(e.column.as_deref(), Some("precipitation"));
        let e = load_weather_bytes(Path::new("w.csv"), b"", d, 1, &opts).unwrap_err();
        assert_eq!(e.kind, LoadErrorKind::EmptyFile);
        let e = load_weather_bytes(Path::new("w.csv"), H.as_bytes(), d, 0, &opts).unwrap_err();
        assert_eq!(e.kind, LoadErrorKind::Config);
    }

    #[test]
    fn random_bytes_never_panic() {
        let d = day("2013-07-08");
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for len in 0..200 {
            let mut b = H.as_bytes().to_vec();
            for _ in 0..len {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                b.push(b"0123456789,.\nNA-"[(x % 16) as usize]);
            }
            let _ = load_weather_bytes(Path::new("w.csv"), &b, d, 1, &WeatherOptions::default());
        }
    }
}
