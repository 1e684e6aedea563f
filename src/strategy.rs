//! Search strategies: the paper's algorithm ([`Strategy::VoronoiMc`]) and the baselines it is
//! compared against (`podsearch compare`). Every strategy drives its robots with the same
//! control law ([`crate::control`]) on a navigation function ([`crate::navfn`]) over the
//! region it searches, senses the same way ([`crate::sensing`]) and is deterministic per seed.
//!
//! | strategy | goal of robot `i` each iteration | region it moves in |
//! |---|---|---|
//! | [`Strategy::VoronoiMc`] | the best reachable Monte Carlo sample of `M` over `D_i` (paper) | `D_i` |
//! | [`Strategy::VoronoiArgmax`] | the exact maximum of `M` over `D_i` (ties: lowest cell index) | `D_i` |
//! | [`Strategy::Lawnmower`] | the next end of a boustrophedon lane (spacing `2R`) of its initial cell | its initial `D_i` |
//! | [`Strategy::Lloyd`] | the free cell of `D_i` nearest the `M`-weighted centroid of `D_i` | `D_i` |
//! | [`Strategy::Greedy`] | the reachable cell of highest `M` in the whole free space | free space |
//! | [`Strategy::Random`] | a uniformly random reachable free cell | free space |

use std::fmt;
use std::str::FromStr;

/// How the robots choose their goals.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// The paper's algorithm: Voronoi partition, Monte Carlo goal, navigation function.
    #[default]
    VoronoiMc,
    /// The same partition and navigation; the goal is the exact maximum of `M` over `D_i`.
    VoronoiArgmax,
    /// Exhaustive sweep: each robot mows its own initial Voronoi cell, lanes `2R` apart.
    Lawnmower,
    /// Gradient-type coverage (Cortes et al.): toward the `M`-weighted centroid of `D_i`.
    Lloyd,
    /// No partition: every robot heads for the reachable cell of highest `M`.
    Greedy,
    /// No partition: random reachable goals in free space.
    Random,
}

impl Strategy {
    /// Every strategy, in the order `compare` lists them.
    pub const ALL: [Strategy; 6] = [
        Strategy::VoronoiMc,
        Strategy::VoronoiArgmax,
        Strategy::Lawnmower,
        Strategy::Lloyd,
        Strategy::Greedy,
        Strategy::Random,
    ];

    /// The command-line name (`voronoi-mc`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Strategy::VoronoiMc => "voronoi-mc",
            Strategy::VoronoiArgmax => "voronoi-argmax",
            Strategy::Lawnmower => "lawnmower",
            Strategy::Lloyd => "lloyd",
            Strategy::Greedy => "greedy",
            Strategy::Random => "random",
        }
    }

    /// True when each robot stays in its own Voronoi cell (so robots never share a cell).
    pub fn is_partitioned(self) -> bool {
        !matches!(self, Strategy::Greedy | Strategy::Random)
    }
}

impl fmt::Display for Strategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Strategy {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Strategy::ALL
            .into_iter()
            .find(|x| x.name() == s.trim())
            .ok_or_else(|| {
                let names: Vec<&str> = Strategy::ALL.iter().map(|x| x.name()).collect();
                format!("unknown strategy {s:?} (one of: {})", names.join(", "))
            })
    }
}
