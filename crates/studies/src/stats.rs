//! The statistics every study and the search report with, written once: means, spreads,
//! standard errors, the median, rank correlations, and bootstrap resampling.
//!
//! Sums run in the order of the values (so a number is reproducible bit for bit); a statistic of
//! no values is NaN, and the spread of one value is 0.

use rand::RngExt as _;

/// The mean (NaN for no values).
pub fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// The sample variance, with `n - 1` in the denominator (0 for one value, NaN for none).
pub fn variance(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let n = values.len() as f64;
    let m = mean(values);
    values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)
}

/// The sample standard deviation (0 for one value, NaN for none).
pub fn sd(values: &[f64]) -> f64 {
    variance(values).sqrt()
}

/// The mean and its standard error, `sd / sqrt(n)` (0 for one value).
pub fn mean_and_stderr(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    (mean(values), (variance(values) / n).sqrt())
}

/// The median (the mean of the middle two of an even count; NaN for no values); sorts
/// `values`.
pub fn median(values: &mut [f64]) -> f64 {
    let n = values.len();
    if n == 0 {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    (values[(n - 1) / 2] + values[n / 2]) / 2.0
}

/// Ranks (1-based, ties averaged).
pub fn ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && values[order[j + 1]] == values[order[i]] {
            j += 1;
        }
        let rank = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            ranks[k] = rank;
        }
        i = j + 1;
    }
    ranks
}

/// Pearson correlation (0 where either side is constant).
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let (ma, mb) = (mean(a), mean(b));
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let (va, vb): (f64, f64) = (
        a.iter().map(|x| (x - ma).powi(2)).sum(),
        b.iter().map(|y| (y - mb).powi(2)).sum(),
    );
    if va == 0.0 || vb == 0.0 {
        0.0
    } else {
        cov / (va * vb).sqrt()
    }
}

/// The correlation ratio: sqrt(between-group variance / total variance) of `y` grouped by the
/// value of `group` (0 where `y` is constant).
pub fn correlation_ratio(group: &[f64], y: &[f64]) -> f64 {
    let m = mean(y);
    let total: f64 = y.iter().map(|v| (v - m).powi(2)).sum();
    let mut groups: std::collections::BTreeMap<u64, (f64, f64)> = Default::default();
    for (g, v) in group.iter().zip(y) {
        let e = groups.entry(g.to_bits()).or_default();
        e.0 += v;
        e.1 += 1.0;
    }
    let between: f64 = groups.values().map(|(s, c)| c * (s / c - m).powi(2)).sum();
    if total == 0.0 {
        0.0
    } else {
        (between / total).sqrt()
    }
}

/// A bootstrap resample of `items`: as many draws, uniformly with replacement, from `rng`.
pub fn resample<T: Copy>(items: &[T], rng: &mut impl rand::Rng) -> Vec<T> {
    (0..items.len())
        .map(|_| items[rng.random_range(0..items.len())])
        .collect()
}

/// The first budget of `groups` (ascending budgets, each with its instances) whose instances
/// `meet` a definition; `None`: none does.
pub fn first_budget<T>(groups: &[(usize, Vec<T>)], meets: impl Fn(&[T]) -> bool) -> Option<usize> {
    groups
        .iter()
        .find(|(_, instances)| !instances.is_empty() && meets(instances))
        .map(|(b, _)| *b)
}

/// [`first_budget`] over `resamples` bootstrap resamples of `groups` (each budget's instances
/// resampled with replacement, in order, from `rng`).
pub fn bootstrap_first_budgets<T: Copy>(
    groups: &[(usize, Vec<T>)],
    meets: impl Fn(&[T]) -> bool,
    resamples: usize,
    rng: &mut impl rand::Rng,
) -> Vec<Option<usize>> {
    (0..resamples)
        .map(|_| {
            let resampled: Vec<(usize, Vec<T>)> = groups
                .iter()
                .map(|(b, instances)| (*b, resample(instances, rng)))
                .collect();
            first_budget(&resampled, &meets)
        })
        .collect()
}

/// The 2.5 and 97.5 percentiles of resampled first budgets (`None` counts as beyond every
/// budget, and is what a percentile there reads).
pub fn budget_interval(resampled: &[Option<usize>]) -> (Option<usize>, Option<usize>) {
    let mut firsts: Vec<usize> = resampled.iter().map(|b| b.unwrap_or(usize::MAX)).collect();
    firsts.sort_unstable();
    let at = |q: f64| {
        firsts
            .get(quantile_index(q, firsts.len()))
            .copied()
            .filter(|&b| b != usize::MAX)
    };
    (at(0.025), at(0.975))
}

/// [`first_budget`] of `groups` and its [`budget_interval`] over
/// [`bootstrap_first_budgets`].
pub fn first_budget_meeting<T: Copy>(
    groups: &[(usize, Vec<T>)],
    meets: impl Fn(&[T]) -> bool,
    resamples: usize,
    rng: &mut impl rand::Rng,
) -> (Option<usize>, (Option<usize>, Option<usize>)) {
    let resampled = bootstrap_first_budgets(groups, &meets, resamples, rng);
    (first_budget(groups, &meets), budget_interval(&resampled))
}

/// The index of quantile `q` in `n` sorted values: the smallest `k` with `(k + 1) / n >= q`
/// (the nearest-rank definition), clamped to the values.
pub fn quantile_index(q: f64, n: usize) -> usize {
    ((q * n as f64).ceil() as usize).clamp(1, n.max(1)) - 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng as _;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn the_statistics_of_small_samples_are_their_textbook_values() {
        let x = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        assert_eq!(mean(&x), 5.0);
        // Sum of squares 32 over n - 1 = 7.
        assert!((variance(&x) - 32.0 / 7.0).abs() < 1e-15);
        let (m, se) = mean_and_stderr(&x);
        assert_eq!(m, 5.0);
        assert!((se - (32.0 / 7.0 / 8.0f64).sqrt()).abs() < 1e-15);
        assert_eq!(mean_and_stderr(&[3.0]), (3.0, 0.0));
        assert!(mean(&[]).is_nan() && median(&mut []).is_nan());
        assert!(variance(&[]).is_nan() && sd(&[]).is_nan() && mean_and_stderr(&[]).1.is_nan());
        assert_eq!(sd(&[4.0]), 0.0);
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(ranks(&[10.0, 30.0, 20.0, 20.0]), [1.0, 4.0, 2.5, 2.5]);
        // Deviations (-1, 0, 1) and (-13, -1, 14) / 6: covariance 27/6, variances 2 and 366/36.
        let r = 4.5 / (2.0 * 366.0 / 36.0f64).sqrt();
        assert!((correlation(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.5]) - r).abs() < 1e-12);
        assert_eq!(correlation(&[1.0, 1.0], &[1.0, 2.0]), 0.0);
        // Groups {0: [1, 1], 1: [3, 3]}: all the variance is between the groups.
        assert_eq!(
            correlation_ratio(&[0.0, 0.0, 1.0, 1.0], &[1.0, 1.0, 3.0, 3.0]),
            1.0
        );
        assert_eq!(
            correlation_ratio(&[0.0, 1.0, 0.0, 1.0], &[1.0, 1.0, 3.0, 3.0]),
            0.0
        );
        assert_eq!(quantile_index(0.025, 2000), 49);
        assert_eq!(quantile_index(0.975, 2000), 1949);
        assert_eq!(quantile_index(0.0, 10), 0);
        assert_eq!(quantile_index(1.0, 10), 9);
    }

    /// Bootstrap resamples draw every item about equally often: 20000 draws of 4 items, each
    /// count Binomial(20000, 1/4) with sd 61; 5 sd = 306 fails once in 3.5 million.
    #[test]
    fn resamples_draw_uniformly_with_replacement() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let mut counts = [0usize; 4];
        for _ in 0..5000 {
            let draw = resample(&[0usize, 1, 2, 3], &mut rng);
            assert_eq!(draw.len(), 4);
            for i in draw {
                counts[i] += 1;
            }
        }
        for c in counts {
            assert!(c.abs_diff(5000) < 306, "{counts:?}");
        }
    }
}
