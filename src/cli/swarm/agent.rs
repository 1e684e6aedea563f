//! `podsearch agent`: one robot as its own process. Its [`Agent`] plans from what reached it,
//! the robot drives the built-in control law in its own region and senses along its path,
//! and everything it says goes over Zenoh ([`super::bus`]).
//!
//! Synchronous execution is kept with two barriers an iteration: after driving, an agent
//! waits for the others' reports (their steps give the iteration's length, the longest
//! drive, as in one process); after sending its packet it waits for the others' packets and
//! reads them, in sender order, when the next iteration starts. An agent not heard for the
//! heartbeat timeout is left out of both from then on, and its robot is, for the others, a
//! robot that went silent: they take it for failed after `comm_timeout` of search time and
//! take over its region ([`crate::agent`], "Taken for failed"). The link model of the
//! scenario (range, line of sight, latency, loss) is applied by each receiver to what it
//! takes in (a simulated radio over a real transport), with the same seeded losses as one
//! process, so a swarm computes what `run --decentralized` computes.

use super::bus::{self, Control, Count, Endpoints, Final, From, Inbox, Report};
use crate::agent::links::Links;
use crate::agent::{self, Agent};
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::sensing::SensingMode;
use crate::sim::{path_length, Config, Drive, Robot};
use crate::strategy::{Arrival, BuiltIn};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// How an agent process runs.
#[derive(Clone, Debug)]
pub struct AgentOptions {
    /// Its robot.
    pub robot: u32,
    /// Its strategy.
    pub strategy: BuiltIn,
    /// How it joins the network.
    pub ends: Endpoints,
    /// A robot (or the swarm) silent this long is taken for gone.
    pub heartbeat_timeout: Duration,
    /// Started by `podsearch swarm`: waits for its start, settles when told, says its final.
    pub swarm: bool,
    /// Where its final map goes (`final_pod.npy`), if anywhere.
    pub out: Option<PathBuf>,
    /// How long to wait for every robot's hello.
    pub start_timeout: Duration,
}

/// How an agent's run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentSummary {
    /// Iterations it planned.
    pub iterations: u32,
    /// True when its robot failed as the scenario says (it stopped there).
    pub failed: bool,
    /// Robots it lost (no heartbeat).
    pub lost: Vec<u32>,
    /// Sensing records it holds at the end.
    pub records: u64,
}

/// A packet waiting in the robot's radio: when it arrives, and its bytes.
struct Queued {
    arrival: f64,
    bytes: Vec<u8>,
}

/// One agent process's state.
struct Onboard {
    config: Arc<Config>,
    links: Links,
    agent: Agent,
    me: Robot,
    inbox: Inbox,
    queue: Vec<Queued>,
    opts: AgentOptions,
    now: f64,
    /// The iteration under way.
    iteration: u32,
}

/// Runs robot `opts.robot` of `sc` until the search's iterations are done (or its robot
/// fails as the scenario says).
pub fn run_agent(sc: &Scenario, opts: AgentOptions) -> Result<AgentSummary> {
    sc.validate()?;
    let config = Arc::new(Config::of(sc)?);
    let n = config.initial.len();
    if opts.robot as usize >= n {
        return Err(Error::Usage(format!(
            "--robot {}: the scenario has {n} robots (ids 0 to {})",
            opts.robot,
            n - 1
        )));
    }
    let digest = agent::scenario_digest(sc);
    let agent = Agent::with_config(Arc::clone(&config), digest, opts.robot, opts.strategy)?;
    let inbox = Inbox::open(
        &opts.ends,
        digest,
        n,
        From::Robot(opts.robot),
        opts.heartbeat_timeout,
    )?;
    let mut o = Onboard {
        links: Links::of(&sc.params, &sc.comm_cuts),
        me: config.initial[opts.robot as usize],
        agent,
        inbox,
        queue: Vec::new(),
        config,
        opts,
        now: 0.0,
        iteration: 0,
    };
    o.start()?;
    let iterations = o.config.params.iterations as u32;
    let fails_at = o
        .config
        .failures
        .iter()
        .filter(|f| f.robot == o.opts.robot)
        .map(|f| f.iteration)
        .min();
    for t in 0..iterations {
        o.iteration = t;
        if t > 0 {
            o.take_packets(t - 1)?;
        }
        o.keep_pace(t)?;
        if fails_at == Some(t) {
            return Ok(o.summary(true));
        }
        o.iterate(t)?;
    }
    if o.opts.swarm {
        o.settle(iterations)?;
    } else if iterations > 0 {
        o.take_packets(iterations - 1)?;
        o.deliver(f64::INFINITY);
    }
    o.write_final()?;
    Ok(o.summary(false))
}

impl Onboard {
    /// Waits until every robot said hello (and, in a swarm, for the start).
    fn start(&mut self) -> Result<()> {
        let n = self.config.initial.len() as u32;
        let swarm = self.opts.swarm;
        let what = format!(
            "robot {}: waiting for the other robots' agents to say hello",
            self.opts.robot
        );
        self.inbox.wait(&what, swarm, self.opts.start_timeout, |i| {
            (0..n).all(|id| i.present(id)) && (!swarm || i.started())
        })
    }

    /// In a swarm: waits until the swarm's world took in iteration `t - AHEAD` (it writes
    /// every iteration; an agent that ran further ahead would outrun what it keeps waiting).
    fn keep_pace(&mut self, t: u32) -> Result<()> {
        if !self.opts.swarm || t < bus::AHEAD {
            return Ok(());
        }
        let want = t - bus::AHEAD;
        let what = format!(
            "robot {}: the swarm taking in iteration {want}",
            self.opts.robot
        );
        self.inbox.wait(&what, true, Duration::MAX, |i| {
            i.acked().is_some_and(|a| a >= want)
        })
    }

    /// The robots expected to speak at iteration `t`: not failed by the scenario's schedule,
    /// not lost, not this one.
    fn expected(&self, t: u32) -> Vec<u32> {
        let me = self.opts.robot;
        (0..self.config.initial.len() as u32)
            .filter(|&id| id != me && !self.inbox.lost[id as usize])
            .filter(|&id| {
                !self
                    .config
                    .failures
                    .iter()
                    .any(|f| f.robot == id && f.iteration <= t)
            })
            .collect()
    }

    /// Waits for every expected robot's packet of `tick` (or its loss) and puts them, in
    /// sender order, through the link model into the radio's queue.
    fn take_packets(&mut self, tick: u32) -> Result<()> {
        let expect = self.expected(self.iteration.min(tick));
        let what = format!("robot {}: packets of tick {tick}", self.opts.robot);
        self.inbox
            .wait(&what, self.opts.swarm, Duration::MAX, |i| {
                expect
                    .iter()
                    .all(|&id| i.lost[id as usize] || i.packets.contains_key(&(tick, id)))
            })?;
        let got: Vec<(u32, Vec<u8>)> = expect
            .iter()
            .filter_map(|&id| self.inbox.packets.remove(&(tick, id)).map(|b| (id, b)))
            .collect();
        self.inbox.set_floor(tick + 1);
        let c = &self.config;
        let sent = self.now; // every packet of a tick is sent at the same search time
        for (from, bytes) in got {
            // the sender's position is in its packet; an unreadable packet is read (and
            // rejected) by the agent
            let at = agent::wire::decode(&bytes, self.agent_digest(), &c.grid, c.initial.len())
                .ok()
                .filter(|p| p.sender == from)
                .and_then(|p| p.states.iter().find(|e| e.id == from).map(|e| e.position));
            if let Some(p) = at {
                if !self.links.up(&c.grid, p, self.me.position)
                    || self.links.cut(sent, from, self.opts.robot)
                    || self.links.lost(tick, from, self.opts.robot)
                {
                    continue;
                }
            }
            self.queue.push(Queued {
                arrival: sent + self.links.latency,
                bytes,
            });
        }
        Ok(())
    }

    fn agent_digest(&self) -> u64 {
        self.agent.digest()
    }

    /// Reads every queued packet that has arrived by `now`; returns (read, rejected).
    fn deliver(&mut self, now: f64) -> (u64, u64) {
        let (ready, later): (Vec<Queued>, Vec<Queued>) = std::mem::take(&mut self.queue)
            .into_iter()
            .partition(|q| q.arrival <= now);
        self.queue = later;
        let mut rejected = 0;
        for q in &ready {
            rejected += self.agent.receive(&q.bytes).is_err() as u64;
        }
        (ready.len() as u64, rejected)
    }

    /// Iteration `t`: read, plan, drive, report, wait for the others' reports, move, send.
    fn iterate(&mut self, t: u32) -> Result<()> {
        let (delivered, rejected) = self.deliver(self.now);
        let plan = self.agent.plan(self.now, t, self.me)?;
        let c = &self.config;
        let id = self.opts.robot;
        let (mut path, mut track) = (Vec::new(), Vec::new());
        let cell = plan.choice.map(|ch| ch.cell);
        let ctl = &c.controls[id as usize];
        let (outcome, home) = crate::sim::drive_robot(
            &plan.field,
            &self.me,
            cell,
            c.grid.width,
            ctl,
            &mut path,
            &mut track,
        );
        let goal = plan.choice.map(|ch| ch.vertex);
        let dead = self
            .agent
            .known()
            .iter()
            .filter(|k| k.dead_since.is_some())
            .map(|k| k.entry.id)
            .collect();
        let drive = Drive {
            id,
            goal,
            cell,
            path,
            track,
            steps: outcome.steps,
            reached: outcome.reached,
            home,
        };
        let report = Report {
            drive,
            delivered,
            rejected,
            frozen: plan.frozen,
            dead,
        };
        self.inbox
            .put_json(&format!("robot/{id}/report/{t}"), &report)?;
        let most = self.wait_reports(t)?.max(outcome.steps);
        let dt = self.config.params.dt;
        let d = report.drive;
        self.now += most.max(1) as f64 * dt;
        self.me.position = *d.path.last().expect("start");
        self.me.home = d.home;
        let u_max = self.config.team[id as usize].u_max;
        self.agent.finish(Arrival {
            id,
            reached: d.reached,
            overhead: d
                .cell
                .map(|_| d.steps as f64 * dt - path_length(&d.track) / u_max),
        });
        let points = match self.config.params.sensing {
            SensingMode::Swept => d.track,
            SensingMode::AtGoal => vec![self.me.position],
        };
        let packet = self.agent.packet(self.now, t, self.me, points);
        self.inbox.put(
            &format!("robot/{id}/packet/{t}"),
            agent::wire::encode(&packet),
        )
    }

    /// Waits for every expected robot's report of iteration `t` (or its loss); returns the
    /// most control steps among them (0 when none).
    fn wait_reports(&mut self, t: u32) -> Result<u32> {
        let expect = self.expected(t);
        let what = format!("robot {}: reports of iteration {t}", self.opts.robot);
        self.inbox
            .wait(&what, self.opts.swarm, Duration::MAX, |i| {
                expect
                    .iter()
                    .all(|&id| i.lost[id as usize] || i.reports.contains_key(&(t, id)))
            })?;
        let mut most = 0;
        for &id in &expect {
            if let Some(b) = self.inbox.reports.remove(&(t, id)) {
                if let Some(r) = bus::json::<Report>(&b) {
                    most = most.max(r.drive.steps);
                }
            }
        }
        self.inbox.reports.retain(|&(k, _), _| k > t);
        Ok(most)
    }

    /// The exchange rounds after the search, as the swarm calls them: in round `r` (tick
    /// `iterations + r`), read what arrived, say how many records it holds, resend.
    fn settle(&mut self, iterations: u32) -> Result<()> {
        let id = self.opts.robot;
        let count = |a: &Agent| Count {
            records: a.records().count() as u64,
        };
        self.inbox.put_json(
            &format!("robot/{id}/count/{iterations}"),
            &count(&self.agent),
        )?;
        let step = self.links.latency + self.config.params.dt;
        let mut last = iterations.checked_sub(1);
        loop {
            let what = format!("robot {id}: the swarm's next settle round");
            self.inbox
                .wait(&what, true, Duration::MAX, |i| i.has_control())?;
            // the next round or the end, never another round ([`bus::Inbox::control`])
            let c = self.inbox.control().expect("waited for it");
            if let Some(k) = last {
                self.take_packets(k)?;
            }
            let Control::Round(r) = c else { break };
            // the same sum, in the same order, as the rounds of one process
            self.now += step;
            self.deliver(self.now);
            let tick = iterations + r;
            self.inbox
                .put_json(&format!("robot/{id}/count/{tick}"), &count(&self.agent))?;
            let p = self.agent.resend_packet(self.now, self.me);
            self.inbox.put(
                &format!("robot/{id}/packet/{tick}"),
                agent::wire::encode(&p),
            )?;
            last = Some(tick);
        }
        self.deliver(f64::INFINITY);
        Ok(())
    }

    /// Writes its map (`--out DIR`: `DIR/final_pod.npy`) and, in a swarm, says its final.
    fn write_final(&mut self) -> Result<()> {
        let map = self.agent.map()?;
        if let Some(dir) = &self.opts.out {
            crate::cli::create_dir(dir)?;
            let (w, h) = (self.config.grid.width, self.config.grid.height);
            crate::cli::write_npy(&dir.join("final_pod.npy"), &[h, w], &map)?;
        }
        if self.opts.swarm {
            let f = Final {
                records: self.agent.records().count() as u64,
                map_sha256: super::map_sha256(&map),
            };
            self.inbox
                .put_json(&format!("robot/{}/final", self.opts.robot), &f)?;
            // the message is on its way once put (blocking congestion control); a moment for the
            // session to flush it before the process ends
            std::thread::sleep(bus::HEARTBEAT * 2);
        }
        Ok(())
    }

    fn summary(&self, failed: bool) -> AgentSummary {
        AgentSummary {
            iterations: if failed || self.config.params.iterations == 0 {
                self.iteration
            } else {
                self.iteration + 1
            },
            failed,
            lost: (0..self.inbox.lost.len() as u32)
                .filter(|&id| self.inbox.lost[id as usize])
                .collect(),
            records: self.agent.records().count() as u64,
        }
    }
}
