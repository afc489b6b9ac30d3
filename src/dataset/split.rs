//! Train/validation/test assignment from a hash of the run id, so a run
//! keeps its split when runs are added to the sweep.

use super::hash::{derive, u64_of, unit_interval};

/// Split fractions (each in [0, 1], summing to 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Split {
    /// Training share (default 0.8).
    pub train: f64,
    /// Validation share (default 0.1).
    pub validation: f64,
    /// Test share (default 0.1).
    pub test: f64,
}

impl Default for Split {
    fn default() -> Self {
        Self {
            train: 0.8,
            validation: 0.1,
            test: 0.1,
        }
    }
}

impl Split {
    /// Checked fractions.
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
        })
    }

    /// `train`, `validation` or `test` for run `id`: u = the top 53 bits of
    /// sha256(derive(seed, id, "split")) in [0, 1); train if u < train,
    /// validation if u < train + validation, else test.
    pub fn assign(&self, seed: u64, id: &str) -> &'static str {
        let u = unit_interval(u64_of(derive(seed, id, "split")));
        if u < self.train {
            "train"
        } else if u < self.train + self.validation {
            "validation"
        } else {
            "test"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fractions_are_met_and_stable() {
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
}
