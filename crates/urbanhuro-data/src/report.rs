//! Load reports and load errors, shared by every file loader of this crate.
//!
//! Two kinds of trouble come out of a data file, and they are kept apart:
//!
//! * **Structural faults** stop the load with a [`LoadError`]: the file cannot be read, is empty,
//!   lacks a required column, has an unknown column, a record with the wrong number of fields, a
//!   value that does not parse, bytes that are not UTF-8, or the options make no sense. The error
//!   carries the file path, the 1-based line number and the column name where they are known, and
//!   a message written for the person who has to fix the file.
//! * **Bad values** in otherwise well-formed rows never stop a load. Each one is handled by a named
//!   rule and counted in a [`LoadReport`]: a row is either accepted or rejected by exactly one
//!   rule (`rejected.<rule>`); an accepted row may additionally be repaired (`repaired.<rule>`) or
//!   carry a note (`note.<rule>`, something worth knowing that changes nothing). Nothing is dropped
//!   silently: [`LoadReport::check`] verifies `rows_read == rows_accepted + rejected total`.
//!
//! Rule names are plain strings so that every loader (generic CSV, Ele.me exports, MDRPLIB, OSM,
//! weather) can name its own rules; each loader documents its rules in its module doc.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// The rule names that several loaders share, one name for one rule wherever it applies: the
/// part after `rejected.`, `repaired.` or `note.`. Each loader's own `rules` module re-exports
/// those it uses beside its own.
pub mod rules {
    /// A coordinate is NaN or infinite.
    pub const NAN_COORDINATE: &str = "nan_coordinate";
    /// A latitude or longitude is outside its range.
    pub const INVALID_DEGREES: &str = "invalid_degrees";
    /// A time is negative, not finite, or does not fit in `u32` minutes.
    pub const TIME_OUT_OF_RANGE: &str = "time_out_of_range";
    /// A point is outside the scenario's explicit box.
    pub const OUT_OF_BOX: &str = "out_of_box";
    /// An id (or name) already taken by an earlier row.
    pub const DUPLICATE_ID: &str = "duplicate_id";
    /// Ready time before creation (repaired to creation).
    pub const READY_BEFORE_CREATION: &str = "ready_before_creation";
    /// Rows out of time order (repaired by sorting).
    pub const UNSORTED_TIMES: &str = "unsorted_times";
    /// Pickup and drop-off in the same cell (note).
    pub const PICKUP_EQUALS_DROPOFF: &str = "pickup_equals_dropoff";
    /// A courier shift ends before it starts.
    pub const SHIFT_ENDS_BEFORE_START: &str = "shift_ends_before_start";
}

/// How a rule touched a row; the prefix of the rule's key in [`LoadReport::rules`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum RuleKind {
    /// The row was not used. Every rejected row is counted under exactly one rejection rule.
    Rejected,
    /// The row was used after a documented change. Counted per rule, for accepted rows only.
    Repaired,
    /// The row was used unchanged, but something about it is worth reporting.
    Note,
}

impl RuleKind {
    /// All kinds, in report order.
    pub const ALL: [RuleKind; 3] = [RuleKind::Rejected, RuleKind::Repaired, RuleKind::Note];

    /// The key prefix: `rejected`, `repaired` or `note`.
    pub fn prefix(self) -> &'static str {
        match self {
            RuleKind::Rejected => "rejected",
            RuleKind::Repaired => "repaired",
            RuleKind::Note => "note",
        }
    }

    /// The full key of a rule of this kind, e.g. `rejected.out_of_box`.
    pub fn key(self, rule: &str) -> String {
        format!("{}.{rule}", self.prefix())
    }
}

/// What happened to every row of one input file.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LoadReport {
    /// The file the rows came from (as given to the loader).
    pub file: String,
    /// Data rows read (header and blank lines excluded).
    pub rows_read: u64,
    /// Rows that ended up in the output.
    pub rows_accepted: u64,
    /// Counts per rule, keyed `rejected.<rule>`, `repaired.<rule>` or `note.<rule>`.
    /// Only rules that touched at least one row appear.
    pub rules: BTreeMap<String, u64>,
    /// The first few (at most [`LoadReport::MAX_EXAMPLE_LINES`]) 1-based line numbers counted
    /// under each key, for rules counted with a line (`*_at` methods).
    pub example_lines: BTreeMap<String, Vec<u64>>,
    /// Columns present in the file that the loader ignored (only when the loader was told to
    /// allow unknown columns).
    pub ignored_columns: Vec<String>,
}

/// A report whose counts do not add up: a loader bug, never a data fault.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "load report for {file} does not account for every row: {rows_read} read, \
     {rows_accepted} accepted, {rejected} rejected"
)]
pub struct ReportMismatch {
    /// The report's file.
    pub file: String,
    /// Rows read.
    pub rows_read: u64,
    /// Rows accepted.
    pub rows_accepted: u64,
    /// Rows rejected, all rules together.
    pub rejected: u64,
}

impl LoadReport {
    /// How many example line numbers are kept per rule.
    pub const MAX_EXAMPLE_LINES: usize = 5;

    /// An empty report for a file.
    pub fn new(file: impl AsRef<Path>) -> LoadReport {
        LoadReport {
            file: file.as_ref().display().to_string(),
            ..LoadReport::default()
        }
    }

    /// Adds `n` to the count of `rule` of kind `kind`.
    pub fn add(&mut self, kind: RuleKind, rule: &str, n: u64) {
        if n > 0 {
            *self.rules.entry(kind.key(rule)).or_insert(0) += n;
        }
    }

    /// Counts one row of kind `kind` under `rule`, remembering its line among the first few.
    pub fn add_at(&mut self, kind: RuleKind, rule: &str, line: u64) {
        let key = kind.key(rule);
        let lines = self.example_lines.entry(key.clone()).or_default();
        if lines.len() < Self::MAX_EXAMPLE_LINES {
            lines.push(line);
        }
        *self.rules.entry(key).or_insert(0) += 1;
    }

    /// Counts one row at `line` rejected by `rule`.
    pub fn reject_at(&mut self, rule: &str, line: u64) {
        self.add_at(RuleKind::Rejected, rule, line);
    }

    /// Counts one accepted row at `line` repaired by `rule`.
    pub fn repair_at(&mut self, rule: &str, line: u64) {
        self.add_at(RuleKind::Repaired, rule, line);
    }

    /// Counts one accepted row at `line` noted by `rule`.
    pub fn note_at(&mut self, rule: &str, line: u64) {
        self.add_at(RuleKind::Note, rule, line);
    }

    /// Counts one row rejected by `rule` (e.g. `"out_of_box"`).
    pub fn reject(&mut self, rule: &str) {
        self.add(RuleKind::Rejected, rule, 1);
    }

    /// Counts one accepted row repaired by `rule` (e.g. `"unsorted_times"`).
    pub fn repair(&mut self, rule: &str) {
        self.add(RuleKind::Repaired, rule, 1);
    }

    /// Counts one accepted row noted by `rule` (e.g. `"pickup_equals_dropoff"`).
    pub fn note(&mut self, rule: &str) {
        self.add(RuleKind::Note, rule, 1);
    }

    /// The count under a full key such as `rejected.duplicate_id` (0 when absent).
    pub fn count(&self, key: &str) -> u64 {
        self.rules.get(key).copied().unwrap_or(0)
    }

    /// The count of one rule of one kind (0 when absent).
    pub fn count_of(&self, kind: RuleKind, rule: &str) -> u64 {
        self.count(&kind.key(rule))
    }

    /// Rows rejected by `rule`.
    pub fn rejected(&self, rule: &str) -> u64 {
        self.count_of(RuleKind::Rejected, rule)
    }

    /// Accepted rows repaired by `rule`.
    pub fn repaired(&self, rule: &str) -> u64 {
        self.count_of(RuleKind::Repaired, rule)
    }

    /// Accepted rows noted by `rule`.
    pub fn noted(&self, rule: &str) -> u64 {
        self.count_of(RuleKind::Note, rule)
    }

    /// The rules of one kind with their counts, in key order, without the prefix.
    pub fn rules_of(&self, kind: RuleKind) -> impl Iterator<Item = (&str, u64)> + '_ {
        let prefix = format!("{}.", kind.prefix());
        self.rules
            .iter()
            .filter_map(move |(k, &n)| k.strip_prefix(prefix.as_str()).map(|r| (r, n)))
    }

    /// Sum of the counts of one kind.
    pub fn total(&self, kind: RuleKind) -> u64 {
        self.rules_of(kind).map(|(_, n)| n).sum()
    }

    /// Rows rejected, all rules together.
    pub fn rejected_total(&self) -> u64 {
        self.total(RuleKind::Rejected)
    }

    /// True when `rows_read == rows_accepted + rejected total`.
    pub fn is_balanced(&self) -> bool {
        self.rows_accepted
            .checked_add(self.rejected_total())
            .is_some_and(|s| s == self.rows_read)
    }

    /// Checks that the report accounts for every row read.
    pub fn check(&self) -> Result<(), ReportMismatch> {
        if self.is_balanced() {
            Ok(())
        } else {
            Err(ReportMismatch {
                file: self.file.clone(),
                rows_read: self.rows_read,
                rows_accepted: self.rows_accepted,
                rejected: self.rejected_total(),
            })
        }
    }

    /// A Markdown summary: a heading with the file, the totals, and a table of the rules.
    pub fn to_markdown(&self) -> String {
        self.to_string()
    }
}

impl fmt::Display for LoadReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "### Load report: `{}`", self.file)?;
        writeln!(f)?;
        writeln!(
            f,
            "{} rows read, {} accepted, {} rejected, {} repairs, {} notes{}",
            self.rows_read,
            self.rows_accepted,
            self.rejected_total(),
            self.total(RuleKind::Repaired),
            self.total(RuleKind::Note),
            if self.is_balanced() {
                ""
            } else {
                " (COUNTS DO NOT ADD UP)"
            }
        )?;
        if !self.ignored_columns.is_empty() {
            writeln!(f)?;
            let cols: Vec<String> = self
                .ignored_columns
                .iter()
                .map(|c| format!("`{c}`"))
                .collect();
            writeln!(f, "Ignored columns: {}", cols.join(", "))?;
        }
        if !self.rules.is_empty() {
            writeln!(f)?;
            writeln!(f, "| rule | rows | first lines |")?;
            writeln!(f, "|---|---:|---|")?;
            for kind in RuleKind::ALL {
                for (rule, n) in self.rules_of(kind) {
                    let key = kind.key(rule);
                    let lines = self
                        .example_lines
                        .get(&key)
                        .map(|v| {
                            let mut s: Vec<String> = v.iter().map(u64::to_string).collect();
                            if (v.len() as u64) < n {
                                s.push("...".into());
                            }
                            s.join(", ")
                        })
                        .unwrap_or_default();
                    writeln!(f, "| {key} | {n} | {lines} |")?;
                }
            }
        }
        Ok(())
    }
}

/// The kind of a structural fault.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum LoadErrorKind {
    /// The file could not be opened or read.
    Io,
    /// The file has no header (zero bytes, or only a byte-order mark or blank lines).
    EmptyFile,
    /// A required column is absent from the header.
    MissingColumn,
    /// The header names a column the loader does not know (a typo, usually).
    UnknownColumn,
    /// The header names a column twice.
    DuplicateColumn,
    /// The header has columns that exclude each other (e.g. both `deadline` and `promised_min`).
    ConflictingColumns,
    /// A record has a different number of fields than the header.
    FieldCount,
    /// A value cannot be parsed as what its column holds.
    Unparsable,
    /// Bytes that are not UTF-8.
    InvalidUtf8,
    /// The loader's options are invalid or do not fit the data.
    Config,
    /// The data would need a grid (or other structure) larger than the configured limit.
    TooLarge,
}

impl LoadErrorKind {
    /// A short description for messages.
    pub fn describe(self) -> &'static str {
        match self {
            LoadErrorKind::Io => "cannot read file",
            LoadErrorKind::EmptyFile => "empty file",
            LoadErrorKind::MissingColumn => "missing required column",
            LoadErrorKind::UnknownColumn => "unknown column",
            LoadErrorKind::DuplicateColumn => "duplicate column",
            LoadErrorKind::ConflictingColumns => "conflicting columns",
            LoadErrorKind::FieldCount => "wrong number of fields",
            LoadErrorKind::Unparsable => "unparsable value",
            LoadErrorKind::InvalidUtf8 => "invalid UTF-8",
            LoadErrorKind::Config => "invalid loader options",
            LoadErrorKind::TooLarge => "too large",
        }
    }
}

impl fmt::Display for LoadErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.describe())
    }
}

/// A structural fault that stops a load.
///
/// Displayed as `FILE:LINE: column `COL`: KIND: MESSAGE`, leaving out the parts that are unknown.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.render())]
pub struct LoadError {
    /// The file being read.
    pub file: PathBuf,
    /// 1-based line number where the fault is, when it has one (the header is line 1 of a file
    /// that starts with it; a record spanning several lines reports its first line).
    pub line: Option<u64>,
    /// The column concerned, as named in the header (or as required by the loader).
    pub column: Option<String>,
    /// What kind of fault.
    pub kind: LoadErrorKind,
    /// What is wrong and, where it helps, how to fix it.
    pub message: String,
}

impl LoadError {
    /// A fault in a file, without line or column.
    pub fn new(kind: LoadErrorKind, file: impl AsRef<Path>, message: impl Into<String>) -> Self {
        LoadError {
            file: file.as_ref().to_path_buf(),
            line: None,
            column: None,
            kind,
            message: message.into(),
        }
    }

    /// The same fault at a 1-based line.
    pub fn at_line(mut self, line: u64) -> Self {
        self.line = Some(line);
        self
    }

    /// The same fault in a column.
    pub fn in_column(mut self, column: impl Into<String>) -> Self {
        self.column = Some(column.into());
        self
    }

    fn render(&self) -> String {
        let mut s = self.file.display().to_string();
        if let Some(line) = self.line {
            s.push_str(&format!(":{line}"));
        }
        s.push_str(": ");
        if let Some(col) = &self.column {
            s.push_str(&format!("column `{col}`: "));
        }
        s.push_str(self.kind.describe());
        if !self.message.is_empty() {
            s.push_str(": ");
            s.push_str(&self.message);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_add_up_and_render() {
        let mut r = LoadReport::new("orders.csv");
        r.rows_read = 5;
        r.rows_accepted = 3;
        r.reject("out_of_box");
        r.reject("duplicate_id");
        r.repair("unsorted_times");
        r.repair("unsorted_times");
        r.note("pickup_equals_dropoff");
        assert!(r.is_balanced());
        assert_eq!(r.check(), Ok(()));
        assert_eq!(r.rejected_total(), 2);
        assert_eq!(r.total(RuleKind::Repaired), 2);
        assert_eq!(r.count("rejected.out_of_box"), 1);
        assert_eq!(r.repaired("unsorted_times"), 2);
        assert_eq!(r.noted("pickup_equals_dropoff"), 1);
        assert_eq!(r.rejected("nan_fee"), 0);
        let md = r.to_markdown();
        assert!(md.contains("### Load report: `orders.csv`"), "{md}");
        assert!(md.contains("5 rows read, 3 accepted, 2 rejected, 2 repairs, 1 notes"));
        assert!(md.contains("| rejected.duplicate_id | 1 |  |"), "{md}");
        assert!(md.contains("| repaired.unsorted_times | 2 |  |"));
        assert!(md.contains("| note.pickup_equals_dropoff | 1 |  |"));
        // Rejections come first in the table.
        assert!(md.find("rejected.").unwrap() < md.find("repaired.").unwrap());
    }

    #[test]
    fn mismatch_is_detected() {
        let mut r = LoadReport::new("x.csv");
        r.rows_read = 2;
        r.rows_accepted = 1;
        let e = r.check().unwrap_err();
        assert_eq!(e.rejected, 0);
        assert!(e.to_string().contains("does not account for every row"));
        assert!(r.to_string().contains("COUNTS DO NOT ADD UP"));
        r.reject("nan_fee");
        assert!(r.check().is_ok());
        // Repairs and notes never count as rows.
        r.repair("x");
        r.note("y");
        assert!(r.check().is_ok());
    }

    #[test]
    fn example_lines_are_capped() {
        let mut r = LoadReport::new("x.csv");
        for line in 2..10 {
            r.reject_at("nan_fee", line);
        }
        r.repair_at("unsorted_times", 4);
        r.note_at("pickup_equals_dropoff", 5);
        assert_eq!(r.rejected("nan_fee"), 8);
        assert_eq!(r.example_lines["rejected.nan_fee"], vec![2, 3, 4, 5, 6]);
        let md = r.to_string();
        assert!(
            md.contains("| rejected.nan_fee | 8 | 2, 3, 4, 5, 6, ... |"),
            "{md}"
        );
        assert!(md.contains("| repaired.unsorted_times | 1 | 4 |"), "{md}");
        assert!(
            md.contains("| note.pickup_equals_dropoff | 1 | 5 |"),
            "{md}"
        );
    }

    #[test]
    fn zero_adds_nothing() {
        let mut r = LoadReport::new("x.csv");
        r.add(RuleKind::Rejected, "a", 0);
        assert!(r.rules.is_empty());
    }

    #[test]
    fn error_display_has_location() {
        let e = LoadError::new(
            LoadErrorKind::Unparsable,
            "data/o.csv",
            "cannot parse \"x\"",
        )
        .at_line(7)
        .in_column("fee");
        assert_eq!(
            e.to_string(),
            "data/o.csv:7: column `fee`: unparsable value: cannot parse \"x\""
        );
        let e = LoadError::new(LoadErrorKind::EmptyFile, "o.csv", "");
        assert_eq!(e.to_string(), "o.csv: empty file");
    }

    #[test]
    fn types_serialize() {
        fn is_serialize<T: Serialize>() {}
        is_serialize::<LoadReport>();
        is_serialize::<LoadErrorKind>();
    }
}
