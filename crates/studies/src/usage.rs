//! What the runs of a study used of their sampler ([`Usage`]: the same record for every study,
//! whatever its result file calls the fields), and the two tables made of it: a summary's
//! QPU-time section and `--estimate`'s.

/// What one run (a trained agent) used of the sampler: the same record for every study,
/// whatever its result file calls the fields.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Usage {
    /// Sampler calls (anneals) during training.
    pub sampler_calls: usize,
    /// QPU access time the sampler reported during training (a QPU, or the local SAPI server's
    /// timing model; 0 for the built-in annealer), s.
    pub qpu_training_seconds: f64,
    /// The same during the evaluation, s.
    pub qpu_evaluation_seconds: f64,
}

impl Usage {
    /// QPU access time in training and evaluation, s.
    pub fn qpu_seconds(&self) -> f64 {
        self.qpu_training_seconds + self.qpu_evaluation_seconds
    }
}

/// The summary's QPU-time section from every run's algorithm and usage: per algorithm the
/// reported QPU access time (SAPI's `qpu_access_time`) in training and evaluation, in all and
/// per run; empty when no run reported any (the built-in annealer reports none).
pub fn qpu_time_section(runs: impl Iterator<Item = (String, Usage)>) -> String {
    let mut by_algorithm: std::collections::BTreeMap<String, (usize, f64, f64)> =
        std::collections::BTreeMap::new();
    for (algorithm, usage) in runs {
        let entry = by_algorithm.entry(algorithm).or_default();
        entry.0 += 1;
        entry.1 += usage.qpu_training_seconds;
        entry.2 += usage.qpu_evaluation_seconds;
    }
    let (training, evaluation): (f64, f64) = by_algorithm
        .values()
        .fold((0.0, 0.0), |(t, e), v| (t + v.1, e + v.2));
    if training + evaluation == 0.0 {
        return String::new();
    }
    let mut text = format!(
        "\n## QPU access time\n\nAs the sampler reported it (SAPI's `qpu_access_time`: a QPU's \
         bill, or the local server's timing model): {:.1} s in all, {:.1} s in training and {:.1} s \
         in evaluations.\n\n| algorithm | runs | training, s | evaluation, s | per run, s |\n|---|---:|---:|---:|---:|\n",
        training + evaluation,
        training,
        evaluation
    );
    for (algorithm, (runs, t, e)) in by_algorithm.iter().filter(|(_, v)| v.1 + v.2 > 0.0) {
        text.push_str(&format!(
            "| {algorithm} | {runs} | {t:.2} | {e:.2} | {:.3} |\n",
            (t + e) / *runs as f64
        ));
    }
    text
}

/// `experiment --estimate`'s table from run 0 of every setting (its algorithm and usage): per
/// algorithm the settings, run 0's sampler calls in training and QPU time, and that times `runs`
/// (every run of a setting anneals about as much as run 0).
pub fn estimate_table(runs: usize, rows: impl Iterator<Item = (String, Usage)>) -> String {
    let mut by_algorithm: std::collections::BTreeMap<String, (usize, usize, f64)> =
        std::collections::BTreeMap::new();
    for (algorithm, usage) in rows {
        let entry = by_algorithm.entry(algorithm).or_default();
        entry.0 += 1;
        entry.1 += usage.sampler_calls;
        entry.2 += usage.qpu_seconds();
    }
    let mut text = format!(
        "QPU access time estimate: run 0 of every setting through the local SAPI server (the QPU \
         code path, its timing model: Advantage_system4.1's), times {runs} runs.\n\n| algorithm \
         | settings | training anneals, run 0 | QPU s, run 0 | QPU s, all runs |\n|---|---:|---:|---:|---:|\n"
    );
    let mut total = 0.0;
    for (algorithm, (settings, anneals, seconds)) in &by_algorithm {
        let all = seconds * runs as f64;
        total += all;
        text.push_str(&format!(
            "| {algorithm} | {settings} | {anneals} | {seconds:.1} | {all:.1} |\n"
        ));
    }
    text.push_str(&format!(
        "\nIn all about {total:.0} s ({:.2} h) of QPU access time.\n",
        total / 3600.0
    ));
    text
}

#[cfg(test)]
mod qpu_tests {
    use super::Usage;

    fn run(algorithm: &str, training: f64, evaluation: f64) -> (String, Usage) {
        let usage = Usage {
            sampler_calls: 1,
            qpu_training_seconds: training,
            qpu_evaluation_seconds: evaluation,
        };
        (algorithm.to_owned(), usage)
    }

    #[test]
    fn the_qpu_section_totals_by_algorithm_and_is_absent_without_qpu_time() {
        let none = [run("ferl", 0.0, 0.0), run("dqn", 0.0, 0.0)];
        assert_eq!(super::qpu_time_section(none.into_iter()), "");
        let runs = [
            run("ferl", 1.5, 0.5),
            run("ferl", 2.5, 0.5),
            run("dqn", 0.0, 0.0),
        ];
        let text = super::qpu_time_section(runs.into_iter());
        assert!(
            text.contains("5.0 s in all, 4.0 s in training and 1.0 s in evaluations"),
            "{text}"
        );
        assert!(
            text.contains("| ferl | 2 | 4.00 | 1.00 | 2.500 |"),
            "{text}"
        );
        assert!(!text.contains("| dqn |"), "{text}");
    }
}
