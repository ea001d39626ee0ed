//! Reading tables (model-spec section 3): the CSV dialect of the order, Ele.me and weather
//! loaders and the white-space tables of MDRPLIB, with errors that name file, line and column,
//! plus the column lookups and value parsers the loaders share.

use crate::place::CoordSystem;
use crate::report::{LoadError, LoadErrorKind, LoadReport};
use crate::time::{parse_time, RawTime};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

pub(crate) struct Header {
    pub(crate) names: Vec<String>,
    pub(crate) index: HashMap<String, usize>,
    pub(crate) line: u64,
}

impl Header {
    pub(crate) fn has(&self, name: &str) -> bool {
        self.index.contains_key(name)
    }
}

/// The 1-based line where a record starts. The reader's position points just past the previous
/// record, so skipped blank lines (and the LF of a CRLF) are stepped over here.
fn record_line(data: &[u8], pos: Option<&csv::Position>) -> u64 {
    let Some(pos) = pos else { return 0 };
    let mut line = pos.line().max(1);
    let mut i = usize::try_from(pos.byte()).unwrap_or(usize::MAX);
    while let Some(&b) = data.get(i) {
        match b {
            b'\n' => line += 1,
            b'\r' => {}
            _ => break,
        }
        i += 1;
    }
    line
}

/// A CSV reader over `data` with the dialect of this loader.
pub(crate) struct Reader<'a> {
    file: &'a Path,
    data: &'a [u8],
    rdr: csv::Reader<&'a [u8]>,
    rec: csv::ByteRecord,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(file: &'a Path, data: &'a [u8]) -> Self {
        let rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(false)
            .from_reader(data);
        Reader {
            file,
            data,
            rdr,
            rec: csv::ByteRecord::new(),
        }
    }

    /// Reads the next record; `Ok(None)` at the end. Returns the record's line.
    pub(crate) fn next(&mut self) -> Result<Option<u64>, LoadError> {
        match self.rdr.read_byte_record(&mut self.rec) {
            Ok(false) => Ok(None),
            Ok(true) => Ok(Some(record_line(self.data, self.rec.position()))),
            Err(e) => Err(self.csv_error(e)),
        }
    }

    fn csv_error(&self, e: csv::Error) -> LoadError {
        match e.kind() {
            csv::ErrorKind::UnequalLengths {
                pos,
                expected_len,
                len,
            } => LoadError::new(
                LoadErrorKind::FieldCount,
                self.file,
                format!(
                    "expected {expected_len} fields (as in the header), found {len} \
                     (a truncated line, an unclosed quote or an unquoted comma?)"
                ),
            )
            .at_line(record_line(self.data, pos.as_ref())),
            _ => LoadError::new(LoadErrorKind::Io, self.file, e.to_string()),
        }
    }

    /// The fields of the current record as trimmed strings, checking UTF-8 in every field.
    pub(crate) fn fields(
        &self,
        line: u64,
        header: Option<&Header>,
    ) -> Result<Vec<&str>, LoadError> {
        self.rec
            .iter()
            .enumerate()
            .map(|(i, f)| {
                std::str::from_utf8(f).map(str::trim).map_err(|e| {
                    let err = LoadError::new(
                        LoadErrorKind::InvalidUtf8,
                        self.file,
                        format!(
                            "field {} is not valid UTF-8 (bad byte at offset {} of the field); \
                             re-encode the file as UTF-8",
                            i + 1,
                            e.valid_up_to()
                        ),
                    )
                    .at_line(line);
                    match header.and_then(|h| h.names.get(i)) {
                        Some(name) => err.in_column(name.clone()),
                        None => err,
                    }
                })
            })
            .collect()
    }

    /// Reads and checks the header: not empty, no repeated known column, no unknown column
    /// unless allowed (then listed in `report.ignored_columns`).
    pub(crate) fn header(
        &mut self,
        known: &[&str],
        allow_extra: bool,
        report: &mut LoadReport,
    ) -> Result<Header, LoadError> {
        let file = self.file;
        let empty = || {
            LoadError::new(
                LoadErrorKind::EmptyFile,
                file,
                "no header; expected a first line naming the columns",
            )
        };
        let Some(line) = self.next()? else {
            return Err(empty().at_line(1));
        };
        let names: Vec<String> = self
            .fields(line, None)?
            .into_iter()
            .map(|n| n.trim_start_matches('\u{feff}').trim().to_ascii_lowercase())
            .collect();
        if names.iter().all(|n| n.is_empty()) && names.len() <= 1 {
            return Err(empty().at_line(line));
        }
        let mut index = HashMap::new();
        let mut unknown = Vec::new();
        for (i, n) in names.iter().enumerate() {
            let is_known = known.contains(&n.as_str());
            if !is_known {
                if !unknown.contains(n) {
                    unknown.push(n.clone());
                }
                continue;
            }
            if index.insert(n.clone(), i).is_some() {
                return Err(LoadError::new(
                    LoadErrorKind::DuplicateColumn,
                    self.file,
                    "the column appears more than once in the header",
                )
                .at_line(line)
                .in_column(n.clone()));
            }
        }
        if !unknown.is_empty() {
            if allow_extra {
                report.ignored_columns = unknown;
            } else {
                let list: Vec<String> = unknown
                    .iter()
                    .map(|c| {
                        if c.is_empty() {
                            "(an empty name)".to_string()
                        } else {
                            format!("`{c}`")
                        }
                    })
                    .collect();
                return Err(LoadError::new(
                    LoadErrorKind::UnknownColumn,
                    self.file,
                    format!(
                        "unknown column(s) {}; known columns are {}; allow extra columns to \
                         ignore them",
                        list.join(", "),
                        known.join(", ")
                    ),
                )
                .at_line(line)
                .in_column(unknown[0].clone()));
            }
        }
        Ok(Header { names, index, line })
    }
}

/// A value that does not parse as `what`: an error at `line` in `column`, showing the value's
/// first `shown` characters.
fn unparsable(
    file: &Path,
    line: u64,
    column: Option<&String>,
    value: &str,
    shown: usize,
    what: &str,
) -> LoadError {
    let shown: String = value.chars().take(shown).collect();
    LoadError::new(
        LoadErrorKind::Unparsable,
        file,
        format!("cannot parse {shown:?} as {what}"),
    )
    .at_line(line)
    .in_column(column.cloned().unwrap_or_default())
}

/// Column lookups and value parsers for one file.
pub(crate) struct Columns<'a> {
    pub(crate) file: &'a Path,
    pub(crate) header: &'a Header,
}

impl Columns<'_> {
    pub(crate) fn col(&self, name: &str) -> Option<usize> {
        self.header.index.get(name).copied()
    }

    pub(crate) fn missing(&self, name: &str, why: &str) -> LoadError {
        LoadError::new(LoadErrorKind::MissingColumn, self.file, why.to_string())
            .at_line(self.header.line)
            .in_column(name)
    }

    pub(crate) fn require(&self, name: &str) -> Result<usize, LoadError> {
        self.col(name)
            .ok_or_else(|| self.missing(name, "the column is required"))
    }

    pub(crate) fn conflict(&self, name: &str, why: String) -> LoadError {
        LoadError::new(LoadErrorKind::ConflictingColumns, self.file, why)
            .at_line(self.header.line)
            .in_column(name)
    }

    /// The columns of a point named `{prefix}x`, `{prefix}y` or `{prefix}lat`, `{prefix}lng`.
    pub(crate) fn point(&self, prefix: &str) -> Result<(CoordSystem, usize, usize), LoadError> {
        let [x, y, lat, lng] = ["x", "y", "lat", "lng"].map(|s| format!("{prefix}{s}"));
        let has_m = self.header.has(&x) || self.header.has(&y);
        let has_d = self.header.has(&lat) || self.header.has(&lng);
        match (has_m, has_d) {
            (true, true) => Err(self.conflict(
                if self.header.has(&x) { &x } else { &y },
                format!(
                    "give either `{x}`, `{y}` (metres) or `{lat}`, `{lng}` (degrees), not both"
                ),
            )),
            (true, false) => Ok((CoordSystem::Metres, self.require(&x)?, self.require(&y)?)),
            (false, true) => Ok((
                CoordSystem::Degrees,
                self.require(&lat)?,
                self.require(&lng)?,
            )),
            (false, false) => Err(self.missing(
                &x,
                &format!("need `{x}`, `{y}` (metres) or `{lat}`, `{lng}` (degrees)"),
            )),
        }
    }

    pub(crate) fn unparsable(&self, line: u64, col: usize, value: &str, what: &str) -> LoadError {
        unparsable(self.file, line, self.header.names.get(col), value, 60, what)
    }

    pub(crate) fn get<'v>(&self, fields: &[&'v str], col: usize) -> &'v str {
        fields.get(col).copied().unwrap_or("")
    }

    pub(crate) fn id(&self, line: u64, fields: &[&str], col: usize) -> Result<u64, LoadError> {
        let v = self.get(fields, col);
        v.parse::<u64>()
            .map_err(|_| self.unparsable(line, col, v, "an id (unsigned integer)"))
    }

    pub(crate) fn number(&self, line: u64, fields: &[&str], col: usize) -> Result<f64, LoadError> {
        let v = self.get(fields, col);
        v.parse::<f64>()
            .map_err(|_| self.unparsable(line, col, v, "a number"))
    }

    pub(crate) fn time(
        &self,
        line: u64,
        fields: &[&str],
        col: usize,
    ) -> Result<RawTime, LoadError> {
        let v = self.get(fields, col);
        parse_time(v).ok_or_else(|| {
            self.unparsable(
                line,
                col,
                v,
                "a time (integer minute or YYYY-MM-DD HH:MM[:SS])",
            )
        })
    }

    pub(crate) fn opt_time(
        &self,
        line: u64,
        fields: &[&str],
        col: usize,
    ) -> Result<Option<RawTime>, LoadError> {
        if self.get(fields, col).is_empty() {
            Ok(None)
        } else {
            self.time(line, fields, col).map(Some)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// White-space tables (MDRPLIB).

/// One table file split into rows of trimmed fields.
pub(crate) struct Table {
    pub(crate) file: PathBuf,
    pub(crate) names: Vec<String>,
    pub(crate) header_line: u64,
    pub(crate) rows: Vec<(u64, Vec<String>)>,
}

fn split(line: &str) -> Vec<String> {
    if line.contains('\t') {
        line.split('\t').map(|s| s.trim().to_string()).collect()
    } else {
        line.split_whitespace().map(str::to_string).collect()
    }
}

/// The 0-based field of a line (split as [`split`] does) that holds the byte at `bad`.
fn utf8_error_field(line: &[u8], bad: usize) -> usize {
    let before = &line[..bad.min(line.len())];
    if line.contains(&b'\t') {
        before.iter().filter(|&&b| b == b'\t').count()
    } else {
        let started = before
            .split(|b| b.is_ascii_whitespace())
            .filter(|f| !f.is_empty())
            .count();
        let inside = before.last().is_some_and(|b| !b.is_ascii_whitespace());
        started - usize::from(inside)
    }
}

pub(crate) fn read_table(file: &Path) -> Result<Table, LoadError> {
    let bytes =
        std::fs::read(file).map_err(|e| LoadError::new(LoadErrorKind::Io, file, e.to_string()))?;
    parse_table(file, &bytes)
}

pub(crate) fn parse_table(file: &Path, bytes: &[u8]) -> Result<Table, LoadError> {
    let mut bytes = bytes;
    while let Some(rest) = bytes.strip_prefix("\u{feff}".as_bytes()) {
        bytes = rest;
    }
    let mut header: Option<(u64, Vec<String>)> = None;
    let mut rows = Vec::new();
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line = i as u64 + 1;
        let raw = std::str::from_utf8(raw).map_err(|e| {
            let err = LoadError::new(
                LoadErrorKind::InvalidUtf8,
                file,
                format!(
                    "bad byte at offset {} of the line; re-encode the file as UTF-8",
                    e.valid_up_to()
                ),
            )
            .at_line(line);
            match &header {
                Some((_, names)) => match names.get(utf8_error_field(raw, e.valid_up_to())) {
                    Some(name) => err.in_column(name.clone()),
                    None => err,
                },
                None => err,
            }
        })?;
        if raw.trim().is_empty() {
            continue;
        }
        let fields = split(raw.trim_end_matches('\r'));
        match &header {
            None => {
                header = Some((
                    line,
                    fields.iter().map(|f| f.to_ascii_lowercase()).collect(),
                ))
            }
            Some((_, names)) => {
                if fields.len() != names.len() {
                    return Err(LoadError::new(
                        LoadErrorKind::FieldCount,
                        file,
                        format!(
                            "expected {} fields (as in the header), found {}",
                            names.len(),
                            fields.len()
                        ),
                    )
                    .at_line(line));
                }
                rows.push((line, fields));
            }
        }
    }
    let Some((header_line, names)) = header else {
        return Err(LoadError::new(
            LoadErrorKind::EmptyFile,
            file,
            "no header; expected a first line naming the columns",
        )
        .at_line(1));
    };
    Ok(Table {
        file: file.to_path_buf(),
        names,
        header_line,
        rows,
    })
}

impl Table {
    /// Header names that no column of `known` uses (listed in the report as ignored).
    pub(crate) fn unknown(&self, known: &[&str]) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for n in &self.names {
            if !known.contains(&n.as_str()) && !v.contains(n) {
                v.push(n.clone());
            }
        }
        v
    }

    pub(crate) fn col(&self, name: &str) -> Result<usize, LoadError> {
        if self.names.iter().filter(|n| *n == name).count() > 1 {
            return Err(LoadError::new(
                LoadErrorKind::DuplicateColumn,
                &self.file,
                "the column appears more than once in the header",
            )
            .at_line(self.header_line)
            .in_column(name));
        }
        self.names.iter().position(|n| n == name).ok_or_else(|| {
            LoadError::new(
                LoadErrorKind::MissingColumn,
                &self.file,
                format!("the column is required (header: {})", self.names.join(", ")),
            )
            .at_line(self.header_line)
            .in_column(name)
        })
    }

    pub(crate) fn number(
        &self,
        line: u64,
        fields: &[String],
        col: usize,
    ) -> Result<f64, LoadError> {
        let v = fields.get(col).map_or("", String::as_str);
        v.parse::<f64>()
            .map_err(|_| unparsable(&self.file, line, self.names.get(col), v, 40, "a number"))
    }
}
