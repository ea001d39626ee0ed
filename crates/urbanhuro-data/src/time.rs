//! Times of the loaders (model-spec section 3): calendar dates, the time cells of a table (an
//! integer minute or a timestamp) and the span a loader accepts.
//!
//! The calendar is `chrono`'s (proleptic Gregorian); this module only fixes the formats the
//! loaders read and the day numbering (days since 1970-01-01) they share.

use chrono::{Datelike, NaiveDate};
use serde::{Deserialize, Serialize};
use std::fmt;

/// The latest minute a loader accepts: 3,660 days (ten years) after minute 0, the same span as the
/// longest weather window. A later time (created, ready, deadline, shift start or end) is counted
/// as `time_out_of_range`. The bound keeps everything that is sized by a scenario's span (the
/// synthesized courier shifts, the weather series, hourly metrics) bounded whatever a file says.
pub const MAX_MINUTE: u32 = 3660 * 1440;

/// A calendar date (proleptic Gregorian).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct CivilDate {
    /// Year.
    pub year: i64,
    /// Month 1..=12.
    pub month: u32,
    /// Day 1..=31.
    pub day: u32,
}

/// 1970-01-01 as chrono's day number (days from 0001-01-01, which is day 1).
const EPOCH_DAYS_FROM_CE: i64 = 719_163;

impl CivilDate {
    /// The date, when it exists in the calendar (years chrono represents, about +-262,000).
    pub fn new(year: i64, month: u32, day: u32) -> Option<CivilDate> {
        CivilDate { year, month, day }.naive().map(CivilDate::from)
    }

    /// Days since 1970-01-01 (negative before it).
    ///
    /// # Panics
    /// When the date does not exist (a `CivilDate` built field by field with an impossible day).
    pub fn days_since_epoch(&self) -> i64 {
        let d = self
            .naive()
            .unwrap_or_else(|| panic!("{self} is not a calendar date"));
        i64::from(d.num_days_from_ce()) - EPOCH_DAYS_FROM_CE
    }

    /// The date `days` days after 1970-01-01.
    ///
    /// # Panics
    /// Outside the years chrono represents (about +-262,000); loaders bound days far tighter.
    pub fn from_days_since_epoch(days: i64) -> CivilDate {
        i32::try_from(days + EPOCH_DAYS_FROM_CE)
            .ok()
            .and_then(NaiveDate::from_num_days_from_ce_opt)
            .map(CivilDate::from)
            .unwrap_or_else(|| panic!("day {days} since 1970-01-01 is out of the calendar's range"))
    }

    /// The chrono date, when it exists.
    fn naive(&self) -> Option<NaiveDate> {
        NaiveDate::from_ymd_opt(i32::try_from(self.year).ok()?, self.month, self.day)
    }
}

impl From<NaiveDate> for CivilDate {
    fn from(d: NaiveDate) -> Self {
        CivilDate {
            year: i64::from(d.year()),
            month: d.month(),
            day: d.day(),
        }
    }
}

impl fmt::Display for CivilDate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:04}-{:02}-{:02}", self.year, self.month, self.day)
    }
}

/// Parses `YYYY-MM-DD` (a real calendar date, year 1 to 9999; surrounding white space allowed).
pub fn parse_date(s: &str) -> Option<CivilDate> {
    let mut it = s.trim().split('-');
    let year: i64 = it.next()?.parse().ok()?;
    let month: u32 = it.next()?.parse().ok()?;
    let day: u32 = it.next()?.parse().ok()?;
    if it.next().is_some() || !(1..=9999).contains(&year) {
        return None;
    }
    CivilDate::new(year, month, day)
}

/// A time cell before the reference date is known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum RawTime {
    /// Integer minute since midnight of day 0.
    Minute(i64),
    /// A timestamp: days since 1970-01-01 and second of the day.
    Stamp { day: i64, sec: u32 },
}

impl RawTime {
    /// Whether an integer minute is in `0..=MAX_MINUTE` (a timestamp is judged once the
    /// reference date is known).
    pub(crate) fn minute_in_range(self) -> bool {
        match self {
            RawTime::Minute(m) => (0..=i64::from(MAX_MINUTE)).contains(&m),
            RawTime::Stamp { .. } => true,
        }
    }
}

/// An integer minute, or a timestamp `YYYY-MM-DD[ T]HH:MM[:SS[.fff]]`.
pub(crate) fn parse_time(s: &str) -> Option<RawTime> {
    if let Ok(m) = s.parse::<i64>() {
        return Some(RawTime::Minute(m));
    }
    parse_timestamp(s).map(|(day, sec)| RawTime::Stamp { day, sec })
}

/// Parses a run of ASCII digits of length `min..=max`.
fn digits(s: &str, min: usize, max: usize) -> Option<u32> {
    if s.len() < min || s.len() > max || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

/// Days since 1970-01-01 and second of the day of a timestamp. The layout is checked here
/// (four-digit year, two-digit minutes and seconds, optional fraction); the calendar by chrono.
fn parse_timestamp(s: &str) -> Option<(i64, u32)> {
    let (date, time) = s.split_once([' ', 'T'])?;
    let mut d = date.split('-');
    let year = digits(d.next()?, 4, 4)?;
    let month = digits(d.next()?, 1, 2)?;
    let day = digits(d.next()?, 1, 2)?;
    if d.next().is_some() {
        return None;
    }
    let date = CivilDate::new(i64::from(year), month, day)?;
    let mut t = time.trim_start().split(':');
    let hour = digits(t.next()?, 1, 2)?;
    let minute = digits(t.next()?, 2, 2)?;
    let second = match t.next() {
        None => 0,
        Some(sec) => {
            let whole = match sec.split_once('.') {
                Some((w, frac)) => {
                    if frac.is_empty() || !frac.bytes().all(|b| b.is_ascii_digit()) {
                        return None;
                    }
                    w
                }
                None => sec,
            };
            digits(whole, 2, 2)?
        }
    };
    if t.next().is_some() || hour > 23 || minute > 59 || second > 59 {
        return None;
    }
    Some((date.days_since_epoch(), hour * 3600 + minute * 60 + second))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates_round_trip() {
        let d = CivilDate {
            year: 1970,
            month: 1,
            day: 1,
        };
        assert_eq!(d.days_since_epoch(), 0);
        let d = CivilDate {
            year: 2000,
            month: 3,
            day: 1,
        };
        assert_eq!(d.days_since_epoch(), 11_017);
        for days in (-800_000..800_000).step_by(997) {
            let d = CivilDate::from_days_since_epoch(days);
            assert_eq!(d.days_since_epoch(), days, "{d}");
        }
        assert_eq!(parse_timestamp("2024-02-29 00:00"), Some((19_782, 0)));
        assert_eq!(parse_timestamp("2023-02-29 00:00"), None);
        assert_eq!(parse_timestamp("2023-01-01 24:00"), None);
        assert_eq!(parse_timestamp("2023-01-01 10:5"), None);
        assert_eq!(
            parse_timestamp("2023-01-01 10:05:07"),
            Some((19_358, 36_307))
        );
    }

    #[test]
    fn dates_and_timestamps_are_checked() {
        assert_eq!(
            parse_date("2012-02-29"),
            Some(CivilDate {
                year: 2012,
                month: 2,
                day: 29
            })
        );
        for bad in [
            "2013-02-29",
            "1900-02-29",
            "2013-13-01",
            "2013-04-31",
            "0-01-01",
            "x",
            "2013-1",
            "2013-01-01-01",
            "",
        ] {
            assert_eq!(parse_date(bad), None, "{bad}");
        }
        assert_eq!(parse_timestamp("2000-02-29 01:02:03"), Some((11_016, 3723)));
        assert_eq!(
            parse_timestamp("2000-02-29T1:02:03.5"),
            Some((11_016, 3723))
        );
        for bad in [
            "2100-02-29 00:00",
            "2013-1-1 24:00",
            "2013-01-01 1:2",
            "13-01-01 01:00",
        ] {
            assert_eq!(parse_timestamp(bad), None, "{bad}");
        }
        assert_eq!(parse_time("615"), Some(RawTime::Minute(615)));
    }
}
