//! MAD-X TFS tables: `@` header lines, a `*` line of column names, a `$` line of types, rows.

use crate::error::{EnvError, Result};

/// One cell of a table.
#[derive(Debug, Clone, PartialEq)]
pub enum TfsValue {
    /// A `%s` column.
    Text(String),
    /// A numeric (`%le`, `%d`) column.
    Number(f64),
}

/// A parsed TFS table.
#[derive(Debug, Clone, PartialEq)]
pub struct TfsTable {
    /// Header entries `(name, value as written)`.
    pub header: Vec<(String, String)>,
    /// Column names.
    pub columns: Vec<String>,
    /// Rows, one value per column.
    pub rows: Vec<Vec<TfsValue>>,
    /// The file the table came from, for errors.
    pub file: String,
    /// The 1-based line of each row in that file, for errors.
    pub row_lines: Vec<usize>,
}

/// Splits a line into fields, keeping quoted strings (which may hold spaces) whole.
fn fields(line: &str) -> std::result::Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut chars = line.trim().chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_whitespace() {
            chars.next();
        } else if c == '"' {
            chars.next();
            let mut text = String::new();
            loop {
                match chars.next() {
                    Some('"') => break,
                    Some(ch) => text.push(ch),
                    None => return Err("unterminated string".into()),
                }
            }
            out.push(text);
        } else {
            let mut text = String::new();
            while let Some(&ch) = chars.peek() {
                if ch.is_whitespace() {
                    break;
                }
                text.push(ch);
                chars.next();
            }
            out.push(text);
        }
    }
    Ok(out)
}

impl TfsTable {
    /// Parses a table; `file` names it in errors, which give the line and the column.
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let error = |line: usize, message: String| EnvError::Parse {
            file: file.to_owned(),
            line,
            message,
        };
        let (mut header, mut columns, mut types, mut rows) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut row_lines = Vec::new();
        let (mut columns_at, mut types_at) = (None, None);
        for (index, raw) in text.lines().enumerate() {
            let line = index + 1;
            let parts = fields(raw).map_err(|e| error(line, e))?;
            match parts.first().map(String::as_str) {
                None => continue,
                Some("@") => {
                    if parts.len() < 4 {
                        return Err(error(line, "a header line needs @ NAME TYPE VALUE".into()));
                    }
                    header.push((parts[1].clone(), parts[3..].join(" ")));
                }
                Some(marker @ ("*" | "$")) => {
                    let (seen, names) = if marker == "*" {
                        (&mut columns_at, &mut columns)
                    } else {
                        (&mut types_at, &mut types)
                    };
                    if let Some(first) = *seen {
                        return Err(error(
                            line,
                            format!(
                                "a second {marker} line (the first is line {first}): one table \
                                 per file"
                            ),
                        ));
                    }
                    *seen = Some(line);
                    *names = parts[1..].to_vec();
                    if marker == "*" {
                        // Two columns of one name: which one a reader gets would be an accident.
                        for (k, name) in names.iter().enumerate() {
                            if let Some(first) = names[..k].iter().position(|n| n == name) {
                                return Err(error(
                                    line,
                                    format!(
                                        "column {name} appears twice (columns {} and {})",
                                        first + 1,
                                        k + 1
                                    ),
                                ));
                            }
                        }
                    }
                }
                Some(_) => {
                    if columns.is_empty() || types.len() != columns.len() {
                        return Err(error(line, "a data row before the * and $ lines".into()));
                    }
                    if parts.len() != columns.len() {
                        return Err(error(
                            line,
                            format!("{} fields, expected {} columns", parts.len(), columns.len()),
                        ));
                    }
                    let mut row = Vec::with_capacity(columns.len());
                    for ((value, kind), name) in parts.iter().zip(&types).zip(&columns) {
                        if kind == "%s" {
                            row.push(TfsValue::Text(value.clone()));
                        } else {
                            let number = value.parse().map_err(|_| {
                                error(line, format!("column {name}: {value:?} is not a number"))
                            })?;
                            row.push(TfsValue::Number(number));
                        }
                    }
                    rows.push(row);
                    row_lines.push(line);
                }
            }
        }
        if columns.is_empty() {
            return Err(error(
                text.lines().count(),
                "no * line of column names".into(),
            ));
        }
        Ok(TfsTable {
            header,
            columns,
            rows,
            file: file.to_owned(),
            row_lines,
        })
    }

    /// An error at `row` (its line in the file; 0 for none).
    fn error_at(&self, row: Option<usize>, message: String) -> EnvError {
        EnvError::Parse {
            file: self.file.clone(),
            line: row
                .and_then(|r| self.row_lines.get(r).copied())
                .unwrap_or(0),
            message,
        }
    }

    /// The index of a column, or an error naming it.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.columns
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| self.error_at(None, format!("no column {name}")))
    }

    /// A numeric cell (an error naming the file, line and column for text or a cell out of
    /// range).
    pub fn number(&self, row: usize, column: usize) -> Result<f64> {
        let name = self.columns.get(column).map_or("?", String::as_str);
        match self.rows.get(row).and_then(|r| r.get(column)) {
            Some(TfsValue::Number(v)) => Ok(*v),
            Some(TfsValue::Text(t)) => Err(self.error_at(
                Some(row),
                format!("column {name}: {t:?} is text, not a number"),
            )),
            None => Err(self.error_at(Some(row), format!("no cell at row {row}, column {column}"))),
        }
    }

    /// A numeric cell that must be finite (`nan`, `inf` and overflowing values such as `1e400`
    /// are errors naming the file, line and column).
    pub fn finite(&self, row: usize, column: usize) -> Result<f64> {
        let v = self.number(row, column)?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.error_at(
                Some(row),
                format!(
                    "column {}: {v} is not a finite number",
                    self.columns[column]
                ),
            ))
        }
    }

    /// A finite cell that must be positive (a beta function), with the same errors.
    pub fn positive(&self, row: usize, column: usize) -> Result<f64> {
        let v = self.finite(row, column)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.error_at(
                Some(row),
                format!("column {}: {v} must be positive", self.columns[column]),
            ))
        }
    }

    /// A text cell (numbers are written back as text).
    pub fn text(&self, row: usize, column: usize) -> String {
        match self.rows.get(row).and_then(|r| r.get(column)) {
            Some(TfsValue::Text(t)) => t.clone(),
            Some(TfsValue::Number(v)) => v.to_string(),
            None => String::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_names_bad_lines() {
        let text = "@ NAME %05s \"TWISS\"\n* NAME S BETX\n$ %s %le %le\n \"A\" 0.0 5.0\n \"B C\" 1.5 6.0\n";
        let table = TfsTable::parse(text, "t.tfs").unwrap();
        assert_eq!(table.header, vec![("NAME".into(), "TWISS".into())]);
        assert_eq!(table.rows.len(), 2);
        assert_eq!(table.text(1, 0), "B C");
        assert_eq!(table.number(1, table.column("BETX").unwrap()).unwrap(), 6.0);
        let bad = text.replace("6.0", "six");
        let err = TfsTable::parse(&bad, "t.tfs").unwrap_err();
        assert_eq!(
            err.to_string(),
            "t.tfs:5: column BETX: \"six\" is not a number"
        );
        let short = text.replace(" 1.5 6.0", " 1.5");
        let err = TfsTable::parse(&short, "t.tfs").unwrap_err();
        assert!(
            err.to_string().starts_with("t.tfs:5: 2 fields, expected 3"),
            "{err}"
        );
        assert!(TfsTable::parse("\"A\" 1\n", "x").is_err());
        // A second table in the file: refused where it starts, not an index out of bounds.
        let twice = format!("{text}* NAME S\n$ %s %le\n \"D\" 2.0\n");
        let err = TfsTable::parse(&twice, "t.tfs").unwrap_err().to_string();
        assert!(
            err.starts_with("t.tfs:6: a second * line (the first is line 2)"),
            "{err}"
        );
        // Non-finite and unphysical values load, but are refused where they are used, by file,
        // line and column.
        for (value, what) in [
            ("nan", "NaN is not a finite number"),
            ("inf", "inf is not a finite number"),
            ("1e400", "inf is not a finite number"),
            ("-6.0", "-6 must be positive"),
        ] {
            let table = TfsTable::parse(&text.replace("6.0", value), "t.tfs").unwrap();
            let err = table.positive(1, 2).unwrap_err().to_string();
            assert!(
                err == format!("t.tfs:5: column BETX: {what}"),
                "{value}: {err}"
            );
        }
        assert!(table.number(7, 0).is_err() && table.number(0, 9).is_err());
        // Two columns of one name: refused at the * line, naming both.
        let err = TfsTable::parse(&text.replace("* NAME S BETX", "* NAME BETX BETX"), "t.tfs")
            .unwrap_err()
            .to_string();
        assert_eq!(err, "t.tfs:2: column BETX appears twice (columns 2 and 3)");
        assert!(
            TfsTable::parse("* A\n$ %s\n \"unterminated\n", "x")
                .unwrap_err()
                .to_string()
                .contains(":3:")
        );
    }
}
