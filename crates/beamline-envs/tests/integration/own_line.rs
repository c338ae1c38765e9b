//! A line of the user's own: a TFS file by path, its BPMs and correctors selected by keyword,
//! name pattern or list, in either plane; the checks and errors it goes through.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use beamline_envs::{
    Action, Awake, AwakeConfig, AwakeLine, ElementSelection, Env, EnvError, Plane, ResponseMatrix,
    SvdCorrector,
};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/awake_electron_tt43_twiss.tfs")
}

/// The shipped table's first 54 rows and 11 of its columns (see `tests/data/README.md`).
fn derived() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tt43_first_half_twiss.tfs")
}

fn keyword(k: &str) -> ElementSelection {
    ElementSelection::Keyword(k.into())
}

fn name(p: &str) -> ElementSelection {
    ElementSelection::Name(p.into())
}

fn list(names: &[&str]) -> ElementSelection {
    ElementSelection::List(names.iter().map(|n| (*n).to_owned()).collect())
}

fn bits(r: &ResponseMatrix) -> Vec<u64> {
    (0..r.rows())
        .flat_map(|i| (0..r.cols()).map(move |j| r.get(i, j).to_bits()))
        .collect()
}

/// A file of `text` in a folder of this test's own, removed when the test ends.
struct TempFile(PathBuf);

impl TempFile {
    fn new(name: &str, text: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("beamline-envs-own-line-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        TempFile(path)
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The derived table without its rows of this keyword.
fn derived_without(keyword: &str) -> String {
    std::fs::read_to_string(derived())
        .unwrap()
        .lines()
        .filter(|l| !l.contains(&format!("\"{keyword}\"")))
        .map(|l| format!("{l}\n"))
        .collect()
}

#[test]
fn the_shipped_file_by_path_is_the_bundled_line_bit_for_bit() {
    for plane in [Plane::Horizontal, Plane::Vertical] {
        let bundled = AwakeLine::tt43(plane).unwrap();
        let by_path = AwakeLine::from_file(
            &shipped(),
            plane,
            &ElementSelection::monitors(),
            &ElementSelection::kickers(),
        )
        .unwrap();
        assert_eq!(by_path, bundled);
        // The names the paper's code used select the same elements.
        let by_name =
            AwakeLine::from_file(&shipped(), plane, &name("*BP*"), &name("*mca*")).unwrap();
        assert_eq!(by_name, bundled);
        let config = AwakeConfig {
            plane,
            optics: Some(shipped()),
            ..AwakeConfig::default()
        };
        let env = Awake::new(config).unwrap();
        let default = Awake::new(AwakeConfig {
            plane,
            ..AwakeConfig::default()
        })
        .unwrap();
        assert_eq!(
            bits(env.nominal_response()),
            bits(default.nominal_response())
        );
        assert_eq!(
            env.observation_scale_m().to_bits(),
            default.observation_scale_m().to_bits()
        );
    }
}

#[test]
fn the_vertical_plane_by_name_patterns_matches_the_reference() {
    let line = AwakeLine::from_file(
        &shipped(),
        Plane::Vertical,
        &name("BPM.*"),
        &name("MCA?A.*"),
    )
    .unwrap();
    let (expected, bpms, correctors) =
        ResponseMatrix::from_csv(include_str!("../../data/awake_response_matrix_V_10x10.csv"))
            .unwrap();
    assert_eq!(line.bpm_names(), bpms);
    assert_eq!(line.corrector_names(), correctors);
    let response = line.response();
    for i in 0..10 {
        for j in 0..10 {
            assert!(
                (response.get(i, j) - expected.get(i, j)).abs() < 1e-9,
                "R[{i}][{j}]"
            );
        }
    }
}

#[test]
fn a_derived_line_gives_the_shipped_lines_submatrix_in_both_planes() {
    for plane in [Plane::Horizontal, Plane::Vertical] {
        let full = AwakeLine::tt43(plane).unwrap();
        let line = AwakeLine::from_file(
            &derived(),
            plane,
            &ElementSelection::monitors(),
            &ElementSelection::kickers(),
        )
        .unwrap();
        // 6 monitors and 6 kickers, less the first monitor and the last kicker.
        assert_eq!(line.bpm_names(), full.bpm_names()[..5]);
        assert_eq!(line.corrector_names(), full.corrector_names()[..5]);
        assert_eq!(line.num_quadrupoles(), 7);
        let (r, big) = (line.response(), full.response());
        assert_eq!((r.rows(), r.cols()), (5, 5));
        let tracked = line.tracked_response(&[]).unwrap();
        for i in 0..5 {
            for j in 0..5 {
                assert_eq!(
                    r.get(i, j).to_bits(),
                    big.get(i, j).to_bits(),
                    "{plane:?} R[{i}][{j}]"
                );
                assert!((tracked.get(i, j) - r.get(i, j)).abs() < 1e-9);
            }
        }
        // A list: these BPMs and correctors, in this order; names as MAD-X compares them.
        let listed = AwakeLine::from_file(
            &derived(),
            plane,
            &list(&["BPM.430103", "bpm.430308"]),
            &list(&["MCAWA.430029", "MCAWA.430130"]),
        )
        .unwrap();
        let r = listed.response();
        assert_eq!(listed.bpm_names(), ["BPM.430103", "BPM.430308"]);
        for (i, fi) in [(0, 1), (1, 4)] {
            for (j, fj) in [(0, 0), (1, 3)] {
                assert_eq!(r.get(i, j).to_bits(), big.get(fi, fj).to_bits());
            }
        }
    }
}

#[test]
fn an_environment_on_a_line_of_its_own() {
    let config = AwakeConfig {
        optics: Some(derived()),
        plane: Plane::Vertical,
        initial_worse_than_objective: true,
        objective_mm: 0.5,
        ..AwakeConfig::default()
    };
    let mut env = Awake::new(config.clone()).unwrap();
    assert_eq!(
        (
            env.observation_space().dimension(),
            env.action_space().dimension()
        ),
        (5, 5)
    );
    let svd = SvdCorrector::new(env.nominal_response(), 0.0).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let obs = env.reset(&mut rng).unwrap();
    assert_eq!(obs.len(), 5);
    let step = env.step(&svd.action(&env, &obs)).unwrap();
    assert_eq!(step.observation.len(), 5);
    assert!(matches!(
        env.step(&Action::Continuous(vec![0.0; 10])),
        Err(EnvError::WrongAction { .. }) | Err(EnvError::NeedsReset(_))
    ));
    // One reading of the file for many environments; the plane must agree.
    let line = AwakeLine::from_config(&config).unwrap();
    let shared = Awake::with_line(config.clone(), &line).unwrap();
    assert_eq!(
        bits(shared.nominal_response()),
        bits(env.nominal_response())
    );
    let err = Awake::with_line(
        AwakeConfig {
            plane: Plane::Horizontal,
            ..config
        },
        &line,
    )
    .unwrap_err()
    .to_string();
    assert_eq!(
        err,
        "plane must be the line's plane (vertical), got horizontal"
    );
}

#[test]
fn a_file_without_bpms_or_correctors_is_refused_naming_it() {
    let no_bpms = TempFile::new("no-bpms.tfs", &derived_without("MONITOR"));
    let err = AwakeLine::from_file(
        &no_bpms.0,
        Plane::Horizontal,
        &ElementSelection::monitors(),
        &ElementSelection::kickers(),
    )
    .unwrap_err();
    assert!(matches!(err, EnvError::Line { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        format!(
            "{}: no BPMs selected: no element has the keyword MONITOR",
            no_bpms.0.display()
        )
    );
    let no_correctors = TempFile::new("no-correctors.tfs", &derived_without("KICKER"));
    let config = AwakeConfig {
        optics: Some(no_correctors.0.clone()),
        ..AwakeConfig::default()
    };
    assert_eq!(
        Awake::new(config).unwrap_err().to_string(),
        format!(
            "{}: no correctors selected: no element has the keyword KICKER",
            no_correctors.0.display()
        )
    );
    let missing = Path::new("no/such/line.tfs");
    let err = AwakeLine::from_file(
        missing,
        Plane::Horizontal,
        &keyword("MONITOR"),
        &keyword("KICKER"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.starts_with("cannot read no/such/line.tfs: "), "{err}");
}

#[test]
fn bad_selections_are_refused_naming_the_file_and_the_element() {
    let text = std::fs::read_to_string(derived()).unwrap();
    let f = "mine.tfs";
    let err = |bpms: ElementSelection, correctors: ElementSelection| {
        AwakeLine::from_text(&text, f, Plane::Horizontal, &bpms, &correctors)
            .unwrap_err()
            .to_string()
    };
    let kickers = ElementSelection::kickers;
    let monitors = ElementSelection::monitors;
    for (got, want) in [
        (
            err(name("BPX*"), kickers()),
            "no BPMs selected: no element's name matches BPX*",
        ),
        (
            err(monitors(), keyword("HKICKER")),
            "no correctors selected: no element has the keyword HKICKER",
        ),
        (
            err(list(&[]), kickers()),
            "no BPMs selected: the list is empty",
        ),
        (
            err(list(&["BPM.430039", "BPM.999"]), kickers()),
            "BPM BPM.999 is not in the file",
        ),
        (
            err(monitors(), list(&["MCAWA.430040", "mcawa.430040"])),
            "corrector mcawa.430040 is listed twice",
        ),
        (
            err(list(&["BPM.430103", "BPM.430039"]), kickers()),
            "BPMs listed out of the line's order: BPM.430039 is upstream of BPM.430103",
        ),
        (
            err(list(&["BPM.430028", "BPM.430039"]), kickers()),
            "BPM BPM.430028 is upstream of every corrector: no kick reaches it",
        ),
        (
            err(monitors(), list(&["MCAWA.430204", "MCAWA.430309"])),
            "corrector MCAWA.430309 is downstream of every BPM: no reading sees it",
        ),
        (
            err(name("BPM.4301*"), name("*.4301*")),
            "BPM.430103 is selected both as a BPM (name pattern \"BPM.4301*\") and as a corrector \
             (name pattern \"*.4301*\")",
        ),
        (
            err(name("BPM.430028"), kickers()),
            "no BPM downstream of a corrector: every BPM of the name pattern \"BPM.430028\" is \
             upstream of the first corrector, MCAWA.430029",
        ),
    ] {
        assert_eq!(got, format!("{f}: {want}"));
    }
    // A name twice in the file cannot be listed.
    let twice = text.replace("\"MCAWA.430040\"", "\"MCAWA.430029\"");
    let got = AwakeLine::from_text(
        &twice,
        f,
        Plane::Horizontal,
        &monitors(),
        &list(&["MCAWA.430029"]),
    )
    .unwrap_err()
    .to_string();
    assert_eq!(
        got,
        "mine.tfs: corrector MCAWA.430029 is in the file 2 times: name it by a unique name"
    );
    // A non-finite value in the plane's columns: file, line and column.
    let row = text
        .lines()
        .position(|l| l.contains("\"BPM.430103\""))
        .unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let fields: Vec<&str> = lines[row].split_whitespace().collect();
    let bety = fields[8].to_owned();
    lines[row] = lines[row].replacen(&bety, "nan", 1);
    let got = AwakeLine::from_text(
        &lines.join("\n"),
        f,
        Plane::Vertical,
        &monitors(),
        &kickers(),
    )
    .unwrap_err()
    .to_string();
    assert_eq!(
        got,
        format!(
            "mine.tfs:{}: column BETY: NaN is not a finite number",
            row + 1
        )
    );
    // The other plane does not read that column.
    AwakeLine::from_text(
        &lines.join("\n"),
        f,
        Plane::Horizontal,
        &monitors(),
        &kickers(),
    )
    .unwrap();
}

#[test]
fn name_patterns() {
    let m = |p: &str, n: &str| name(p).matches(n, "DRIFT");
    assert!(m("*", "") && m("*", "BPM.1") && m("", ""));
    assert!(m("BPM.*", "BPM.430039") && m("bpm.*", "BPM.430039") && m("BPM.*", "BPM."));
    assert!(!m("BPM.*", "BPMX430039") && !m("BPM.*", "XBPM.1"));
    assert!(m("*BP*", "BPM.1") && m("*BP*", "XBP") && !m("*BP*", "B P"));
    assert!(m("?PM*", "BPM.1") && !m("?PM*", "PM.1"));
    assert!(m("MCAWA.4303??", "MCAWA.430309") && !m("MCAWA.4303??", "MCAWA.4303091"));
    assert!(m("a*b*c", "aXbYc") && m("a*b*c", "abbc") && !m("a*b*c", "aXbY"));
    assert!(m("*a*a", "aaa") && !m("ab", "abc") && !m("abc", "ab"));
    assert!(
        keyword("monitor").matches("BPM", "MONITOR")
            && !keyword("MONITOR").matches("BPM", "HMONITOR")
    );
}
