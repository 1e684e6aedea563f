//! The Zenoh side of a swarm: key expressions, the session, heartbeats, and an inbox that
//! keeps what arrived until the loop asks for it, so that nothing an agent computes depends
//! on when a message arrived.
//!
//! Every key starts with `podsearch/v1/<scenario digest, 16 hex digits>/`, so two searches on
//! one router never mix ([`prefix`]); under it:
//!
//! | key | from | payload |
//! | --- | --- | --- |
//! | `robot/<id>/hello` | every agent, every [`HEARTBEAT`] | empty |
//! | `robot/<id>/report/<iteration>` | an agent, after it drove | JSON [`Report`] |
//! | `robot/<id>/packet/<tick>` | an agent, after each iteration and settle round | [`crate::agent::wire`] bytes |
//! | `robot/<id>/count/<tick>` | an agent in a swarm, in the settle rounds | JSON [`Count`] |
//! | `robot/<id>/final` | an agent in a swarm, at the end | JSON [`Final`] |
//! | `swarm/hello` | `podsearch swarm`, every [`HEARTBEAT`] | empty |
//! | `swarm/start` | `podsearch swarm`, once every agent said hello | empty |
//! | `swarm/ack/<iteration>` | `podsearch swarm`, when it took an iteration in (an agent runs at most [`AHEAD`] iterations ahead) | empty |
//! | `swarm/round/<r>` | `podsearch swarm`: settle round `r` | empty |
//! | `swarm/end` | `podsearch swarm`: no more rounds | empty |

use crate::error::{Error, Result};
use crate::sim::Drive;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

/// The version of the key expressions and payloads (the `v1` of every key).
pub const SCHEMA: u32 = 1;
/// How often every process says it is alive. Heartbeats and every other message of a swarm go
/// with `InteractiveHigh` priority and blocking congestion control: a flood of other traffic
/// on the router delays them but neither drops them nor overtakes them.
pub const HEARTBEAT: Duration = Duration::from_millis(200);
/// Messages kept waiting per robot and kind (reports, packets, counts): a few ticks ahead.
const KEPT_PER_ROBOT: usize = 16;
/// Ticks ahead of the floor ([`Inbox::set_floor`]) a message may be for.
const WINDOW: u32 = 12;
/// How many iterations an agent of a swarm may run ahead of the swarm's world.
pub const AHEAD: u32 = 4;
/// The most bytes a JSON payload may have.
const MAX_JSON: usize = 1 << 24;

/// The key prefix of the search with scenario digest `digest`.
pub fn prefix(digest: u64) -> String {
    format!("podsearch/v{SCHEMA}/{digest:016x}")
}

/// What an agent reports after it drove one iteration.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Report {
    /// The drive.
    pub drive: Drive,
    /// Packets it read before planning.
    pub delivered: u64,
    /// Of those, dropped as invalid.
    pub rejected: u64,
    /// It stayed for the taken-for-failed rule.
    pub frozen: bool,
    /// The robots it takes for failed.
    pub dead: Vec<u32>,
}

/// How many sensing records an agent holds after a settle round.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Count {
    /// Records held.
    pub records: u64,
}

/// An agent's last word in a swarm.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Final {
    /// Records held.
    pub records: u64,
    /// SHA-256 (hex) of its final map's `f32` bytes, little endian.
    pub map_sha256: String,
}

/// Who sent a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum From {
    /// Agent of robot `id`.
    Robot(u32),
    /// The `swarm` process.
    Swarm,
    /// A listener that says nothing (no heartbeat): a logger, a test.
    Observer,
}

/// A message, by key.
#[derive(Clone, Debug, PartialEq)]
enum Key {
    Hello(From),
    Report(u32, u32),
    Packet(u32, u32),
    Count(u32, u32),
    Final(u32),
    Start,
    Ack(u32),
    Round(u32),
    End,
}

impl Key {
    /// Who sends messages of this key.
    fn sender(&self) -> From {
        match self {
            Key::Hello(f) => *f,
            Key::Report(id, _) | Key::Packet(id, _) | Key::Count(id, _) | Key::Final(id) => {
                From::Robot(*id)
            }
            Key::Start | Key::Ack(_) | Key::Round(_) | Key::End => From::Swarm,
        }
    }
}

/// Reads a key below the prefix; `None` for anything else.
fn parse_key(rest: &str, robots: usize) -> Option<Key> {
    let parts: Vec<&str> = rest.split('/').collect();
    // plain decimal, no sign or leading zero: one spelling per number
    let num = |s: &str| {
        let canonical = !s.is_empty()
            && s.bytes().all(|b| b.is_ascii_digit())
            && (s == "0" || !s.starts_with('0'));
        canonical.then(|| s.parse::<u32>().ok()).flatten()
    };
    let robot = |s: &str| num(s).filter(|&id| (id as usize) < robots);
    Some(match parts.as_slice() {
        ["robot", id, "hello"] => Key::Hello(From::Robot(robot(id)?)),
        ["robot", id, "report", t] => Key::Report(robot(id)?, num(t)?),
        ["robot", id, "packet", t] => Key::Packet(robot(id)?, num(t)?),
        ["robot", id, "count", t] => Key::Count(robot(id)?, num(t)?),
        ["robot", id, "final"] => Key::Final(robot(id)?),
        ["swarm", "hello"] => Key::Hello(From::Swarm),
        ["swarm", "start"] => Key::Start,
        ["swarm", "round", r] => Key::Round(num(r)?),
        ["swarm", "ack", t] => Key::Ack(num(t)?),
        ["swarm", "end"] => Key::End,
        _ => return None,
    })
}

/// How a process joins the Zenoh network.
#[derive(Clone, Debug)]
pub struct Endpoints {
    /// `router`, `peer` or `client`.
    pub mode: &'static str,
    /// Endpoints to listen on (`tcp/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
}

/// Control messages from the swarm, in the order the swarm sends them ([`Inbox::control`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Settle round `r`.
    Round(u32),
    /// No more rounds.
    End,
}

/// One process's view of the swarm: its session, what arrived and who went silent.
pub struct Inbox {
    session: zenoh::Session,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    rx: mpsc::Receiver<(String, Vec<u8>)>,
    prefix: String,
    robots: usize,
    timeout: Duration,
    alive: Arc<AtomicBool>,
    /// When each robot's agent, and the swarm (last entry), last said hello (an empty
    /// payload on its hello key; `None`: never), set as messages arrive, on Zenoh's threads:
    /// a busy or flooded loop never takes a robot whose heartbeats are queued for gone. Other
    /// keys are no sign of life: a stranger's bytes under `robot/2/packet/0` before robot 2's
    /// agent subscribed once made the swarm start without it (that agent then waited for a
    /// start that had come and gone).
    heard: Arc<std::sync::Mutex<Vec<Option<Instant>>>>,
    /// Robots taken for gone: silent for `timeout` after they were heard.
    pub lost: Vec<bool>,
    started: bool,
    acked: Option<u32>,
    floor: u32,
    digest: u64,
    /// Reports by (iteration, robot).
    pub reports: BTreeMap<(u32, u32), Vec<u8>>,
    /// Packets by (tick, robot).
    pub packets: BTreeMap<(u32, u32), Vec<u8>>,
    /// Counts by (tick, robot).
    pub counts: BTreeMap<(u32, u32), Vec<u8>>,
    /// Finals by robot.
    pub finals: BTreeMap<u32, Vec<u8>>,
    /// Settle rounds announced and not yet taken: only the [`WINDOW`] rounds after the last
    /// one taken, each once, so that no flood of other round numbers crowds the next one out.
    rounds: std::collections::BTreeSet<u32>,
    /// The last settle round taken (0: none).
    round: u32,
    /// The swarm said there are no more rounds.
    ended: bool,
    /// Messages under the prefix that were not understood.
    pub junk: u64,
}

impl Inbox {
    /// Opens a Zenoh session at `ends`, subscribes to every key of the search `digest` and
    /// starts a heartbeat on `me`'s hello key.
    pub fn open(
        ends: &Endpoints,
        digest: u64,
        robots: usize,
        me: From,
        timeout: Duration,
    ) -> Result<Inbox> {
        let bad = |what: &str, e: zenoh::Error| Error::Usage(format!("zenoh: {what}: {e}"));
        let mut c = zenoh::Config::default();
        let json = |v: &[String]| serde_json::to_string(v).expect("strings");
        let set = |c: &mut zenoh::Config, k: &str, v: String| {
            c.insert_json5(k, &v)
                .map_err(|e| Error::Usage(format!("zenoh configuration {k} = {v}: {e}")))
        };
        set(&mut c, "mode", format!("\"{}\"", ends.mode))?;
        set(&mut c, "scouting/multicast/enabled", "false".into())?;
        set(&mut c, "listen/endpoints", json(&ends.listen))?;
        set(&mut c, "connect/endpoints", json(&ends.connect))?;
        let session = zenoh::open(c).wait().map_err(|e| {
            let what = format!(
                "opening a {} session (--listen {:?}, --connect {:?})",
                ends.mode, ends.listen, ends.connect
            );
            bad(&what, e)
        })?;
        let prefix = prefix(digest);
        let (tx, rx) = mpsc::channel();
        let heard = Arc::new(std::sync::Mutex::new(vec![None; robots + 1]));
        let (h, p) = (Arc::clone(&heard), format!("{prefix}/"));
        let subscriber = session
            .declare_subscriber(format!("{prefix}/**"))
            .callback(move |s| {
                let key = s.key_expr().as_str().to_string();
                let bytes = s.payload().to_bytes().into_owned();
                let hello = key.strip_prefix(&p).and_then(|r| parse_key(r, robots));
                if let (Some(Key::Hello(from)), true) = (hello, bytes.is_empty()) {
                    let slot = match from {
                        From::Robot(id) => id as usize,
                        _ => robots,
                    };
                    h.lock().expect("heard")[slot] = Some(Instant::now());
                }
                let _ = tx.send((key, bytes));
            })
            .wait()
            .map_err(|e| bad("subscribing", e))?;
        let alive = Arc::new(AtomicBool::new(true));
        let hello = match me {
            From::Robot(id) => Some(format!("{prefix}/robot/{id}/hello")),
            From::Swarm => Some(format!("{prefix}/swarm/hello")),
            From::Observer => None,
        };
        let (s, a) = (session.clone(), Arc::clone(&alive));
        // The heartbeat starts only once the subscriber is declared (Zenoh sends declarations
        // ahead of data on a link): whoever hears this hello can count on this process hearing
        // what it publishes next. The swarm's one `swarm/start` relies on it.
        if let Some(hello) = hello {
            std::thread::spawn(move || {
                while a.load(Ordering::SeqCst) {
                    let put = s
                        .put(&hello, Vec::<u8>::new())
                        .congestion_control(CongestionControl::Block)
                        .priority(Priority::InteractiveHigh);
                    if put.wait().is_err() {
                        break;
                    }
                    std::thread::sleep(HEARTBEAT);
                }
            });
        }
        Ok(Inbox {
            session,
            _subscriber: subscriber,
            rx,
            prefix,
            robots,
            timeout,
            alive,
            heard,
            lost: vec![false; robots],
            started: false,
            acked: None,
            floor: 0,
            digest,
            reports: BTreeMap::new(),
            packets: BTreeMap::new(),
            counts: BTreeMap::new(),
            finals: BTreeMap::new(),
            rounds: Default::default(),
            round: 0,
            ended: false,
            junk: 0,
        })
    }

    /// Publishes `bytes` under `key` (below the prefix).
    pub fn put(&self, key: &str, bytes: Vec<u8>) -> Result<()> {
        self.session
            .put(format!("{}/{key}", self.prefix), bytes)
            .congestion_control(CongestionControl::Block)
            .priority(Priority::InteractiveHigh)
            .wait()
            .map_err(|e| Error::Usage(format!("zenoh: publishing {key}: {e}")))
    }

    /// Publishes `value` as JSON under `key`.
    pub fn put_json(&self, key: &str, value: &impl serde::Serialize) -> Result<()> {
        self.put(key, serde_json::to_vec(value).expect("serialisable"))
    }

    /// When robot `id` (`None`: the swarm) was last heard.
    fn heard(&self, id: Option<u32>) -> Option<Instant> {
        let h = self.heard.lock().expect("heard");
        h[id.map_or(self.robots, |id| id as usize)]
    }

    /// Whether robot `id`'s agent was heard and is not lost.
    pub fn present(&self, id: u32) -> bool {
        self.heard(Some(id)).is_some() && !self.lost[id as usize]
    }

    /// Whether the swarm's start came.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Whether a control message from the swarm is waiting.
    pub fn has_control(&self) -> bool {
        self.rounds.contains(&(self.round + 1)) || self.ended
    }

    /// The next control message from the swarm, if one came: the round after the last one
    /// taken, else the end (the swarm ends after its last round, so a round it announced comes
    /// first whatever the order of arrival).
    pub fn control(&mut self) -> Option<Control> {
        if self.rounds.remove(&(self.round + 1)) {
            self.round += 1;
            Some(Control::Round(self.round))
        } else {
            self.ended.then_some(Control::End)
        }
    }

    /// Whether the swarm process was heard within the timeout.
    pub fn swarm_alive(&self) -> bool {
        self.heard(None).is_some_and(|t| t.elapsed() < self.timeout)
    }

    /// Takes in what arrives for up to `wait`, then marks robots silent for the timeout lost.
    pub fn pump(&mut self, wait: Duration) {
        let deadline = Instant::now() + wait;
        if let Ok((key, bytes)) = self.rx.recv_timeout(wait) {
            self.take(&key, bytes);
            // what else is there, but no longer than `wait`: a flood must not keep it here
            while Instant::now() < deadline {
                let Ok((key, bytes)) = self.rx.try_recv() else {
                    break;
                };
                self.take(&key, bytes);
            }
        }
        let heard = self.heard.lock().expect("heard").clone();
        for (id, h) in heard.iter().take(self.robots).enumerate() {
            if h.is_some_and(|t| t.elapsed() >= self.timeout) {
                self.lost[id] = true;
            }
        }
    }

    fn take(&mut self, key: &str, bytes: Vec<u8>) {
        let rest = key
            .strip_prefix(&self.prefix)
            .and_then(|k| k.strip_prefix('/'));
        let Some(k) = rest.and_then(|r| parse_key(r, self.robots)) else {
            self.junk += 1;
            return;
        };
        if let From::Robot(id) = k.sender() {
            // a lost robot stays lost: the others have moved on without it
            if self.lost[id as usize] {
                return;
            }
        }
        // what is kept waiting is bounded: only ticks from the floor on, a few ahead, the
        // first message that reads right for each key, at most KEPT_PER_ROBOT per robot
        if bytes.len() > MAX_JSON || !self.plausible(&k, &bytes) {
            self.junk += 1;
            return;
        }
        let taken = match k {
            Key::Hello(_) => true,
            Key::Report(id, t) => keep(&mut self.reports, (t, id), bytes),
            Key::Packet(id, t) => keep(&mut self.packets, (t, id), bytes),
            Key::Count(id, t) => keep(&mut self.counts, (t, id), bytes),
            Key::Final(id) => {
                self.finals.entry(id).or_insert(bytes);
                true
            }
            Key::Start => {
                self.started = true;
                true
            }
            Key::Ack(t) => {
                self.acked = self.acked.max(Some(t));
                true
            }
            Key::Round(r) if r > self.round && r - self.round <= WINDOW => self.rounds.insert(r),
            Key::Round(_) => false,
            Key::End => {
                self.ended = true;
                true
            }
        };
        self.junk += !taken as u64;
    }

    /// Whether a message under key `k` can be what it says: a tick within the window, a
    /// report of the robot its key names, a packet whose header names that robot.
    fn plausible(&self, k: &Key, bytes: &[u8]) -> bool {
        let window = |t: u32| t >= self.floor && t - self.floor < WINDOW;
        match *k {
            Key::Report(id, t) => {
                window(t) && json::<Report>(bytes).is_some_and(|r| r.drive.id == id)
            }
            Key::Packet(id, t) => {
                // magic, version, scenario digest, sender ([`crate::agent::wire`])
                window(t)
                    && bytes.len() >= 18
                    && &bytes[..4] == b"PODS"
                    && bytes[6..14] == self.digest.to_le_bytes()
                    && bytes[14..18] == id.to_le_bytes()
            }
            Key::Count(_, t) => window(t) && json::<Count>(bytes).is_some(),
            Key::Final(_) => json::<Final>(bytes).is_some(),
            // hellos and the swarm's words are empty
            Key::Hello(_) | Key::Start | Key::Ack(_) | Key::Round(_) | Key::End => bytes.is_empty(),
        }
    }

    /// Messages of ticks below `tick` are no longer wanted: dropped, and refused from now on.
    pub fn set_floor(&mut self, tick: u32) {
        self.floor = self.floor.max(tick);
        let f = self.floor;
        self.reports.retain(|&(t, _), _| t >= f);
        self.packets.retain(|&(t, _), _| t >= f);
        self.counts.retain(|&(t, _), _| t >= f);
    }

    /// The last iteration the swarm said it took in (`swarm/ack/<t>`).
    pub fn acked(&self) -> Option<u32> {
        self.acked
    }

    /// Pumps until `done` holds; an error naming `what` when the swarm (when `swarm`) goes
    /// silent, or after `limit`.
    pub fn wait(
        &mut self,
        what: &str,
        swarm: bool,
        limit: Duration,
        mut done: impl FnMut(&Inbox) -> bool,
    ) -> Result<()> {
        let start = Instant::now();
        loop {
            if done(self) {
                return Ok(());
            }
            if swarm && self.heard(None).is_some() && !self.swarm_alive() {
                return Err(Error::Usage(format!(
                    "{what}: the swarm process went silent (no heartbeat for {:.1} s)",
                    self.timeout.as_secs_f64()
                )));
            }
            if start.elapsed() > limit {
                return Err(Error::Usage(format!(
                    "{what}: nothing after {:.0} s",
                    limit.as_secs_f64()
                )));
            }
            self.pump(Duration::from_millis(20));
        }
    }
}

impl Drop for Inbox {
    fn drop(&mut self) {
        self.alive.store(false, Ordering::SeqCst);
    }
}

/// Keeps `bytes` under `key` (tick, robot) in `m` unless a message is there already (the first
/// one stays) or the robot has [`KEPT_PER_ROBOT`] waiting; whether it was kept.
fn keep(m: &mut BTreeMap<(u32, u32), Vec<u8>>, key: (u32, u32), bytes: Vec<u8>) -> bool {
    let waiting = m.keys().filter(|k| k.1 == key.1).count();
    if m.contains_key(&key) || waiting >= KEPT_PER_ROBOT {
        return false;
    }
    m.insert(key, bytes);
    true
}

/// Reads a JSON payload.
pub fn json<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Option<T> {
    serde_json::from_slice(bytes).ok()
}
