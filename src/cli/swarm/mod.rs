//! Robots as processes over Zenoh (feature `zenoh`): `podsearch agent` runs one robot's
//! on-board loop as its own process ([`agent`]); `podsearch swarm` starts one agent process
//! per robot on this machine, listens to them as a Zenoh router on localhost and writes their
//! search into a run directory with the same files as `podsearch run` ([`gather`]). Keys,
//! payloads and heartbeats are in [`bus`].

pub(crate) mod agent;
pub mod bus;
pub(crate) mod gather;

pub use gather::Lost;

use super::run::comm::CommFlags;
use super::run::RunManifest;
use crate::backend::BackendChoice;
use crate::error::{Error, Result};
use crate::scenario::{Failure, Scenario};
use crate::strategy::BuiltIn;
use sha2::Digest;
use std::path::PathBuf;
use std::time::Duration;

/// The default heartbeat timeout, seconds.
pub const HEARTBEAT_TIMEOUT: f64 = 3.0;
/// How long agents may take to start and say hello, seconds (the default of `agent
/// --start-timeout`, and the swarm's wait for its agents).
pub const START_TIMEOUT: f64 = 120.0;

/// The scenario options `agent` and `swarm` share (each an override of the file, as in
/// `podsearch run`).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct ScenarioFlags {
    /// Seed override.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Iterations override.
    #[arg(long)]
    pub iterations: Option<usize>,
    /// How the robots choose their goals (voronoi-mc, voronoi-argmax, voronoi-rate, lloyd).
    #[arg(long, value_name = "NAME", default_value = "voronoi-mc")]
    pub strategy: String,
    /// A robot that fails at an iteration (ROBOT@ITERATION; repeatable): its agent stops.
    #[arg(long, value_name = "ROBOT@ITERATION")]
    pub fail: Vec<String>,
    /// The link model.
    #[command(flatten)]
    pub comm: CommFlags,
}

impl ScenarioFlags {
    /// The manifest of `scenario` with these overrides (always decentralized).
    pub fn manifest(&self, scenario: &std::path::Path) -> Result<RunManifest> {
        let strategy: BuiltIn =
            self.strategy
                .parse()
                .map_err(|e: crate::strategy::UnknownStrategy| {
                    Error::Usage(format!("--strategy: {e}"))
                })?;
        crate::agent::check_strategy(strategy.name())?;
        let mut failures = Vec::new();
        for f in &self.fail {
            failures.push(super::run::parse_failure(f)?);
        }
        let abs = std::fs::canonicalize(scenario).map_err(|e| Error::io(scenario, e))?;
        let mut comm = self.comm.clone();
        comm.decentralized = true;
        Ok(RunManifest {
            scenario: abs,
            seed: self.seed,
            iterations: self.iterations,
            failures,
            strategy,
            comm,
            ..RunManifest::default()
        })
    }
}

/// The arguments of `podsearch agent`.
#[derive(Clone, Debug, clap::Args)]
pub struct AgentArgs {
    /// Scenario file (TOML); every robot's agent must load the same one with the same
    /// options (their messages carry its digest).
    #[arg(required_unless_present = "manifest", conflicts_with = "manifest")]
    pub scenario: Option<PathBuf>,
    /// A run's `run.json` instead of a scenario and options (what `swarm` gives its agents;
    /// the scenario options below are then not used).
    #[arg(long, value_name = "RUN_JSON")]
    pub manifest: Option<PathBuf>,
    /// The robot this process is (its id: its index in the scenario).
    #[arg(long, value_name = "I")]
    pub robot: u32,
    /// Zenoh endpoint to connect to (a router: tcp/HOST:7447; repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Zenoh endpoint to listen on (with --mode peer; repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Zenoh mode: client (through a router) or peer.
    #[arg(long, default_value = "client", value_parser = ["client", "peer"])]
    pub mode: String,
    /// Write the agent's final map to DIR/final_pod.npy.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A robot silent this long (seconds) is taken for gone.
    #[arg(long, value_name = "SECONDS", default_value_t = HEARTBEAT_TIMEOUT)]
    pub heartbeat_timeout: f64,
    /// How long to wait for every robot's agent to say hello, seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = START_TIMEOUT)]
    pub start_timeout: f64,
    /// Started by `podsearch swarm` (waits for its start, settles when told).
    #[arg(long, hide = true)]
    pub swarm: bool,
    /// Scenario options.
    #[command(flatten)]
    pub flags: ScenarioFlags,
}

/// The arguments of `podsearch swarm`.
#[derive(Clone, Debug, clap::Args)]
pub struct SwarmArgs {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Output directory (the files of `podsearch run`, and agents/robot-I/final_pod.npy).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Backend of the world (the true map the robots' sweeps decay).
    #[arg(long, default_value = "cpu", value_parser = ["auto", "cpu", "gpu"])]
    pub backend: String,
    /// Kill robot ROBOT's agent process with SIGKILL when the search reaches ITERATION
    /// (repeatable): its computer dies; the others notice by its silence.
    #[arg(long, value_name = "ROBOT@ITERATION")]
    pub kill: Vec<String>,
    /// An agent silent this long (seconds) is taken for gone.
    #[arg(long, value_name = "SECONDS", default_value_t = HEARTBEAT_TIMEOUT)]
    pub heartbeat_timeout: f64,
    /// The localhost TCP port of the swarm's router (0: a free one).
    #[arg(long, default_value_t = 0)]
    pub port: u16,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_figures: bool,
    /// Scenario options.
    #[command(flatten)]
    pub flags: ScenarioFlags,
}

/// The SHA-256 (hex) of a map's `f32` bytes, little endian.
pub fn map_sha256(map: &[f32]) -> String {
    let mut h = sha2::Sha256::new();
    for v in map {
        h.update(v.to_le_bytes());
    }
    format!("{:x}", h.finalize())
}

/// Seconds as a [`Duration`], or an error naming `flag`.
fn seconds(flag: &str, s: f64) -> Result<Duration> {
    Duration::try_from_secs_f64(s)
        .ok()
        .filter(|d| !d.is_zero())
        .ok_or_else(|| {
            Error::Usage(format!(
                "--{flag} {s}: expected a positive number of seconds"
            ))
        })
}

/// `--heartbeat-timeout`: more than two heartbeats.
fn heartbeat_timeout(s: f64) -> Result<Duration> {
    let d = seconds("heartbeat-timeout", s)?;
    if d <= bus::HEARTBEAT * 2 {
        return Err(Error::Usage(format!(
            "--heartbeat-timeout {s}: must be more than two heartbeats ({} s)",
            (bus::HEARTBEAT * 2).as_secs_f64()
        )));
    }
    Ok(d)
}

/// `podsearch agent`: one robot's process; returns the line it prints at the end.
pub fn cmd_agent(a: AgentArgs) -> Result<String> {
    let manifest = match (&a.manifest, &a.scenario) {
        (Some(m), _) => {
            let bytes = std::fs::read(m).map_err(|e| Error::io(m, e))?;
            serde_json::from_slice::<RunManifest>(&bytes)
                .map_err(|e| Error::format(m, e.to_string()))?
        }
        (None, Some(s)) => a.flags.manifest(s)?,
        (None, None) => unreachable!("clap requires a scenario or --manifest"),
    };
    let sc = manifest.scenario()?;
    crate::sim::check_decentralized(&sc)?;
    let strategy = manifest.strategy;
    if a.connect.is_empty() && a.listen.is_empty() {
        return Err(Error::Usage(
            "agent: give --connect ENDPOINT (a Zenoh router, e.g. tcp/127.0.0.1:7447) or --listen ENDPOINT".into(),
        ));
    }
    let mode = if a.mode == "peer" { "peer" } else { "client" };
    let opts = agent::AgentOptions {
        robot: a.robot,
        strategy,
        ends: bus::Endpoints {
            mode,
            listen: a.listen.clone(),
            connect: a.connect.clone(),
        },
        heartbeat_timeout: heartbeat_timeout(a.heartbeat_timeout)?,
        swarm: a.swarm,
        out: a.out.clone(),
        start_timeout: seconds("start-timeout", a.start_timeout)?,
    };
    let s = agent::run_agent(&sc, opts)?;
    let end = if s.failed {
        format!("failed at iteration {} (scenario)", s.iterations)
    } else {
        format!("{} iterations", s.iterations)
    };
    Ok(format!(
        "robot {}: {end}, {} sensing records held{}",
        a.robot,
        s.records,
        if s.lost.is_empty() {
            String::new()
        } else {
            format!(", lost robots {:?}", s.lost)
        }
    ))
}

/// `podsearch swarm`: the run, its summary, and the robots lost on the way.
pub fn cmd_swarm(
    a: SwarmArgs,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> Result<(Scenario, super::run::RunSummary, Vec<gather::Lost>)> {
    let manifest = RunManifest {
        no_figures: a.no_figures,
        navfn_figures: super::run::RunOptions::new(&a.out).navfn_figures,
        ..a.flags.manifest(&a.scenario)?
    };
    let sc = manifest.scenario()?;
    crate::sim::check_decentralized(&sc)?;
    let mut kills = Vec::new();
    for k in &a.kill {
        let f = super::run::parse_failure(k).map_err(|_| {
            Error::Usage(format!(
                "--kill `{k}`: expected ROBOT@ITERATION (e.g. 2@10)"
            ))
        })?;
        if f.robot as usize >= sc.robots.len() {
            return Err(Error::Usage(format!(
                "--kill `{k}`: the scenario has {} robots",
                sc.robots.len()
            )));
        }
        if f.iteration as usize >= sc.params.iterations {
            return Err(Error::Usage(format!(
                "--kill `{k}`: the search has {} iterations (0 to {}), so it would never happen",
                sc.params.iterations,
                sc.params.iterations.saturating_sub(1)
            )));
        }
        kills.push(f);
    }
    let choice: BackendChoice = a.backend.parse()?;
    let backend =
        crate::backend::create_for(choice, Some(crate::backend::Workload::of(&sc)), &mut |m| {
            eprintln!("{m}")
        })?;
    let opts = super::run::RunOptions {
        figures: !a.no_figures,
        progress: true,
        stop,
        strategy: manifest.strategy,
        ..super::run::RunOptions::new(&a.out)
    };
    let mut world = gather::Gatherer::new(
        &sc,
        &a.out,
        kills,
        heartbeat_timeout(a.heartbeat_timeout)?,
        a.port,
    )?;
    let sum = super::run::run_world(&sc, backend, &opts, &manifest, &mut world)?;
    Ok((sc, sum, world.lost().to_vec()))
}

/// A `--kill` entry, for the gatherer.
pub(crate) type Kill = Failure;
