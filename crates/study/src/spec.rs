//! What a study runs: trials, noise levels, solvers, seed, and which slice of the trials.

use serde::{Deserialize, Serialize};

use crate::StudyError;

/// A study's settings (what `armcal study` takes on its command line).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudySpec {
    /// Trials per noise level.
    pub trials: usize,
    /// Noise factors: each multiplies every measurement noise the scenario states (1 is the
    /// scenario as written).
    pub noise: Vec<f64>,
    /// Solvers by registered name, every one run on the same data of each trial.
    pub solvers: Vec<String>,
    /// Trial `t` simulates from seed `seed + t` at every noise level: the same poses and the
    /// same standard-normal draws, scaled (and `armcal run SCENARIO --seed <seed + t>` repeats
    /// trial `t` at factor 1).
    pub seed: u64,
    /// The slice of the trials this run computes.
    pub shard: Shard,
    /// A designed pose set in place of the scenario's random draws (`--design`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design: Option<StudyDesign>,
}

/// The pose sets of a study with `--design`: chosen from candidates generated on the nominal
/// system from the scenario's own seed, so that studies with different `--design` values
/// choose from the same candidates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyDesign {
    /// A criterion (`D`, `A`, `E`, `c:<frame>.translation`, …): one design, replayed in every
    /// trial; `random`: in each trial a random choice of the same size from the same
    /// candidates; anything else: the path of a design CSV (`armcal design --out`), replayed.
    pub poses: String,
    /// Candidate lines per block (`--candidates`).
    pub candidates: usize,
    /// Lines per block (`--select`); the scenario's `constraints` by default.
    pub select: Option<usize>,
    /// Whether the design chooses the stops (depths) of each line too (not `--fixed-depths`).
    pub choose_stops: bool,
}

impl StudySpec {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), StudyError> {
        let bad = |what: String| Err(StudyError::Spec(what));
        if self.trials == 0 {
            return bad("--trials must be at least 1".into());
        }
        if self.noise.is_empty() {
            return bad("--noise needs at least one factor".into());
        }
        if let Some(f) = self.noise.iter().find(|f| !(f.is_finite() && **f > 0.0)) {
            return bad(format!(
                "--noise: every factor must be > 0 and finite, got {f}"
            ));
        }
        for (i, f) in self.noise.iter().enumerate() {
            if self.noise[..i].contains(f) {
                return bad(format!("--noise: factor {f} is listed twice"));
            }
        }
        if self.solvers.is_empty() {
            return bad("no solvers: pass --solvers or list [[solvers]] in the scenario".into());
        }
        for (i, s) in self.solvers.iter().enumerate() {
            if self.solvers[..i].contains(s) {
                return bad(format!("--solvers: `{s}` is listed twice"));
            }
            if s == crate::BOUND {
                return bad(format!(
                    "--solvers: `{s}` names the bound's rows, not a solver"
                ));
            }
        }
        if let Some(d) = &self.design {
            if d.candidates == 0 {
                return bad("--candidates must be at least 1".into());
            }
            if d.select == Some(0) {
                return bad("--select must be at least 1".into());
            }
        }
        Ok(())
    }

    /// The seed of trial `t`.
    pub fn trial_seed(&self, t: usize) -> u64 {
        self.seed.wrapping_add(t as u64)
    }

    /// The trials this shard runs, ascending.
    pub fn my_trials(&self) -> Vec<usize> {
        (0..self.trials).filter(|t| self.shard.has(*t)).collect()
    }
}

/// A deterministic slice of the trials: shard `index` of `count` (1-based, `--shard i/n`) runs
/// the trials `t` with `t mod n = i − 1`, so shards are balanced and any `n` machines cover
/// every trial exactly once.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole study.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// Whether trial `t` is in this shard.
    pub fn has(&self, t: usize) -> bool {
        t % self.count == self.index - 1
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `i/n` with `1 ≤ i ≤ n`.
    ///
    /// ```
    /// let s: armcal_study::Shard = "2/3".parse().unwrap();
    /// assert_eq!((s.index, s.count), (2, 3));
    /// assert!(s.has(1) && s.has(4) && !s.has(0));
    /// assert!("0/3".parse::<armcal_study::Shard>().is_err());
    /// assert!("4/3".parse::<armcal_study::Shard>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let expected = || format!("expected i/n with 1 ≤ i ≤ n (e.g. 2/4), got `{s}`");
        let (i, n) = s.split_once('/').ok_or_else(expected)?;
        let index: usize = i.trim().parse().map_err(|_| expected())?;
        let count: usize = n.trim().parse().map_err(|_| expected())?;
        if index == 0 || count == 0 || index > count {
            return Err(expected());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}
