//! The small CSV tables lapmcap reads and writes by hand-off to the `csv` crate: racing
//! lines and circuit centre lines (`x_m, y_m`), curvature profiles (`s_m, gamma_1pm, …`),
//! grip-limited point tables (`a_lat_mps2, a_p_mps2, v_mps`) and the fit evidence. One
//! reader for all of them: the first non-blank record is the header (a byte-order mark and
//! a leading `#` dropped, names trimmed and unquoted), later records whose first field
//! starts with `#` are comments, blank lines are skipped, columns are found by name in
//! any order. Every value error names the file, the column and the line.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// A CSV table read whole, with the line number of every record.
#[derive(Debug, Clone)]
pub struct CsvTable {
    path: PathBuf,
    /// The column names of the header.
    pub header: Vec<String>,
    rows: Vec<(u64, csv::StringRecord)>,
}

/// One data row of a [`CsvTable`].
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    table: &'a CsvTable,
    /// Line of the file the row starts on (1-based).
    pub line: u64,
    record: &'a csv::StringRecord,
}

impl CsvTable {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<CsvTable> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        CsvTable::parse(path, &bytes)
    }

    /// Parses CSV bytes; `path` names them in errors.
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<CsvTable> {
        let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
        // The csv crate counts a record after a CRLF terminator on the line before: read
        // CRLF files as LF so every error names the line an editor shows.
        let lf: Vec<u8>;
        let bytes = if bytes.windows(2).any(|w| w == b"\r\n") {
            lf = String::from_utf8_lossy(bytes)
                .replace("\r\n", "\n")
                .into_bytes();
            &lf[..]
        } else {
            bytes
        };
        let mut rd = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(bytes);
        let mut header: Option<Vec<String>> = None;
        let mut rows = Vec::new();
        let mut rec = csv::StringRecord::new();
        loop {
            let more = rd.read_record(&mut rec).map_err(|e| {
                let line = e.position().map_or(0, |p| p.line());
                Error::input(path, format!("line {line}"), format!("not valid CSV: {e}"))
            })?;
            if !more {
                break;
            }
            if rec.iter().all(str::is_empty) {
                continue;
            }
            let line = rec.position().map_or(0, |p| p.line());
            match &header {
                None => {
                    let names = rec
                        .iter()
                        .enumerate()
                        .map(|(i, f)| {
                            let f = if i == 0 { f.trim_start_matches('#') } else { f };
                            unquote(f).to_string()
                        })
                        .collect();
                    header = Some(names);
                }
                Some(_) if rec.get(0).is_some_and(|f| f.starts_with('#')) => {}
                Some(_) => rows.push((line, rec.clone())),
            }
        }
        let header = header
            .ok_or_else(|| Error::input(path, "header", "empty file, expected a CSV header"))?;
        Ok(CsvTable {
            path: path.to_path_buf(),
            header,
            rows,
        })
    }

    /// The file the table came from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The index of a column, if the header has it.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|c| c == name)
    }

    /// The index of a required column; the error lists the header.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.find(name).ok_or_else(|| {
            Error::input(
                &self.path,
                name,
                format!("column missing (header has: {})", self.header.join(", ")),
            )
        })
    }

    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether the table has no data rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The data rows in file order.
    pub fn rows(&self) -> impl Iterator<Item = Row<'_>> {
        self.rows.iter().map(move |(line, record)| Row {
            table: self,
            line: *line,
            record,
        })
    }
}

fn unquote(f: &str) -> &str {
    f.strip_prefix('"')
        .and_then(|f| f.strip_suffix('"'))
        .unwrap_or(f)
        .trim()
}

impl Row<'_> {
    /// The trimmed text of column `col` ("" when the row is short).
    pub fn raw(&self, col: usize) -> &str {
        self.record.get(col).map(unquote).unwrap_or("")
    }

    /// An error about column `col` of this row.
    pub fn error(&self, col: usize, msg: impl std::fmt::Display) -> Error {
        let name = self.table.header.get(col).map_or("?", String::as_str);
        Error::input(&self.table.path, name, format!("line {}: {msg}", self.line))
    }

    /// Column `col` as a finite number.
    pub fn number(&self, col: usize) -> Result<f64> {
        let raw = self.raw(col);
        if raw.is_empty() {
            return Err(self.error(col, "missing value"));
        }
        let x: f64 = raw
            .parse()
            .map_err(|_| self.error(col, format!("not a number: {raw:?}")))?;
        if !x.is_finite() {
            return Err(self.error(col, format!("non-finite value {raw:?}")));
        }
        Ok(x)
    }
}

/// Writes rows of already formatted fields as CSV text (header first).
pub fn to_csv_text<I, R>(header: &[&str], rows: I) -> Result<String>
where
    I: IntoIterator<Item = R>,
    R: IntoIterator<Item = String>,
{
    let mut w = csv::Writer::from_writer(Vec::new());
    let fail = |e: csv::Error| Error::model("CSV output", e.to_string());
    w.write_record(header).map_err(fail)?;
    for r in rows {
        w.write_record(r).map_err(fail)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| Error::model("CSV output", e.to_string()))?;
    String::from_utf8(bytes).map_err(|e| Error::model("CSV output", e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_comments_blank_lines_and_quotes() {
        let t = CsvTable::parse(
            Path::new("t.csv"),
            b"\xef\xbb\xbf# x_m, \"y_m\"\r\n1,2\r\n\r\n# note\n3 , 4\n",
        )
        .unwrap();
        assert_eq!(t.header, ["x_m", "y_m"]);
        let rows: Vec<(u64, f64, f64)> = t
            .rows()
            .map(|r| (r.line, r.number(0).unwrap(), r.number(1).unwrap()))
            .collect();
        assert_eq!(rows, [(2, 1.0, 2.0), (5, 3.0, 4.0)]);
    }

    #[test]
    fn errors_name_file_column_and_line() {
        let t = CsvTable::parse(Path::new("t.csv"), b"a,b\n1,x\n2\n3,inf\n").unwrap();
        let r: Vec<Row> = t.rows().collect();
        assert_eq!(
            r[0].number(1).unwrap_err().to_string(),
            "t.csv: b: line 2: not a number: \"x\""
        );
        assert_eq!(
            r[1].number(1).unwrap_err().to_string(),
            "t.csv: b: line 3: missing value"
        );
        assert_eq!(
            r[2].number(1).unwrap_err().to_string(),
            "t.csv: b: line 4: non-finite value \"inf\""
        );
        assert!(t
            .column("c")
            .unwrap_err()
            .to_string()
            .contains("header has: a, b"));
        assert!(CsvTable::parse(Path::new("e.csv"), b"\n\n").is_err());
    }

    #[test]
    fn writes_what_it_reads() {
        let text = to_csv_text(&["a", "b"], [vec!["1".to_string(), "x,y".to_string()]]).unwrap();
        assert_eq!(text, "a,b\n1,\"x,y\"\n");
    }
}
