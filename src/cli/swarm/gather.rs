//! The world of `podsearch swarm`: it starts one agent process per robot, listens to them
//! as the Zenoh router they connect to, and turns what they report into the iterations of a
//! run ([`Simulation::replay`]): the true map, the records, the figures, as `podsearch run`
//! writes them. It never tells a robot where to go; it only listens, starts them, calls the
//! settle rounds at the end, and kills the processes `--kill` names.

use super::bus::{self, Count, Endpoints, Final, From, Inbox, Report};
use super::Kill;
use crate::agent::links::Links;
use crate::cli::run::comm::{Agents, CommSummary, SETTLE_ROUNDS};
use crate::cli::run::{World, MANIFEST};
use crate::error::{Error, Result};
use crate::params::Coordination;
use crate::scenario::Scenario;
use crate::sim::{CommCounts, Drive, IterationRecord, Simulation};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The longest one iteration (or settle round) may take before the swarm gives up.
const STEP_TIMEOUT: Duration = Duration::from_secs(600);

/// A robot the swarm lost: its agent went silent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lost {
    /// The robot.
    pub robot: u32,
    /// The iteration from which on it was gone.
    pub iteration: u32,
    /// True when `--kill` killed it.
    pub killed: bool,
}

/// The world side of a swarm ([module docs](self)).
pub struct Gatherer {
    sc: Scenario,
    out: PathBuf,
    kills: Vec<Kill>,
    timeout: Duration,
    port: u16,
    links: Links,
    digest: u64,
    inbox: Option<Inbox>,
    children: Vec<(u32, Child)>,
    lost: Vec<Lost>,
    totals: CommCounts,
    /// Sensing records sent (a packet of an iteration carries its sender's record): what the
    /// agents can hold. A robot killed between its report and its packet made a record the
    /// world counts but nobody holds.
    sent: u64,
}

impl Gatherer {
    /// The world of a swarm of `sc` (decentralized) writing into `out`.
    pub fn new(
        sc: &Scenario,
        out: &Path,
        kills: Vec<Kill>,
        timeout: Duration,
        port: u16,
    ) -> Result<Gatherer> {
        Ok(Gatherer {
            sc: sc.clone(),
            out: out.to_path_buf(),
            kills,
            timeout,
            port,
            links: Links::of(&sc.params, &sc.comm_cuts),
            digest: crate::agent::scenario_digest(sc),
            inbox: None,
            children: Vec::new(),
            lost: Vec::new(),
            totals: CommCounts::default(),
            sent: 0,
        })
    }

    /// The robots lost so far.
    pub fn lost(&self) -> &[Lost] {
        &self.lost
    }

    /// Opens the router, starts the agents and waits until each said hello.
    fn launch(&mut self) -> Result<()> {
        let port = match self.port {
            0 => std::net::TcpListener::bind("127.0.0.1:0")
                .and_then(|l| l.local_addr())
                .map_err(|e| Error::Usage(format!("swarm: finding a free localhost port: {e}")))?
                .port(),
            p => p,
        };
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let n = self.sc.robots.len();
        let ends = Endpoints {
            mode: "router",
            listen: vec![endpoint.clone()],
            connect: Vec::new(),
        };
        let inbox = Inbox::open(&ends, self.digest, n, From::Swarm, self.timeout)?;
        let exe = std::env::current_exe()
            .map_err(|e| Error::Usage(format!("swarm: finding its own executable: {e}")))?;
        for id in 0..n as u32 {
            let dir = self.out.join("agents").join(format!("robot-{id}"));
            let mut cmd = Command::new(&exe);
            // its own process group: a Ctrl-C reaches the swarm, which stops its agents itself
            #[cfg(unix)]
            std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
            let child = cmd
                .arg("agent")
                .arg("--manifest")
                .arg(self.out.join(MANIFEST))
                .args([
                    "--robot",
                    &id.to_string(),
                    "--connect",
                    &endpoint,
                    "--swarm",
                ])
                .arg("--heartbeat-timeout")
                .arg(self.timeout.as_secs_f64().to_string())
                .arg("--out")
                .arg(&dir)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .spawn()
                .map_err(|e| Error::Usage(format!("swarm: starting robot {id}'s agent: {e}")))?;
            self.children.push((id, child));
        }
        let mut inbox = inbox;
        let start = Instant::now();
        while !(0..n as u32).all(|id| inbox.present(id)) {
            for (id, c) in &mut self.children {
                if let Ok(Some(status)) = c.try_wait() {
                    return Err(Error::Usage(format!(
                        "swarm: robot {id}'s agent ended ({status}) before it said hello (its error is above)"
                    )));
                }
            }
            if start.elapsed().as_secs_f64() > super::START_TIMEOUT {
                return Err(Error::Usage(format!(
                    "swarm: not every agent said hello within {} s",
                    super::START_TIMEOUT
                )));
            }
            inbox.pump(Duration::from_millis(20));
        }
        inbox.put("swarm/start", Vec::new())?;
        self.inbox = Some(inbox);
        Ok(())
    }

    /// Kills the agents `--kill` names for iteration `t`.
    fn kill_due(&mut self, t: u32) {
        let due: Vec<u32> = self
            .kills
            .iter()
            .filter(|k| k.iteration == t)
            .map(|k| k.robot)
            .collect();
        for (id, c) in &mut self.children {
            if due.contains(id) {
                let _ = c.kill(); // SIGKILL on Unix
                eprintln!("swarm: killed robot {id}'s agent (SIGKILL) at iteration {t}");
            }
        }
    }

    /// Waits until each of `ids` has a message in `have` or is lost.
    fn wait_all(
        &mut self,
        what: &str,
        ids: &[u32],
        have: impl Fn(&Inbox, u32) -> bool,
    ) -> Result<()> {
        let inbox = self.inbox.as_mut().expect("launched");
        inbox.wait(what, false, STEP_TIMEOUT, |i| {
            ids.iter().all(|&id| i.lost[id as usize] || have(i, id))
        })
    }

    /// The message counts of the packets of tick `t` sent at search time `now` by the robots
    /// at `at`, as the link model in one process counts them.
    fn count_links(&mut self, t: u32, now: f64, at: &[(u32, [f64; 2])]) -> CommCounts {
        let inbox = self.inbox.as_mut().expect("launched");
        let mut c = CommCounts::default();
        for &(from, p) in at {
            let Some(bytes) = inbox.packets.remove(&(t, from)) else {
                continue;
            };
            self.sent += 1;
            for &(to, q) in at {
                if to == from {
                    continue;
                }
                if !self.links.up(&self.sc.grid, p, q) || self.links.cut(now, from, to) {
                    c.out_of_range += 1;
                    continue;
                }
                c.messages += 1;
                c.bytes += bytes.len() as u64;
                c.lost += self.links.lost(t, from, to) as u64;
            }
        }
        c
    }

    /// The robots of `sim` still there: active and not lost.
    fn alive(&self, sim: &Simulation) -> Vec<u32> {
        let inbox = self.inbox.as_ref().expect("launched");
        sim.robots()
            .iter()
            .map(|r| r.id)
            .filter(|&id| !inbox.lost[id as usize])
            .collect()
    }

    /// Stops every agent process still running (after `grace`).
    fn reap(&mut self, grace: Duration) {
        let start = Instant::now();
        for (_, c) in &mut self.children {
            while start.elapsed() < grace {
                if let Ok(Some(_)) = c.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for Gatherer {
    fn drop(&mut self) {
        for (_, c) in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl World for Gatherer {
    fn build(
        &mut self,
        sc: &Scenario,
        backend: Box<dyn crate::backend::Backend>,
    ) -> Result<Simulation> {
        // the world holds the true map only: no agents of its own
        let mut world = sc.clone();
        world.params.coordination = Coordination::Central;
        Simulation::with_backend(&world, backend)
    }

    fn checkpoints(&self, _sim: &Simulation) -> bool {
        false // the agents' state is in their processes
    }

    fn step(&mut self, sim: &mut Simulation) -> Result<IterationRecord> {
        if self.inbox.is_none() {
            self.launch()?;
        }
        let t = sim.iteration();
        self.kill_due(t);
        // every robot of the world not failing now: those lost (now or before) leave it
        let expected: Vec<u32> = sim
            .robots()
            .iter()
            .map(|r| r.id)
            .filter(|&id| {
                !self
                    .sc
                    .failures
                    .iter()
                    .any(|f| f.robot == id && f.iteration == t)
            })
            .collect();
        self.wait_all(
            &format!("swarm: reports of iteration {t}"),
            &expected,
            |i, id| i.reports.contains_key(&(t, id)),
        )?;
        let inbox = self.inbox.as_mut().expect("launched");
        let mut reports = Vec::new();
        let mut lost_now = Vec::new();
        for &id in &expected {
            match inbox.reports.remove(&(t, id)) {
                Some(b) => reports.push(bus::json::<Report>(&b).ok_or_else(|| {
                    Error::Usage(format!(
                        "swarm: robot {id}'s report of iteration {t} is not a report"
                    ))
                })?),
                None => lost_now.push(id),
            }
        }
        let at: Vec<(u32, [f64; 2])> = reports
            .iter()
            .map(|r| (r.drive.id, *r.drive.path.last().unwrap_or(&[0.0, 0.0])))
            .collect();
        let senders: Vec<u32> = at.iter().map(|a| a.0).collect();
        self.wait_all(
            &format!("swarm: packets of iteration {t}"),
            &senders,
            |i, id| i.packets.contains_key(&(t, id)),
        )?;
        let most = reports.iter().map(|r| r.drive.steps).max().unwrap_or(1);
        let sent_at = sim.time() + most.max(1) as f64 * sim.params().dt;
        let mut c = self.count_links(t, sent_at, &at);
        let mut dead = vec![false; self.sc.robots.len()];
        for r in &reports {
            c.delivered += r.delivered;
            c.rejected += r.rejected;
            c.frozen += r.frozen as u32;
            for &d in &r.dead {
                if let Some(x) = dead.get_mut(d as usize) {
                    *x = true;
                }
            }
        }
        c.taken_for_failed = dead.iter().filter(|&&d| d).count() as u32;
        for &id in &lost_now {
            let killed = self.kills.iter().any(|k| k.robot == id && k.iteration <= t);
            let status = self
                .children
                .iter_mut()
                .find(|(c, _)| *c == id)
                .and_then(|(_, c)| c.try_wait().ok().flatten())
                .map_or(String::new(), |s| format!(", its process ended: {s}"));
            eprintln!(
                "swarm: robot {id} went silent (no heartbeat for {:.1} s{status}) at iteration {t}; the others take over its region",
                self.timeout.as_secs_f64()
            );
            self.lost.push(Lost {
                robot: id,
                iteration: t,
                killed,
            });
        }
        let drives: Vec<Drive> = reports.into_iter().map(|r| r.drive).collect();
        let rec = sim.replay(&lost_now, &drives, Some(c))?.clone();
        let inbox = self.inbox.as_mut().expect("launched");
        inbox.set_floor(t + 1);
        inbox.put(&format!("swarm/ack/{t}"), Vec::new())?;
        self.totals.add(&c);
        Ok(rec)
    }

    fn finish(
        &mut self,
        sim: &mut Simulation,
        out: &Path,
        final_pod: &[f32],
        robot_iterations: u64,
    ) -> Result<Option<Agents>> {
        if self.inbox.is_none() {
            return Ok(None);
        }
        let n = sim.iteration();
        if n < sim.params().iterations as u32 {
            // interrupted: the agents are mid-search; nothing to settle
            self.reap(Duration::ZERO);
            return Ok(None);
        }
        let alive = self.alive(sim);
        let sent = self.sent;
        let complete = |g: &Gatherer, tick: u32| {
            let i = g.inbox.as_ref().expect("launched");
            alive.iter().all(|&id| {
                i.lost[id as usize]
                    || i.counts
                        .get(&(tick, id))
                        .and_then(|b| bus::json::<Count>(b))
                        .is_some_and(|c| c.records == sent)
            })
        };
        let mut rounds = 0;
        loop {
            let tick = n + rounds;
            self.wait_all(
                &format!("swarm: counts of settle round {rounds}"),
                &alive,
                |i, id| i.counts.contains_key(&(tick, id)),
            )?;
            if complete(self, tick) || rounds >= SETTLE_ROUNDS {
                break;
            }
            rounds += 1;
            self.inbox.as_mut().expect("launched").set_floor(tick + 1);
            let inbox = self.inbox.as_mut().expect("launched");
            inbox.put(&format!("swarm/round/{rounds}"), Vec::new())?;
        }
        let inbox = self.inbox.as_mut().expect("launched");
        inbox.put("swarm/end", Vec::new())?;
        self.wait_all("swarm: the agents' finals", &alive, |i, id| {
            i.finals.contains_key(&id)
        })?;
        let world = super::map_sha256(final_pod);
        let inbox = self.inbox.as_ref().expect("launched");
        let finals: Vec<Final> = alive
            .iter()
            .filter_map(|id| inbox.finals.get(id).and_then(|b| bus::json::<Final>(b)))
            .collect();
        self.reap(Duration::from_secs(10));
        let per = robot_iterations.max(1) as f64;
        let t = self.totals;
        Ok(Some((
            CommSummary {
                totals: t,
                messages_per_robot_iteration: t.messages as f64 / per,
                bytes_per_robot_iteration: t.bytes as f64 / per,
                settle_rounds: rounds,
                settled: finals.len() == alive.len() && finals.iter().all(|f| f.records == sent),
                agents_equal_to_world: finals.iter().filter(|f| f.map_sha256 == world).count(),
                agents: finals.len(),
            },
            vec![out.join("agents")],
        )))
    }
}
