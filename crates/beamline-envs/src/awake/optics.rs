//! The AWAKE electron line's linear optics: elements from the TFS table, twiss transfer
//! matrices, and the corrector-to-BPM response matrix.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{EnvError, Result};
use crate::tfs::TfsTable;

const TT43_TFS: &str = include_str!("../../data/awake_electron_tt43_twiss.tfs");

/// The name the shipped TT43 table goes by in errors.
const TT43_FILE: &str = "awake_electron_tt43_twiss.tfs";

/// Transverse plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Plane {
    /// x (BETX, ALFX, MUX); the paper's environment.
    #[default]
    Horizontal,
    /// y (BETY, ALFY, MUY).
    Vertical,
}

/// Twiss parameters at one element's exit in one plane (`mu` in units of 2 pi, as MAD-X).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Twiss {
    /// Beta function, m.
    pub beta: f64,
    /// Alpha.
    pub alpha: f64,
    /// Phase advance from the start, in units of 2 pi.
    pub mu: f64,
}

/// One element of the line.
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    /// MAD-X name.
    pub name: String,
    /// MAD-X keyword (`MONITOR`, `KICKER`, `QUADRUPOLE`, ...).
    pub keyword: String,
    /// Position of the exit, m.
    pub s: f64,
    /// Integrated quadrupole strength `K1L`, 1/m.
    pub k1l: f64,
    /// Twiss in the chosen plane.
    pub twiss: Twiss,
}

/// The 2x2 transfer matrix `[[m11, m12], [m21, m22]]` between two twiss points.
pub type Transfer = [[f64; 2]; 2];

/// The transfer matrix from twiss point `a` to `b` (phase advance `2 pi (mu_b - mu_a)`).
pub fn transfer(a: Twiss, b: Twiss) -> Transfer {
    let phi = 2.0 * std::f64::consts::PI * (b.mu - a.mu);
    let (sin, cos) = phi.sin_cos();
    let root = (a.beta * b.beta).sqrt();
    [
        [(b.beta / a.beta).sqrt() * (cos + a.alpha * sin), root * sin],
        [
            ((a.alpha - b.alpha) * cos - (1.0 + a.alpha * b.alpha) * sin) / root,
            (a.beta / b.beta).sqrt() * (cos - b.alpha * sin),
        ],
    ]
}

/// Which elements of a line are the environment's BPMs, or its correctors.
///
/// In a TOML config: `{ keyword = "MONITOR" }`, `{ name = "BPM.*" }` or
/// `{ list = ["BPM.430039", "BPM.430103"] }`. Names and keywords are compared as MAD-X compares
/// them, without regard to ASCII case. The elements are taken in the line's order.
///
/// A keyword or a pattern may select BPMs upstream of every selected corrector (no kick reaches
/// them) or correctors downstream of every selected BPM (no reading sees them): those are
/// dropped, which is how TT43's 11 monitors and 11 kickers make the paper's 10 x 10
/// environment. A listed element in either place is an error instead, as is a listed name that
/// is not in the file exactly once, a name listed twice, or a list out of the line's order.
///
/// ```
/// use beamline_envs::ElementSelection;
/// let bpms = ElementSelection::Name("bpm.4303*".into());
/// assert!(bpms.matches("BPM.430308", "MONITOR") && !bpms.matches("BPM.412343", "MONITOR"));
/// assert!(ElementSelection::kickers().matches("MCAWA.430029", "KICKER"));
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum ElementSelection {
    /// Every element of this MAD-X keyword (`MONITOR`, `KICKER`, `HKICKER`, ...).
    Keyword(String),
    /// Every element whose name matches this pattern: `*` stands for any run of characters
    /// (none included), `?` for one; every other character for itself.
    Name(String),
    /// Exactly these elements, named in the line's order.
    List(Vec<String>),
}

impl ElementSelection {
    /// The default BPMs: every `MONITOR` (on TT43, the 11 elements whose names contain `BP`).
    pub fn monitors() -> Self {
        ElementSelection::Keyword("MONITOR".into())
    }

    /// The default correctors: every `KICKER` (on TT43, the 11 whose names contain `MCA`).
    pub fn kickers() -> Self {
        ElementSelection::Keyword("KICKER".into())
    }

    /// Whether an element of this name and keyword is selected by a keyword or a pattern, or
    /// named by a list.
    pub fn matches(&self, name: &str, keyword: &str) -> bool {
        match self {
            ElementSelection::Keyword(k) => k.eq_ignore_ascii_case(keyword),
            ElementSelection::Name(pattern) => glob(pattern, name),
            ElementSelection::List(names) => names.iter().any(|n| n.eq_ignore_ascii_case(name)),
        }
    }

    /// Whether this is [`ElementSelection::monitors`] (for `skip_serializing_if`).
    pub fn is_monitors(&self) -> bool {
        *self == Self::monitors()
    }

    /// Whether this is [`ElementSelection::kickers`] (for `skip_serializing_if`).
    pub fn is_kickers(&self) -> bool {
        *self == Self::kickers()
    }
}

impl std::fmt::Display for ElementSelection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ElementSelection::Keyword(k) => write!(f, "keyword {k:?}"),
            ElementSelection::Name(p) => write!(f, "name pattern {p:?}"),
            ElementSelection::List(names) => write!(f, "a list of {}", names.len()),
        }
    }
}

/// Whether `name` matches `pattern` (`*` any run of characters, `?` one), ASCII case ignored.
fn glob(pattern: &str, name: &str) -> bool {
    let upper = |t: &str| -> Vec<char> { t.chars().map(|c| c.to_ascii_uppercase()).collect() };
    let (p, n) = (upper(pattern), upper(name));
    let (mut i, mut j) = (0, 0);
    // The last `*` seen and the name position it has been tried to swallow up to.
    let mut star: Option<(usize, usize)> = None;
    while j < n.len() {
        if i < p.len() && p[i] == '*' {
            star = Some((i, j));
            i += 1;
        } else if i < p.len() && (p[i] == '?' || p[i] == n[j]) {
            i += 1;
            j += 1;
        } else if let Some((si, sj)) = star {
            star = Some((si, sj + 1));
            i = si + 1;
            j = sj + 1;
        } else {
            return false;
        }
    }
    p[i..].iter().all(|&c| c == '*')
}

/// The elements `selection` picks as `what` (`"BPM"`, `"corrector"`), in the line's order.
fn select(
    elements: &[Element],
    selection: &ElementSelection,
    what: &str,
    file: &str,
) -> Result<Vec<usize>> {
    let error = |message: String| EnvError::Line {
        file: file.to_owned(),
        message,
    };
    let picked: Vec<usize> = match selection {
        ElementSelection::Keyword(_) | ElementSelection::Name(_) => (0..elements.len())
            .filter(|&i| selection.matches(&elements[i].name, &elements[i].keyword))
            .collect(),
        ElementSelection::List(names) => {
            let mut picked: Vec<usize> = Vec::with_capacity(names.len());
            for (k, name) in names.iter().enumerate() {
                if names[..k].iter().any(|n| n.eq_ignore_ascii_case(name)) {
                    return Err(error(format!("{what} {name} is listed twice")));
                }
                let found: Vec<usize> = (0..elements.len())
                    .filter(|&i| elements[i].name.eq_ignore_ascii_case(name))
                    .collect();
                let &[index] = found.as_slice() else {
                    return Err(error(if found.is_empty() {
                        format!("{what} {name} is not in the file")
                    } else {
                        format!(
                            "{what} {name} is in the file {} times: name it by a unique name",
                            found.len()
                        )
                    }));
                };
                if let Some(&last) = picked.last()
                    && index < last
                {
                    return Err(error(format!(
                        "{what}s listed out of the line's order: {name} is upstream of {}",
                        elements[last].name
                    )));
                }
                picked.push(index);
            }
            picked
        }
    };
    if picked.is_empty() {
        return Err(error(match selection {
            ElementSelection::Keyword(k) => {
                format!("no {what}s selected: no element has the keyword {k}")
            }
            ElementSelection::Name(p) => {
                format!("no {what}s selected: no element's name matches {p}")
            }
            ElementSelection::List(_) => format!("no {what}s selected: the list is empty"),
        }));
    }
    Ok(picked)
}

/// The line: its elements and which of them are the environment's BPMs and correctors.
#[derive(Debug, Clone, PartialEq)]
pub struct AwakeLine {
    elements: Vec<Element>,
    bpms: Vec<usize>,
    correctors: Vec<usize>,
    plane: Plane,
}

impl AwakeLine {
    /// The TT43 line of the bundled TFS table in `plane`, with the paper environment's 10 BPMs
    /// and 10 correctors: every `MONITOR` and every `KICKER` (the elements whose names contain
    /// `BP` and `MCA`), less the first BPM (upstream of every corrector) and the last corrector
    /// (downstream of every BPM).
    pub fn tt43(plane: Plane) -> Result<Self> {
        Self::from_text(
            TT43_TFS,
            TT43_FILE,
            plane,
            &ElementSelection::monitors(),
            &ElementSelection::kickers(),
        )
    }

    /// The line of a TFS table with the default selection (every `MONITOR` a BPM, every
    /// `KICKER` a corrector, as [`AwakeLine::tt43`]).
    pub fn from_tfs(table: &TfsTable, plane: Plane) -> Result<Self> {
        Self::select(
            table,
            plane,
            &ElementSelection::monitors(),
            &ElementSelection::kickers(),
        )
    }

    /// The line a config names: its `optics` file (a relative path is relative to the working
    /// directory), or the shipped TT43 table; its `bpms`, `correctors` and `plane`.
    pub fn from_config(config: &super::AwakeConfig) -> Result<Self> {
        match &config.optics {
            None => Self::from_text(
                TT43_TFS,
                TT43_FILE,
                config.plane,
                &config.bpms,
                &config.correctors,
            ),
            Some(path) => Self::from_file(path, config.plane, &config.bpms, &config.correctors),
        }
    }

    /// The line of a TFS file (named in errors as `path` is written; an unreadable file is an
    /// [`EnvError::Unreadable`]).
    pub fn from_file(
        path: &Path,
        plane: Plane,
        bpms: &ElementSelection,
        correctors: &ElementSelection,
    ) -> Result<Self> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| EnvError::Unreadable {
            file: file.clone(),
            message: e.to_string(),
        })?;
        Self::from_text(&text, &file, plane, bpms, correctors)
    }

    /// The line of a TFS table's text; `file` names it in errors.
    pub fn from_text(
        text: &str,
        file: &str,
        plane: Plane,
        bpms: &ElementSelection,
        correctors: &ElementSelection,
    ) -> Result<Self> {
        Self::select(&TfsTable::parse(text, file)?, plane, bpms, correctors)
    }

    /// The line of a parsed TFS table in `plane`, with these BPMs and correctors (see
    /// [`ElementSelection`]). Every element's position, `K1L` and twiss must be finite and its
    /// beta positive; anything missing or wrong is an error naming the file (and, for a value,
    /// the line and the column).
    pub fn select(
        table: &TfsTable,
        plane: Plane,
        bpms: &ElementSelection,
        correctors: &ElementSelection,
    ) -> Result<Self> {
        let (b, a, m) = match plane {
            Plane::Horizontal => ("BETX", "ALFX", "MUX"),
            Plane::Vertical => ("BETY", "ALFY", "MUY"),
        };
        let cols = [
            table.column("NAME")?,
            table.column("KEYWORD")?,
            table.column("S")?,
            table.column("K1L")?,
            table.column(b)?,
            table.column(a)?,
            table.column(m)?,
        ];
        let mut elements = Vec::with_capacity(table.rows.len());
        for row in 0..table.rows.len() {
            elements.push(Element {
                name: table.text(row, cols[0]),
                keyword: table.text(row, cols[1]),
                s: table.finite(row, cols[2])?,
                k1l: table.finite(row, cols[3])?,
                twiss: Twiss {
                    beta: table.positive(row, cols[4])?,
                    alpha: table.finite(row, cols[5])?,
                    mu: table.finite(row, cols[6])?,
                },
            });
        }
        let file = table.file.as_str();
        let error = |message: String| EnvError::Line {
            file: file.to_owned(),
            message,
        };
        let mut bpm_rows = select(&elements, bpms, "BPM", file)?;
        let mut corrector_rows = select(&elements, correctors, "corrector", file)?;
        if let Some(&both) = bpm_rows.iter().find(|i| corrector_rows.contains(i)) {
            return Err(error(format!(
                "{} is selected both as a BPM ({bpms}) and as a corrector ({correctors})",
                elements[both].name
            )));
        }
        // A BPM upstream of every corrector reads nothing, a corrector downstream of every BPM
        // moves nothing: a zero row or column. Dropped where a keyword or a pattern selected
        // them, an error where a list named them.
        let (first_corrector, last_bpm) = (corrector_rows[0], bpm_rows[bpm_rows.len() - 1]);
        if let ElementSelection::List(_) = bpms
            && let Some(&i) = bpm_rows.iter().find(|&&i| i < first_corrector)
        {
            return Err(error(format!(
                "BPM {} is upstream of every corrector: no kick reaches it",
                elements[i].name
            )));
        }
        if let ElementSelection::List(_) = correctors
            && let Some(&i) = corrector_rows.iter().find(|&&i| i > last_bpm)
        {
            return Err(error(format!(
                "corrector {} is downstream of every BPM: no reading sees it",
                elements[i].name
            )));
        }
        bpm_rows.retain(|&i| i > first_corrector);
        corrector_rows.retain(|&i| i < last_bpm);
        if bpm_rows.is_empty() {
            return Err(error(format!(
                "no BPM downstream of a corrector: every BPM of the {bpms} is upstream of the \
                 first corrector, {}",
                elements[first_corrector].name
            )));
        }
        Ok(AwakeLine {
            elements,
            bpms: bpm_rows,
            correctors: corrector_rows,
            plane,
        })
    }

    /// Every element, in order.
    pub fn elements(&self) -> &[Element] {
        &self.elements
    }

    /// The environment's BPMs (element indices).
    pub fn bpms(&self) -> &[usize] {
        &self.bpms
    }

    /// The environment's correctors (element indices).
    pub fn correctors(&self) -> &[usize] {
        &self.correctors
    }

    /// The plane.
    pub fn plane(&self) -> Plane {
        self.plane
    }

    /// The BPMs' names, in order (the observation's components).
    pub fn bpm_names(&self) -> Vec<&str> {
        self.bpms
            .iter()
            .map(|&i| self.elements[i].name.as_str())
            .collect()
    }

    /// The correctors' names, in order (the action's components).
    pub fn corrector_names(&self) -> Vec<&str> {
        self.correctors
            .iter()
            .map(|&i| self.elements[i].name.as_str())
            .collect()
    }

    /// `R[i][j] = sqrt(beta_i beta_j) sin(2 pi (mu_i - mu_j))` for BPM `i` downstream of
    /// corrector `j` (`mu_i > mu_j`), else 0; m/rad.
    pub fn response(&self) -> ResponseMatrix {
        let mut r = ResponseMatrix::zeros(self.bpms.len(), self.correctors.len());
        for (i, &b) in self.bpms.iter().enumerate() {
            for (j, &c) in self.correctors.iter().enumerate() {
                let (tb, tc) = (self.elements[b].twiss, self.elements[c].twiss);
                if tb.mu > tc.mu {
                    r.set(
                        i,
                        j,
                        (tb.beta * tc.beta).sqrt()
                            * (2.0 * std::f64::consts::PI * (tb.mu - tc.mu)).sin(),
                    );
                }
            }
        }
        r
    }

    /// The response by tracking a unit kick at each corrector through the element-to-element
    /// transfer matrices, with relative gradient errors `quad_errors` (one per quadrupole, in
    /// order; empty for none) applied as thin lenses `x' -= e K1L x` (`+` in the vertical plane)
    /// at the quadrupoles' exits. With no errors it equals [`AwakeLine::response`].
    pub fn tracked_response(&self, quad_errors: &[f64]) -> Result<ResponseMatrix> {
        let quads: Vec<usize> = (0..self.elements.len())
            .filter(|&i| self.elements[i].keyword == "QUADRUPOLE")
            .collect();
        if !quad_errors.is_empty() && quad_errors.len() != quads.len() {
            return Err(crate::error::invalid(
                "quad_errors",
                &format!("must have one entry per quadrupole ({})", quads.len()),
                quad_errors.len(),
            ));
        }
        let sign = if self.plane == Plane::Horizontal {
            -1.0
        } else {
            1.0
        };
        let mut r = ResponseMatrix::zeros(self.bpms.len(), self.correctors.len());
        for (j, &c) in self.correctors.iter().enumerate() {
            let mut v = [0.0, 1.0];
            for e in c + 1..self.elements.len() {
                let m = transfer(self.elements[e - 1].twiss, self.elements[e].twiss);
                v = [
                    m[0][0] * v[0] + m[0][1] * v[1],
                    m[1][0] * v[0] + m[1][1] * v[1],
                ];
                if let Some(q) = quads.iter().position(|&q| q == e) {
                    let error = quad_errors.get(q).copied().unwrap_or(0.0);
                    v[1] += sign * error * self.elements[e].k1l * v[0];
                }
                if let Some(i) = self.bpms.iter().position(|&b| b == e) {
                    r.set(i, j, v[0]);
                }
            }
        }
        Ok(r)
    }

    /// Number of quadrupoles (the length of a `quad_errors` vector).
    pub fn num_quadrupoles(&self) -> usize {
        self.elements
            .iter()
            .filter(|e| e.keyword == "QUADRUPOLE")
            .count()
    }
}

/// A BPM-by-corrector response matrix, row-major, m/rad.
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseMatrix {
    rows: usize,
    cols: usize,
    values: Vec<f64>,
}

impl ResponseMatrix {
    /// All zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        ResponseMatrix {
            rows,
            cols,
            values: vec![0.0; rows * cols],
        }
    }

    /// Parses a labelled CSV: a header `label,corrector names...`, then one row per BPM,
    /// `name,values...`. Returns the matrix with its BPM and corrector names.
    pub fn from_csv(text: &str) -> Result<(Self, Vec<String>, Vec<String>)> {
        let error = |line: usize, message: String| EnvError::Parse {
            file: "response csv".into(),
            line,
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines.next().ok_or_else(|| error(1, "empty file".into()))?;
        let correctors: Vec<String> = header
            .split(',')
            .skip(1)
            .map(|c| c.trim().to_owned())
            .collect();
        let (mut values, mut bpms) = (Vec::new(), Vec::new());
        for (index, line) in lines {
            let mut fields = line.split(',');
            bpms.push(fields.next().unwrap_or_default().trim().to_owned());
            let row: Vec<f64> = fields
                .enumerate()
                .map(|(c, v)| {
                    v.trim().parse().map_err(|_| {
                        error(
                            index + 1,
                            format!(
                                "column {}: {v:?} is not a number",
                                correctors.get(c).map_or("?", String::as_str)
                            ),
                        )
                    })
                })
                .collect::<Result<_>>()?;
            if row.len() != correctors.len() {
                return Err(error(
                    index + 1,
                    format!("{} values, expected {}", row.len(), correctors.len()),
                ));
            }
            values.extend(row);
        }
        Ok((
            ResponseMatrix {
                rows: bpms.len(),
                cols: correctors.len(),
                values,
            },
            bpms,
            correctors,
        ))
    }

    /// Rows (BPMs).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns (correctors).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Entry `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.values[i * self.cols + j]
    }

    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.values[i * self.cols + j] = v;
    }

    /// `R k`.
    pub fn apply(&self, kicks: &[f64]) -> Vec<f64> {
        (0..self.rows)
            .map(|i| (0..self.cols).map(|j| self.get(i, j) * kicks[j]).sum())
            .collect()
    }
}
