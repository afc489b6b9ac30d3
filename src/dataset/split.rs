//! Train/validation/test assignment.
//!
//! Three methods (`[split] method` in the sweep file):
//! - `stratified` (default): exact counts. Runs are stratified by grid
//!   point (so by every grid axis, e.g. the configured pedestal state); each
//!   stratum gets `n f` runs of each split rounded so that every stratum is
//!   within one run of its exact share and the whole sweep meets
//!   `round(N f)` (controlled rounding). Inside a stratum the runs are
//!   ordered by a hash of (sweep seed, run id), so which runs go where is
//!   unrelated to their parameters.
//! - `grouped`: every run with the same value of one axis (`group`, binned
//!   into `bins` equal-width bins for a drawn numeric axis) goes to the same
//!   split, so the test split holds operating points never trained on.
//!   Groups are dealt in hash order to the split furthest below its target;
//!   the achieved fractions are reported in the dataset card.
//! - `hash`: each run on its own, from a hash of its id (a run keeps its
//!   split when runs are added to the sweep; the counts are binomial).

use super::hash::{derive, u64_of, unit_interval};

/// Split names, in order.
pub const SPLITS: [&str; 3] = ["train", "validation", "test"];

/// How runs are dealt to the splits.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// Exact counts per grid point (the default).
    Stratified,
    /// Whole groups by the value of an axis; `bins` > 0 bins a drawn
    /// numeric axis into that many equal-width bins over its range.
    Grouped {
        /// Axis name.
        axis: String,
        /// Bins for a drawn numeric axis (0: group by exact value).
        bins: usize,
    },
    /// Independent per-run hash draws.
    Hash,
}

/// Split fractions (each in [0, 1], summing to 1) and the method.
#[derive(Clone, Debug, PartialEq)]
pub struct Split {
    /// Training share (default 0.8).
    pub train: f64,
    /// Validation share (default 0.1).
    pub validation: f64,
    /// Test share (default 0.1).
    pub test: f64,
    /// How runs are dealt.
    pub method: Method,
}

impl Default for Split {
    fn default() -> Self {
        Self {
            train: 0.8,
            validation: 0.1,
            test: 0.1,
            method: Method::Stratified,
        }
    }
}

/// One run as the splitter sees it.
#[derive(Clone, Debug)]
pub struct Unit<'a> {
    /// Run id.
    pub id: &'a str,
    /// Stratum (grid point index).
    pub stratum: usize,
    /// Group key (`grouped` only; empty otherwise).
    pub group: String,
}

impl Split {
    /// Checked fractions, stratified.
    pub fn new(train: f64, validation: f64, test: f64) -> Result<Self, String> {
        for (n, v) in [("train", train), ("validation", validation), ("test", test)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("`{n}` = {v}; expected a fraction in [0, 1]"));
            }
        }
        let s = train + validation + test;
        if (s - 1.0).abs() > 1e-9 {
            return Err(format!(
                "train + validation + test = {s}; expected the fractions to sum to 1"
            ));
        }
        Ok(Self {
            train,
            validation,
            test,
            method: Method::Stratified,
        })
    }

    fn fractions(&self) -> [f64; 3] {
        [self.train, self.validation, self.test]
    }

    /// The `hash` method for one run: u = the top 53 bits of
    /// sha256(derive(seed, id, "split")) in [0, 1); train if u < train,
    /// validation if u < train + validation, else test.
    pub fn assign(&self, seed: u64, id: &str) -> &'static str {
        let u = order_key(seed, id);
        if u < self.train {
            "train"
        } else if u < self.train + self.validation {
            "validation"
        } else {
            "test"
        }
    }

    /// The split of every run (same order as `units`), by the method.
    pub fn assign_all(&self, seed: u64, units: &[Unit<'_>]) -> Vec<&'static str> {
        match &self.method {
            Method::Hash => units.iter().map(|u| self.assign(seed, u.id)).collect(),
            Method::Stratified => self.stratified(seed, units),
            Method::Grouped { .. } => self.grouped(seed, units),
        }
    }

    fn stratified(&self, seed: u64, units: &[Unit<'_>]) -> Vec<&'static str> {
        let f = self.fractions();
        let mut strata: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
        for (i, u) in units.iter().enumerate() {
            strata.entry(u.stratum).or_default().push(i);
        }
        let sizes: Vec<usize> = strata.values().map(Vec::len).collect();
        let cells = controlled_rounding(&sizes, &f, units.len());
        let mut out = vec!["train"; units.len()];
        for ((_, members), counts) in strata.iter_mut().zip(&cells) {
            members.sort_by(|&a, &b| {
                order_key(seed, units[a].id)
                    .total_cmp(&order_key(seed, units[b].id))
                    .then_with(|| units[a].id.cmp(units[b].id))
            });
            let mut it = members.iter();
            for (s, &c) in counts.iter().enumerate() {
                for &i in it.by_ref().take(c) {
                    out[i] = SPLITS[s];
                }
            }
        }
        out
    }

    fn grouped(&self, seed: u64, units: &[Unit<'_>]) -> Vec<&'static str> {
        let f = self.fractions();
        let mut groups: std::collections::BTreeMap<&str, Vec<usize>> = Default::default();
        for (i, u) in units.iter().enumerate() {
            groups.entry(u.group.as_str()).or_default().push(i);
        }
        // Largest groups first (the hardest to place), then hash order.
        let mut order: Vec<(&str, Vec<usize>)> = groups.into_iter().collect();
        order.sort_by(|a, b| {
            b.1.len().cmp(&a.1.len()).then_with(|| {
                order_key(seed, &format!("group {}", a.0))
                    .total_cmp(&order_key(seed, &format!("group {}", b.0)))
            })
        });
        let n = units.len() as f64;
        let mut have = [0usize; 3];
        let mut out = vec!["train"; units.len()];
        for (_, members) in order {
            // the split furthest below its target share (ties: train first)
            let mut best = 0;
            let mut gap = f64::NEG_INFINITY;
            for s in 0..3 {
                if f[s] <= 0.0 {
                    continue;
                }
                let g = f[s] * n - have[s] as f64;
                if g > gap {
                    gap = g;
                    best = s;
                }
            }
            have[best] += members.len();
            for i in members {
                out[i] = SPLITS[best];
            }
        }
        out
    }
}

/// A run's position in [0, 1) for ordering and the hash method.
fn order_key(seed: u64, id: &str) -> f64 {
    unit_interval(u64_of(derive(seed, id, "split")))
}

/// Per-stratum counts (rows: strata of `sizes`, columns: the 3 splits)
/// with row sums `sizes`, each cell the floor or the ceiling of
/// `size f_j`, and column sums as close to `total f_j` as those bounds
/// allow (exactly `round(total f_j)`, the last split taking the rest,
/// whenever some stratum has room).
fn controlled_rounding(sizes: &[usize], f: &[f64; 3], total: usize) -> Vec<[usize; 3]> {
    // Column targets by largest remainder over the whole sweep.
    let mut target = [0usize; 3];
    let mut rem: Vec<(f64, usize)> = Vec::new();
    for s in 0..3 {
        let q = total as f64 * f[s];
        target[s] = q.floor() as usize;
        rem.push((q - q.floor(), s));
    }
    let short = total - target.iter().sum::<usize>();
    rem.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    for &(_, s) in rem.iter().take(short) {
        target[s] += 1;
    }
    let mut cells: Vec<[usize; 3]> = sizes
        .iter()
        .map(|&n| {
            let mut c = [0; 3];
            for s in 0..3 {
                c[s] = (n as f64 * f[s]).floor() as usize;
            }
            c
        })
        .collect();
    let mut need = [0i64; 3];
    for s in 0..3 {
        need[s] = target[s] as i64 - cells.iter().map(|c| c[s] as i64).sum::<i64>();
    }
    // Every stratum's leftover runs go one at a time to a split that still
    // needs runs, largest fractional part first (a cell rises by one at
    // most), then wherever there is room.
    let mut offers: Vec<(f64, usize, usize)> = Vec::new();
    for (r, &n) in sizes.iter().enumerate() {
        for s in 0..3 {
            let q = n as f64 * f[s];
            let frac = q - q.floor();
            if frac > 0.0 {
                offers.push((frac, r, s));
            }
        }
    }
    offers.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let left = |c: &[usize; 3], n: usize| n - c.iter().sum::<usize>();
    for &(_, r, s) in &offers {
        if need[s] > 0 && left(&cells[r], sizes[r]) > 0 {
            cells[r][s] += 1;
            need[s] -= 1;
        }
    }
    for (r, &n) in sizes.iter().enumerate() {
        while left(&cells[r], n) > 0 {
            // the split most in need, else the one with the largest share
            let s = (0..3)
                .max_by(|&a, &b| {
                    need[a]
                        .cmp(&need[b])
                        .then(f[a].total_cmp(&f[b]))
                        .then(b.cmp(&a))
                })
                .unwrap_or(0);
            cells[r][s] += 1;
            need[s] -= 1;
        }
    }
    cells
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_fractions_are_met_and_stable() {
        let s = Split::default();
        let ids: Vec<String> = (0..20000).map(|k| format!("r{k:06}")).collect();
        let n = ids.iter().filter(|id| s.assign(3, id) == "train").count();
        // binomial(20000, 0.8): sd = 57
        assert!((n as f64 - 16000.0).abs() < 300.0, "{n}");
        // the assignment of a run depends on its id alone
        assert_eq!(s.assign(3, "r000017"), s.assign(3, "r000017"));
        assert!(Split::new(0.5, 0.5, 0.1).is_err());
        assert!(Split::new(-0.1, 1.0, 0.1).is_err());
    }

    fn units(ids: &[String], strata: &[usize]) -> Vec<Unit<'static>> {
        ids.iter()
            .zip(strata)
            .map(|(id, &s)| Unit {
                id: Box::leak(id.clone().into_boxed_str()),
                stratum: s,
                group: String::new(),
            })
            .collect()
    }

    fn count(v: &[&str], which: &str) -> usize {
        v.iter().filter(|s| **s == which).count()
    }

    #[test]
    fn stratified_counts_are_exact_per_stratum_and_overall() {
        let s = Split::new(0.7, 0.15, 0.15).unwrap();
        // the reference sweep's shape: 2 grid points x 100 runs
        let ids: Vec<String> = (0..200).map(|k| format!("{k:016x}")).collect();
        let strata: Vec<usize> = (0..200).map(|k| k % 2).collect();
        let u = units(&ids, &strata);
        let a = s.assign_all(2026, &u);
        assert_eq!(
            (
                count(&a, "train"),
                count(&a, "validation"),
                count(&a, "test")
            ),
            (140, 30, 30)
        );
        for st in 0..2 {
            let part: Vec<&str> = a
                .iter()
                .zip(&strata)
                .filter(|(_, s)| **s == st)
                .map(|(x, _)| *x)
                .collect();
            assert_eq!(count(&part, "train"), 70);
            assert_eq!(count(&part, "test"), 15);
        }
        // many small strata: each within one run of its share, the total exact
        let ids: Vec<String> = (0..70).map(|k| format!("{k:016x}")).collect();
        let strata: Vec<usize> = (0..70).map(|k| k % 10).collect();
        let u = units(&ids, &strata);
        let a = s.assign_all(1, &u);
        assert_eq!(count(&a, "train"), 49);
        assert_eq!(count(&a, "validation") + count(&a, "test"), 21);
        assert!(count(&a, "validation").abs_diff(count(&a, "test")) <= 1);
        for st in 0..10 {
            let tr = a
                .iter()
                .zip(&strata)
                .filter(|(x, s)| **s == st && **x == "train")
                .count();
            assert!((4..=5).contains(&tr), "stratum {st}: {tr} of 7 in train");
        }
        // deterministic
        assert_eq!(a, s.assign_all(1, &u));
    }

    #[test]
    fn grouped_keeps_each_group_in_one_split() {
        let mut s = Split::new(0.6, 0.2, 0.2).unwrap();
        s.method = Method::Grouped {
            axis: "speed".into(),
            bins: 0,
        };
        let u: Vec<Unit<'static>> = (0..100)
            .map(|k| Unit {
                id: Box::leak(format!("{k:016x}").into_boxed_str()),
                stratum: 0,
                group: format!("g{}", k % 10),
            })
            .collect();
        let a = s.assign_all(5, &u);
        for g in 0..10 {
            let splits: std::collections::BTreeSet<&str> = a
                .iter()
                .zip(&u)
                .filter(|(_, x)| x.group == format!("g{g}"))
                .map(|(s, _)| *s)
                .collect();
            assert_eq!(splits.len(), 1, "group g{g} in {splits:?}");
        }
        // ten equal groups: 6 / 2 / 2 exactly
        assert_eq!(
            (
                count(&a, "train"),
                count(&a, "validation"),
                count(&a, "test")
            ),
            (60, 20, 20)
        );
    }
}
