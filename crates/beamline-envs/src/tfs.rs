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
                Some("*") => columns = parts[1..].to_vec(),
                Some("$") => types = parts[1..].to_vec(),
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
        })
    }

    /// The index of a column, or an error naming it.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.columns
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| EnvError::Parse {
                file: "tfs".into(),
                line: 0,
                message: format!("no column {name}"),
            })
    }

    /// A numeric cell.
    pub fn number(&self, row: usize, column: usize) -> Result<f64> {
        match &self.rows[row][column] {
            TfsValue::Number(v) => Ok(*v),
            TfsValue::Text(t) => Err(EnvError::Parse {
                file: "tfs".into(),
                line: 0,
                message: format!(
                    "column {}: {t:?} is text, not a number",
                    self.columns[column]
                ),
            }),
        }
    }

    /// A text cell (numbers are written back as text).
    pub fn text(&self, row: usize, column: usize) -> String {
        match &self.rows[row][column] {
            TfsValue::Text(t) => t.clone(),
            TfsValue::Number(v) => v.to_string(),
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
        assert!(
            TfsTable::parse("* A\n$ %s\n \"unterminated\n", "x")
                .unwrap_err()
                .to_string()
                .contains(":3:")
        );
    }
}
