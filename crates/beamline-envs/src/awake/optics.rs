//! The AWAKE electron line's linear optics: elements from the TFS table, twiss transfer
//! matrices, and the corrector-to-BPM response matrix.

use serde::{Deserialize, Serialize};

use crate::error::{EnvError, Result};
use crate::tfs::TfsTable;

const TT43_TFS: &str = include_str!("../../data/awake_electron_tt43_twiss.tfs");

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
    /// and 10 correctors: every element whose name contains `BP` and every one containing `MCA`,
    /// less the first BPM (upstream of every corrector) and the last corrector (downstream of
    /// every BPM).
    pub fn tt43(plane: Plane) -> Result<Self> {
        Self::from_tfs(
            &TfsTable::parse(TT43_TFS, "awake_electron_tt43_twiss.tfs")?,
            plane,
        )
    }

    /// The line of a TFS table (as [`AwakeLine::tt43`] selects its monitors and correctors).
    pub fn from_tfs(table: &TfsTable, plane: Plane) -> Result<Self> {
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
        let select = |tag: &str| -> Vec<usize> {
            elements
                .iter()
                .enumerate()
                .filter(|(_, e)| e.name.contains(tag))
                .map(|(i, _)| i)
                .collect()
        };
        let (mut bpms, mut correctors) = (select("BP"), select("MCA"));
        if bpms.len() < 2 || correctors.len() < 2 {
            return Err(EnvError::Parse {
                file: table.file.clone(),
                line: 0,
                message: "fewer than two BPMs or correctors".into(),
            });
        }
        bpms.remove(0);
        correctors.pop();
        Ok(AwakeLine {
            elements,
            bpms,
            correctors,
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
