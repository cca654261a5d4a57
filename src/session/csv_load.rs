//! Reading the CSV files the project takes (a maneuver for the identification, a recorded
//! gust history), by the `csv` crate with serde: a header line naming the columns (any
//! order, spaces around names and fields allowed, other columns ignored), then one row a
//! line. A byte-order mark, quoted fields and CRLF line ends are accepted; blank lines and
//! lines starting with `#` are skipped. Every row has as many fields as the header. Errors
//! are typed ([`CsvLoadError`]) and name the file, the line and the column.
//!
//! The text comes from the bounded reader of `cli::runner` (`read_text`): only bounded
//! regular files reach this module.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer};
use thiserror::Error;

/// A number that must be finite (`nan`, `inf` are refused), as a CSV field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finite(pub f64);

impl<'de> Deserialize<'de> for Finite {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = f64::deserialize(d)?;
        if v.is_finite() {
            Ok(Finite(v))
        } else {
            Err(serde::de::Error::custom("not a finite number"))
        }
    }
}

/// What is wrong, where [`CsvLoadError`] says (texts as `Box<str>`, to keep the error small).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CsvProblem {
    #[error("the file is empty; expected a header line `{expected}` and rows")]
    Empty { expected: Box<str> },
    #[error("the header `{header}` has no column `{column}` (expected {expected})")]
    MissingColumn {
        header: Box<str>,
        column: Box<str>,
        expected: Box<str>,
    },
    #[error("{fields} fields where the header has {header}")]
    Width { fields: usize, header: usize },
    #[error("column `{column}`: `{value}` is not a finite number")]
    NotANumber { column: Box<str>, value: Box<str> },
    /// The CSV itself cannot be read (the `csv` crate's message).
    #[error("{0}")]
    Syntax(Box<str>),
    /// A check of the loader's own (a time that does not increase, a rate not constant).
    #[error("{0}")]
    Invalid(Box<str>),
}

/// A CSV file refused: the file, the line (from 1; none for the file as a whole), the
/// column where one is to blame, and the problem.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{file}{}: {problem}", .line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct CsvLoadError {
    pub file: String,
    pub line: Option<usize>,
    pub column: Option<String>,
    pub problem: CsvProblem,
}

/// The lines of a text counted up to a position, forward only: each call counts the newlines
/// since the last, so a file's records cost one pass, not one pass each.
struct Lines<'a> {
    text: &'a [u8],
    /// Bytes counted, and the newlines among them.
    pos: usize,
    newlines: usize,
}

impl<'a> Lines<'a> {
    fn new(text: &'a str) -> Lines<'a> {
        Lines {
            text: text.as_bytes(),
            pos: 0,
            newlines: 0,
        }
    }

    /// The line (from 1) of the record that starts at or after `byte` ([`record_start`]).
    fn line_at(&mut self, byte: usize) -> usize {
        let i = record_start(self.text, byte);
        if i < self.pos {
            // Never for records read in order; counted afresh if it happens.
            self.pos = 0;
            self.newlines = 0;
        }
        self.newlines += self.text[self.pos..i]
            .iter()
            .filter(|&&c| c == b'\n')
            .count();
        self.pos = i;
        1 + self.newlines
    }
}

/// Where the record that starts at or after `byte` starts: the `csv` crate's position may lie
/// before the line end, blank lines or comment lines that precede it.
fn record_start(b: &[u8], byte: usize) -> usize {
    let mut i = byte.min(b.len());
    loop {
        while i < b.len() && (b[i] == b'\r' || b[i] == b'\n') {
            i += 1;
        }
        if i < b.len() && b[i] == b'#' && (i == 0 || b[i - 1] == b'\n') {
            i += b[i..]
                .iter()
                .position(|&c| c == b'\n')
                .map_or(b.len() - i, |n| n + 1);
        } else {
            break;
        }
    }
    i
}

/// The rows of `text` (the file `file`) as `T`, whose serde field names are the columns
/// `expected` (in the header in any order), each with its line.
pub fn read_rows<T: DeserializeOwned>(
    text: &str,
    file: &str,
    expected: &[&str],
) -> Result<Vec<(usize, T)>, CsvLoadError> {
    let err = |line: Option<usize>, column: Option<String>, problem| CsvLoadError {
        file: file.into(),
        line,
        column,
        problem,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let mut header: Option<(usize, csv::StringRecord)> = None;
    let mut rows = Vec::new();
    let mut lines = Lines::new(text);
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize);
            err(line, None, CsvProblem::Syntax(e.to_string().into()))
        })?;
        let line = record
            .position()
            .map_or(0, |p| lines.line_at(p.byte() as usize));
        // A line of spaces only, or of empty fields, is a blank line.
        if record.iter().all(str::is_empty) {
            continue;
        }
        let Some((_, names)) = &header else {
            for column in expected {
                if !record.iter().any(|n| n == *column) {
                    return Err(err(
                        Some(line),
                        Some((*column).into()),
                        CsvProblem::MissingColumn {
                            header: record.iter().collect::<Vec<_>>().join(",").into(),
                            column: (*column).into(),
                            expected: expected.join(",").into(),
                        },
                    ));
                }
            }
            header = Some((line, record));
            continue;
        };
        if record.len() != names.len() {
            return Err(err(
                Some(line),
                None,
                CsvProblem::Width {
                    fields: record.len(),
                    header: names.len(),
                },
            ));
        }
        let row: T = record.deserialize(Some(names)).map_err(|e| {
            let field = match e.kind() {
                csv::ErrorKind::Deserialize { err, .. } => err.field(),
                _ => None,
            };
            // A check of `Finite`'s own (`nan`, `inf`) names no field: the first expected
            // column that is not a finite number is the one.
            let field = field.map(|i| i as usize).or_else(|| {
                expected.iter().find_map(|c| {
                    let i = names.iter().position(|n| n == *c)?;
                    let v = record.get(i)?;
                    (!v.parse::<f64>().is_ok_and(f64::is_finite)).then_some(i)
                })
            });
            match field {
                Some(i) if i < names.len() => err(
                    Some(line),
                    Some(names[i].into()),
                    CsvProblem::NotANumber {
                        column: names[i].into(),
                        value: record.get(i).unwrap_or_default().into(),
                    },
                ),
                _ => err(Some(line), None, CsvProblem::Syntax(e.to_string().into())),
            }
        })?;
        rows.push((line, row));
    }
    if header.is_none() {
        return Err(err(
            None,
            None,
            CsvProblem::Empty {
                expected: expected.join(",").into(),
            },
        ));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize, PartialEq)]
    struct Row {
        t_s: Finite,
        x: Finite,
    }

    #[test]
    fn a_bom_quotes_crlf_and_spaces_are_read() {
        let rows: Vec<(usize, Row)> = read_rows(
            "\u{feff} x , other, t_s \r\n\"1.5\",\"a, b\", 0\r\n\r\n# note\r\n2,c,0.1\r\n",
            "f.csv",
            &["t_s", "x"],
        )
        .unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].0, 2);
        assert_eq!(
            rows[0].1,
            Row {
                t_s: Finite(0.0),
                x: Finite(1.5)
            }
        );
        assert_eq!((rows[1].0, rows[1].1.x), (5, Finite(2.0)));
    }

    #[test]
    fn errors_name_the_file_line_and_column() {
        let e = read_rows::<Row>("t_s,x\n0,1\n1,nan\n", "f.csv", &["t_s", "x"]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv:3: column `x`: `nan` is not a finite number"
        );
        assert_eq!((e.line, e.column.as_deref()), (Some(3), Some("x")));
        let e = read_rows::<Row>("t_s,y\n0,1\n", "f.csv", &["t_s", "x"]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv:1: the header `t_s,y` has no column `x` (expected t_s,x)"
        );
        let e = read_rows::<Row>("t_s,x\n0\n", "f.csv", &["t_s", "x"]).unwrap_err();
        assert_eq!(e.to_string(), "f.csv:2: 1 fields where the header has 2");
        let e = read_rows::<Row>(" \n\n", "f.csv", &["t_s", "x"]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv: the file is empty; expected a header line `t_s,x` and rows"
        );
    }
}
