//! Campaigns beyond one machine: `--shard i/N` takes run j (0-based campaign order) when
//! j mod N = i − 1 (the shards' directories are joined by [`super::merge`]).

use super::CampaignError;

/// Share i of N (1-based i).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// `i/N` with 1 ≤ i ≤ N.
    pub fn parse(s: &str) -> Result<Self, CampaignError> {
        let bad = || CampaignError::Shard { value: s.to_string() };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) =
            (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Whether run `j` (0-based) is this shard's.
    pub fn contains(&self, j: usize) -> bool {
        j % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::Shard;

    #[test]
    fn shards_partition_the_runs() {
        assert!(Shard::parse("0/4").is_err() && Shard::parse("5/4").is_err() && Shard::parse("2").is_err());
        let shards: Vec<Shard> = (1..=4).map(|i| Shard::parse(&format!("{i}/4")).unwrap()).collect();
        for j in 0..23 {
            assert_eq!(shards.iter().filter(|s| s.contains(j)).count(), 1, "run {j}");
        }
        assert_eq!(Shard::parse("3/4").unwrap().to_string(), "3/4");
    }
}
