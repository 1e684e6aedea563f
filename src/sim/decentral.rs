//! Decentralized runs in one process (`search.coordination = "decentralized"`): the world
//! (true positions, the true map, sensing, hidden targets, records) stays the simulation's,
//! but each robot's goal and navigation field come from its own [`Agent`], which knows only
//! what reached it over the link model ([`crate::agent::links`]). After each iteration every
//! agent sends one packet to every robot its links reach; packets arrive after
//! `comm_latency` and are read when the next iteration starts.

use super::{Config, Robot, Simulation};
use crate::agent::links::Links;
use crate::agent::{self, wire, Agent};
use crate::error::{Error, Result};
use crate::params::{Coordination, Execution, Partition};
use crate::sensing::SensingMode;
use crate::strategy::{Arrival, BuiltIn, Choice};
use std::sync::Arc;

/// Message counts of one iteration of a decentralized run (the messages sent after it, the
/// ones read before it).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CommCounts {
    /// Packets put on a link (one per sender and receiver in range).
    pub messages: u64,
    /// Their bytes.
    pub bytes: u64,
    /// Packets lost on the way (`comm_loss`).
    pub lost: u64,
    /// Receivers out of range (or out of sight, or cut off by a `[[comm_cuts]]`) of a sender.
    pub out_of_range: u64,
    /// Packets read at the start of the iteration.
    pub delivered: u64,
    /// Packets read and dropped as invalid.
    pub rejected: u64,
    /// Robots that stayed for the taken-for-failed rule.
    pub frozen: u32,
    /// Robots some agent takes for failed.
    pub taken_for_failed: u32,
}

impl CommCounts {
    /// Adds iteration counts `c` to these totals (`taken_for_failed`: the most at once).
    pub fn add(&mut self, c: &CommCounts) {
        self.messages += c.messages;
        self.bytes += c.bytes;
        self.lost += c.lost;
        self.out_of_range += c.out_of_range;
        self.delivered += c.delivered;
        self.rejected += c.rejected;
        self.frozen += c.frozen;
        self.taken_for_failed = self.taken_for_failed.max(c.taken_for_failed);
    }
}

/// A packet on its way.
struct InFlight {
    arrival: f64,
    to: u32,
    bytes: Arc<Vec<u8>>,
}

/// The agents of a decentralized run and their messages in flight.
pub(crate) struct Swarm {
    config: Arc<Config>,
    digest: u64,
    links: Links,
    /// By robot id; `None` once its robot failed, or before the first plan.
    agents: Vec<Option<Agent>>,
    inflight: Vec<InFlight>,
    counts: CommCounts,
    /// The sums over the iterations so far (`taken_for_failed`: the most at once).
    totals: CommCounts,
}

impl Swarm {
    /// The swarm of `scenario`, or an error naming what decentralized runs do not support.
    pub(crate) fn new(scenario: &crate::Scenario) -> Result<Swarm> {
        check_decentralized(scenario)?;
        let p = &scenario.params;
        let config = Arc::new(Config::of(scenario)?);
        Ok(Swarm {
            digest: agent::scenario_digest(scenario),
            links: Links::of(p, &scenario.comm_cuts),
            agents: (0..scenario.robots.len()).map(|_| None).collect(),
            inflight: Vec::new(),
            counts: CommCounts::default(),
            totals: CommCounts::default(),
            config,
        })
    }

    /// Reads every packet that has arrived by `now`.
    fn deliver(&mut self, now: f64) {
        let (ready, later): (Vec<InFlight>, Vec<InFlight>) = std::mem::take(&mut self.inflight)
            .into_iter()
            .partition(|m| m.arrival <= now);
        self.inflight = later;
        for m in ready {
            if let Some(a) = self.agents[m.to as usize].as_mut() {
                self.counts.delivered += 1;
                if a.receive(&m.bytes).is_err() {
                    self.counts.rejected += 1;
                }
            }
        }
    }

    /// Sends `bytes` from robot `from` to every other robot of `at` its links reach, at `now`;
    /// `round` keys the losses.
    fn broadcast(&mut self, round: u32, from: u32, bytes: Vec<u8>, now: f64, at: &[Robot]) {
        let bytes = Arc::new(bytes);
        let me = at.iter().find(|r| r.id == from).expect("sender").position;
        for &Robot {
            id: to,
            position: p,
            ..
        } in at
        {
            if to == from {
                continue;
            }
            if !self.links.up(&self.config.grid, me, p) || self.links.cut(now, from, to) {
                self.counts.out_of_range += 1;
                continue;
            }
            self.counts.messages += 1;
            self.counts.bytes += bytes.len() as u64;
            if self.links.lost(round, from, to) {
                self.counts.lost += 1;
                continue;
            }
            self.inflight.push(InFlight {
                arrival: now + self.links.latency,
                to,
                bytes: Arc::clone(&bytes),
            });
        }
    }
}

impl Simulation {
    /// The agents of a decentralized run, by robot id (`None` for a failed robot's; empty in
    /// a centralized run).
    pub fn agents(&self) -> &[Option<Agent>] {
        self.swarm.as_ref().map_or(&[], |s| &s.agents)
    }

    /// Agent `id`'s own map (every record it holds applied), in a decentralized run.
    pub fn agent_map(&mut self, id: u32) -> Result<Option<Vec<f32>>> {
        let Some(s) = self.swarm.as_mut() else {
            return Ok(None);
        };
        match s.agents.get_mut(id as usize).and_then(|a| a.as_mut()) {
            Some(a) => a.map().map(Some),
            None => Ok(None),
        }
    }

    /// Exchange rounds after the search's last iteration, no robot moving, until every agent
    /// holds every record or `max_rounds` rounds passed: what a team does when it gathers
    /// after a search. Returns the rounds it took and whether every agent holds every record.
    pub fn settle_agents(&mut self, max_rounds: u32) -> Result<(u32, bool)> {
        let Some(mut swarm) = self.swarm.take() else {
            return Ok((0, true));
        };
        let step = swarm.links.latency + self.config.params.dt;
        let mut now = self.state.time;
        let mut rounds = 0;
        let total = self.state.records_made;
        let complete = |s: &Swarm| {
            s.agents
                .iter()
                .flatten()
                .all(|a| a.records().count() as u64 == total)
        };
        while !complete(&swarm) && rounds < max_rounds {
            rounds += 1;
            now += step;
            swarm.deliver(now);
            let round = self.state.iteration + rounds;
            for r in &self.state.robots {
                let Some(a) = swarm.agents[r.id as usize].as_mut() else {
                    continue;
                };
                let bytes = wire::encode(&a.resend_packet(now, *r));
                swarm.broadcast(round, r.id, bytes, now, &self.state.robots);
            }
        }
        swarm.deliver(f64::INFINITY);
        let done = complete(&swarm);
        self.swarm = Some(swarm);
        Ok((rounds, done))
    }

    /// The decentralized plan (stages 2-4 on board): reads the packets that have arrived, then
    /// each active robot's agent plans from its own view; their navigation fields become the
    /// simulation's.
    pub(super) fn plan_agents(&mut self) -> Result<Vec<Option<Choice>>> {
        let strategy: BuiltIn = self.strategy.name().parse().map_err(|_| {
            Error::Usage(format!(
                "strategy {} cannot run decentralized: agents run built-in strategies",
                self.strategy.name()
            ))
        })?;
        agent::check_strategy(strategy.name())?;
        let swarm = self.swarm.as_mut().expect("decentralized");
        swarm.counts = CommCounts::default();
        let now = self.state.time;
        let active: Vec<u32> = self.state.robots.iter().map(|r| r.id).collect();
        for (id, slot) in swarm.agents.iter_mut().enumerate() {
            if !active.contains(&(id as u32)) {
                *slot = None; // failed
            } else if slot.is_none() && self.state.iteration == 0 {
                *slot = Some(Agent::with_config(
                    Arc::clone(&swarm.config),
                    swarm.digest,
                    id as u32,
                    strategy,
                )?);
            }
        }
        swarm.deliver(now);
        let n = self.state.robots.len();
        self.work.fields.resize_with(n, Default::default);
        let mut choices = Vec::with_capacity(n);
        for (i, r) in self.state.robots.iter().enumerate() {
            let a = swarm.agents[r.id as usize].as_mut().expect("active");
            let plan = a.plan(now, self.state.iteration, *r)?;
            swarm.counts.frozen += plan.frozen as u32;
            self.work.fields[i] = plan.field;
            choices.push(plan.choice);
        }
        let mut failed = vec![false; swarm.agents.len()];
        for a in swarm.agents.iter().flatten() {
            for k in a.known() {
                failed[k.entry.id as usize] |= k.dead_since.is_some();
            }
        }
        swarm.counts.taken_for_failed = failed.iter().filter(|&&f| f).count() as u32;
        Ok(choices)
    }

    /// After the iteration is recorded: every agent keeps its own sensing record and sends its
    /// packet; the iteration's record gets the message counts.
    pub(super) fn exchange(&mut self) {
        let Some(mut swarm) = self.swarm.take() else {
            return;
        };
        let now = self.state.time;
        let seq = self.state.iteration - 1;
        let record = self.state.history.last_mut().expect("just recorded");
        for (i, r) in self.state.robots.iter().enumerate() {
            let Some(a) = swarm.agents[r.id as usize].as_mut() else {
                continue;
            };
            let points = match self.config.params.sensing {
                SensingMode::Swept => self.work.tracks[i].clone(),
                SensingMode::AtGoal => vec![*self.work.paths[i].last().expect("start")],
            };
            if let Some(rr) = record.robots.iter().find(|x| x.id == r.id) {
                a.finish(Arrival {
                    id: r.id,
                    reached: rr.reached,
                    overhead: rr.overhead,
                });
            }
            let bytes = wire::encode(&a.packet(now, seq, *r, points));
            swarm.broadcast(seq, r.id, bytes, now, &self.state.robots);
        }
        self.state.records_made += self.state.robots.len() as u64;
        record.comm = Some(swarm.counts);
        let c = swarm.counts;
        swarm.totals.add(&c);
        self.swarm = Some(swarm);
    }

    /// The message totals of a decentralized run so far (`None`: centralized): sums over the
    /// iterations, `taken_for_failed` the most at once.
    pub fn comm_totals(&self) -> Option<CommCounts> {
        self.swarm.as_ref().map(|s| s.totals)
    }
}

/// An error naming what decentralized runs do not support, if `scenario` asks for it.
pub(crate) fn check_decentralized(scenario: &crate::Scenario) -> Result<()> {
    let p = &scenario.params;
    let refuse = |what: &str| {
        Err(Error::Usage(format!(
            "search.coordination = \"decentralized\" {what} (crate::agent, \"Limits\")"
        )))
    };
    if p.execution != Execution::Sync {
        return refuse("runs synchronous execution only, not search.execution = \"async\"");
    }
    if p.partition != Partition::Euclidean {
        return refuse("runs the Euclidean partition only, not search.partition = \"geodesic\"");
    }
    if scenario.motion.is_some() {
        return refuse("does not run moving targets ([pod.motion]) yet");
    }
    Ok(())
}

/// The swarm of `scenario` when it is decentralized.
pub(super) fn swarm_of(scenario: &crate::Scenario) -> Result<Option<Swarm>> {
    match scenario.params.coordination {
        Coordination::Central => Ok(None),
        Coordination::Decentralized => Swarm::new(scenario).map(Some),
    }
}
