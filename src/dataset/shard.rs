//! `--shard i/N`: a deterministic share of a sweep's runs by a hash of the
//! run id (the same ids on every machine; a run stays in its shard when
//! runs are added).

use super::hash::{derive, u64_of};
use std::fmt;

/// Shard `index` of `count` (0-based: `0/4` .. `3/4`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 0-based index.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Parses `i/N` with `0 <= i < N`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad =
            |why: &str| format!("--shard `{text}`: {why} (expected i/N with 0 <= i < N, e.g. 0/8)");
        let (i, n) = text.split_once('/').ok_or_else(|| bad("no `/`"))?;
        let index: u64 = i.trim().parse().map_err(|_| bad("i is not a number"))?;
        let count: u64 = n.trim().parse().map_err(|_| bad("N is not a number"))?;
        if count == 0 {
            return Err(bad("N must be at least 1"));
        }
        if index >= count {
            return Err(bad("i must be below N (shards count from 0)"));
        }
        Ok(Self { index, count })
    }

    /// Whether run `id` belongs to this shard: the first 8 bytes of
    /// derive(0, id, "shard") modulo N.
    pub fn contains(&self, id: &str) -> bool {
        u64_of(derive(0, id, "shard")) % self.count == self.index
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_ids() {
        let ids: Vec<String> = (0..1000).map(|k| format!("r{k:06}")).collect();
        let shards: Vec<Shard> = (0..7).map(|i| Shard { index: i, count: 7 }).collect();
        for id in &ids {
            assert_eq!(shards.iter().filter(|s| s.contains(id)).count(), 1);
        }
        for s in &shards {
            let n = ids.iter().filter(|id| s.contains(id)).count();
            // binomial(1000, 1/7): mean 143, sd 11
            assert!((n as i64 - 143).abs() < 50, "{s}: {n}");
        }
        assert!(Shard::parse("3/3").is_err());
        assert!(Shard::parse("0/0").is_err());
        assert_eq!(Shard::parse("2/5").unwrap(), Shard { index: 2, count: 5 });
    }
}
