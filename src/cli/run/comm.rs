//! Decentralized runs on the command line: the flags (`--decentralized`, `--comm-range`,
//! `--latency`, `--loss`, `--comm-timeout`, `--line-of-sight`), the agents' final maps
//! (`agents/robot-I/final_pod.npy`) and the message totals of `metrics.json`.

use crate::error::{Error, Result};
use crate::params::Value;
use crate::sim::{CommCounts, Simulation};
use std::path::{Path, PathBuf};

/// Most exchange rounds after the search before the agents' maps are written.
pub const SETTLE_ROUNDS: u32 = 1000;

/// The link flags of `run` (each an override of the scenario's `[search]`).
#[derive(Clone, Debug, Default, PartialEq, clap::Args, serde::Serialize, serde::Deserialize)]
pub struct CommFlags {
    /// Run each robot as its own agent with its own map, talking over the link model
    /// (search.coordination = "decentralized").
    #[arg(long)]
    #[serde(default)]
    pub decentralized: bool,
    /// Radio range in cells (search.comm_range; `inf`: unlimited).
    #[arg(long, value_name = "CELLS", allow_negative_numbers = true)]
    #[serde(default)]
    pub comm_range: Option<f64>,
    /// Time a message takes, time units (search.comm_latency).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    #[serde(default)]
    pub latency: Option<f64>,
    /// Probability that one message on one link is lost (search.comm_loss).
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    #[serde(default)]
    pub loss: Option<f64>,
    /// A robot not heard of for this long is taken for failed (search.comm_timeout; `inf`:
    /// never).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    #[serde(default)]
    pub comm_timeout: Option<f64>,
    /// Walls block links (search.comm_model = "sight").
    #[arg(long)]
    #[serde(default)]
    pub line_of_sight: bool,
}

impl CommFlags {
    /// The flags given, as (flag, `[search]` parameter, value), for
    /// [`super::RunManifest::scenario`]'s one override loop.
    pub fn overrides(&self) -> Vec<(&'static str, &'static str, Value<'static>)> {
        let mut v = Vec::new();
        if self.decentralized {
            v.push((
                "decentralized",
                "coordination",
                Value::Text("decentralized"),
            ));
        }
        if self.line_of_sight {
            v.push(("line-of-sight", "comm_model", Value::Text("sight")));
        }
        for (flag, name, x) in [
            ("comm-range", "comm_range", self.comm_range),
            ("latency", "comm_latency", self.latency),
            ("loss", "comm_loss", self.loss),
            ("comm-timeout", "comm_timeout", self.comm_timeout),
        ] {
            if let Some(x) = x {
                v.push((flag, name, Value::Float(x)));
            }
        }
        v
    }
}

/// The message totals of a decentralized run in `metrics.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CommSummary {
    /// Sums over the iterations (`taken_for_failed`: the most at once).
    pub totals: CommCounts,
    /// Packets each robot sent per iteration, on average.
    pub messages_per_robot_iteration: f64,
    /// Bytes each robot sent per iteration, on average.
    pub bytes_per_robot_iteration: f64,
    /// Exchange rounds after the search until every agent held every record.
    pub settle_rounds: u32,
    /// True when every agent held every record after them.
    pub settled: bool,
    /// Agents whose final map equals the simulation's, bit for bit.
    pub agents_equal_to_world: usize,
    /// Agents still active at the end.
    pub agents: usize,
}

/// What the end of a run with agents gives: its message summary and the files written (`None`:
/// no agents).
pub type Agents = (CommSummary, Vec<PathBuf>);

/// After a decentralized search: the exchange rounds, then each active agent's map as
/// `out/agents/robot-I/final_pod.npy`; returns the summary and the files written.
pub fn finish_agents(
    sim: &mut Simulation,
    out: &Path,
    world: &[f32],
    robot_iterations: u64,
) -> Result<Option<Agents>> {
    let Some(totals) = sim.comm_totals() else {
        return Ok(None);
    };
    let (settle_rounds, settled) = sim.settle_agents(SETTLE_ROUNDS)?;
    let (w, h) = (sim.grid().width, sim.grid().height);
    let ids: Vec<u32> = sim.agents().iter().flatten().map(|a| a.id()).collect();
    let mut files = Vec::new();
    let mut equal = 0;
    for &id in &ids {
        let map = sim.agent_map(id)?.expect("active agent");
        equal += (map
            .iter()
            .map(|v| v.to_bits())
            .eq(world.iter().map(|v| v.to_bits()))) as usize;
        let dir = out.join("agents").join(format!("robot-{id}"));
        super::super::create_dir(&dir)?;
        super::write_npy(&dir.join("final_pod.npy"), &[h, w], &map)?;
    }
    files.push(out.join("agents"));
    let per = robot_iterations.max(1) as f64;
    Ok(Some((
        CommSummary {
            messages_per_robot_iteration: totals.messages as f64 / per,
            bytes_per_robot_iteration: totals.bytes as f64 / per,
            totals,
            settle_rounds,
            settled,
            agents_equal_to_world: equal,
            agents: ids.len(),
        },
        files,
    )))
}

/// `compare`'s overrides (`search.KEY`, value) and its `--sweep`, from [`CompareCommFlags`].
pub type Resolved = (Vec<(&'static str, String)>, Option<String>);

/// The link flags of `compare`: one value is an override of every run, a list
/// (`--comm-range 4,8,16,inf`) a sweep over it (`--sweep search.comm_range=...`).
#[derive(Clone, Debug, Default, PartialEq, clap::Args)]
pub struct CompareCommFlags {
    /// Every run decentralized (search.coordination = "decentralized"; or per entry
    /// `NAME@decentralized`).
    #[arg(long)]
    pub decentralized: bool,
    /// Radio range in cells (search.comm_range); a list sweeps it.
    #[arg(long, value_name = "CELLS[,CELLS...]")]
    pub comm_range: Option<String>,
    /// Message loss probability (search.comm_loss); a list sweeps it.
    #[arg(long, value_name = "P[,P...]")]
    pub loss: Option<String>,
}

impl CompareCommFlags {
    /// The overrides (`search.KEY`, value) these flags give, and the `--sweep` to run (`sweep`,
    /// or the one list among these flags; two sweeps are refused).
    pub fn resolve(&self, sweep: Option<&str>) -> Result<Resolved> {
        let mut fixed = Vec::new();
        let mut study = sweep.map(str::to_string);
        if self.decentralized {
            fixed.push(("search.coordination", "decentralized".to_string()));
        }
        for (flag, key, v) in [
            ("comm-range", "search.comm_range", &self.comm_range),
            ("loss", "search.comm_loss", &self.loss),
        ] {
            let Some(v) = v else { continue };
            if !v.contains(',') {
                fixed.push((key, v.trim().to_string()));
                continue;
            }
            if let Some(other) = &study {
                return Err(Error::Usage(format!(
                    "--{flag} {v}: a list sweeps {key}, and the compare already sweeps `{other}` (one sweep at a time)"
                )));
            }
            study = Some(format!("{key}={v}"));
        }
        Ok((fixed, study))
    }
}
