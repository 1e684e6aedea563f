//! The messages agents exchange, and their bytes (format version [`VERSION`]).
//!
//! One message is a [`Packet`]: what its sender knows of every robot (a state table, gossiped
//! on), which sensing records it holds (a digest) and sensing records. All numbers are little
//! endian:
//!
//! ```text
//! magic     4 bytes  "PODS"
//! version   u16      VERSION
//! scenario  u64      the scenario's digest (scenario_digest): other searches' messages are dropped
//! sender    u32      robot id
//! time      f64      search time it was sent at
//! states    u32 n, then n x { id u32, time f64, x f64, y f64, home u32, oldest f64,
//!                             dead u32 m, then m x u32 }
//! digest    u32 n, then n x u32   (per robot id: how many of its records, from iteration 0 on
//!                                  without a gap, the sender holds)
//! records   u32 n, then n x { robot u32, seq u32, time f64, points u32 m, then m x (f64, f64) }
//! ```
//!
//! [`decode`] checks everything against the scenario (ids, cells, finite times and positions
//! inside the grid, lengths against the bytes left, at most [`MAX_PACKET`] bytes) and answers a
//! [`WireError`] for anything else, so a hostile or damaged message is dropped and counted,
//! never trusted.

use crate::grid::Grid;

/// The version of the message format.
pub const VERSION: u16 = 1;
/// The most bytes one packet may have.
pub const MAX_PACKET: usize = 1 << 22;
const MAGIC: &[u8; 4] = b"PODS";

/// What one robot knows of another (or of itself): where it was at `time`.
#[derive(Clone, Debug, PartialEq)]
pub struct StateEntry {
    /// Robot id.
    pub id: u32,
    /// Search time the position is from.
    pub time: f64,
    /// Position `(x, y)`, cells.
    pub position: [f64; 2],
    /// The cell it stood in (row-major index).
    pub home: u32,
    /// The oldest time of what it knew of the robots it took for alive, then (its own entry
    /// only; [`crate::agent`], "Taken for failed").
    pub oldest: f64,
    /// The robots it had taken for failed, then.
    pub dead: Vec<u32>,
}

/// One robot's sensing in one iteration: what it swept.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// The robot.
    pub robot: u32,
    /// The iteration (every robot makes one record per iteration it is active in).
    pub seq: u32,
    /// Search time at the end of that iteration.
    pub time: f64,
    /// The polyline it sensed along (one point: a disc), grid coordinates.
    pub points: Vec<[f64; 2]>,
}

/// One message.
#[derive(Clone, Debug, PartialEq)]
pub struct Packet {
    /// The scenario's digest ([`super::scenario_digest`]).
    pub scenario: u64,
    /// The sending robot.
    pub sender: u32,
    /// Search time it was sent at.
    pub time: f64,
    /// What the sender knows of each robot.
    pub states: Vec<StateEntry>,
    /// Per robot id: how many of its records the sender holds, from iteration 0 without a gap.
    pub digest: Vec<u32>,
    /// Sensing records.
    pub records: Vec<Record>,
}

/// Why a message was dropped.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// Longer than [`MAX_PACKET`].
    #[error("message of {0} bytes (at most {MAX_PACKET})")]
    TooLarge(usize),
    /// Not a podsearch message.
    #[error("not a podsearch message (no PODS magic)")]
    Magic,
    /// Another version of the format.
    #[error("message format version {0} (this build reads {VERSION})")]
    Version(u16),
    /// Another scenario's message.
    #[error("message of another scenario (digest {0:016x})")]
    Scenario(u64),
    /// Cut short, or a length that runs past the end.
    #[error("message cut short")]
    Truncated,
    /// Bytes after the end.
    #[error("{0} bytes after the end of the message")]
    Trailing(usize),
    /// A robot id the scenario does not have.
    #[error("unknown robot id {0}")]
    Robot(u32),
    /// A value out of range (a time, a position, a cell).
    #[error("{0} out of range")]
    Value(&'static str),
}

/// The bytes of `p`.
pub fn encode(p: &Packet) -> Vec<u8> {
    let mut b = Vec::with_capacity(64 + p.states.len() * 48 + p.digest.len() * 4);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&VERSION.to_le_bytes());
    b.extend_from_slice(&p.scenario.to_le_bytes());
    b.extend_from_slice(&p.sender.to_le_bytes());
    b.extend_from_slice(&p.time.to_le_bytes());
    put_u32(&mut b, p.states.len());
    for s in &p.states {
        b.extend_from_slice(&s.id.to_le_bytes());
        b.extend_from_slice(&s.time.to_le_bytes());
        b.extend_from_slice(&s.position[0].to_le_bytes());
        b.extend_from_slice(&s.position[1].to_le_bytes());
        b.extend_from_slice(&s.home.to_le_bytes());
        b.extend_from_slice(&s.oldest.to_le_bytes());
        put_u32(&mut b, s.dead.len());
        for d in &s.dead {
            b.extend_from_slice(&d.to_le_bytes());
        }
    }
    put_u32(&mut b, p.digest.len());
    for d in &p.digest {
        b.extend_from_slice(&d.to_le_bytes());
    }
    put_u32(&mut b, p.records.len());
    for r in &p.records {
        b.extend_from_slice(&r.robot.to_le_bytes());
        b.extend_from_slice(&r.seq.to_le_bytes());
        b.extend_from_slice(&r.time.to_le_bytes());
        put_u32(&mut b, r.points.len());
        for q in &r.points {
            b.extend_from_slice(&q[0].to_le_bytes());
            b.extend_from_slice(&q[1].to_le_bytes());
        }
    }
    b
}

fn put_u32(b: &mut Vec<u8>, n: usize) {
    b.extend_from_slice(&(n as u32).to_le_bytes());
}

/// A reader over message bytes that never reads past the end.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], WireError> {
        let end = self.at.checked_add(n).ok_or(WireError::Truncated)?;
        let s = self.bytes.get(self.at..end).ok_or(WireError::Truncated)?;
        self.at = end;
        Ok(s)
    }
    fn u16(&mut self) -> Result<u16, WireError> {
        Ok(u16::from_le_bytes(self.take(2)?.try_into().expect("2")))
    }
    fn u32(&mut self) -> Result<u32, WireError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4")))
    }
    fn u64(&mut self) -> Result<u64, WireError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8")))
    }
    fn f64(&mut self) -> Result<f64, WireError> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// A count of items of at least `each` bytes: never more than the bytes left allow.
    fn count(&mut self, each: usize) -> Result<usize, WireError> {
        let n = self.u32()? as usize;
        if n.saturating_mul(each) > self.bytes.len() - self.at {
            return Err(WireError::Truncated);
        }
        Ok(n)
    }
    fn time(&mut self) -> Result<f64, WireError> {
        let t = self.f64()?;
        if t.is_finite() && t >= 0.0 {
            Ok(t)
        } else {
            Err(WireError::Value("time"))
        }
    }
    fn point(&mut self, grid: &Grid) -> Result<[f64; 2], WireError> {
        let (x, y) = (self.f64()?, self.f64()?);
        let inside = |v: f64, side: usize| v.is_finite() && v >= 0.0 && v <= side as f64;
        if inside(x, grid.width) && inside(y, grid.height) {
            Ok([x, y])
        } else {
            Err(WireError::Value("position"))
        }
    }
}

/// Reads a packet of the scenario with digest `scenario`, grid `grid` and `robots` robots.
pub fn decode(
    bytes: &[u8],
    scenario: u64,
    grid: &Grid,
    robots: usize,
) -> Result<Packet, WireError> {
    if bytes.len() > MAX_PACKET {
        return Err(WireError::TooLarge(bytes.len()));
    }
    let mut r = Reader { bytes, at: 0 };
    if r.take(4)? != MAGIC {
        return Err(WireError::Magic);
    }
    let version = r.u16()?;
    if version != VERSION {
        return Err(WireError::Version(version));
    }
    let digest = r.u64()?;
    if digest != scenario {
        return Err(WireError::Scenario(digest));
    }
    let robot = |id: u32| {
        if (id as usize) < robots {
            Ok(id)
        } else {
            Err(WireError::Robot(id))
        }
    };
    let sender = robot(r.u32()?)?;
    let time = r.time()?;
    let cells = grid.cells() as u32;
    let n = r.count(48)?;
    let mut states = Vec::with_capacity(n);
    for _ in 0..n {
        let id = robot(r.u32()?)?;
        let time = r.time()?;
        let position = r.point(grid)?;
        let home = r.u32()?;
        if home >= cells {
            return Err(WireError::Value("home cell"));
        }
        let oldest = r.time()?;
        let m = r.count(4)?;
        let dead = (0..m)
            .map(|_| r.u32().and_then(robot))
            .collect::<Result<Vec<u32>, WireError>>()?;
        states.push(StateEntry {
            id,
            time,
            position,
            home,
            oldest,
            dead,
        });
    }
    let n = r.count(4)?;
    if n > robots {
        return Err(WireError::Value("digest length"));
    }
    let digest = (0..n)
        .map(|_| r.u32())
        .collect::<Result<Vec<u32>, WireError>>()?;
    let n = r.count(20)?;
    let mut records = Vec::with_capacity(n);
    for _ in 0..n {
        let robot = robot(r.u32()?)?;
        let seq = r.u32()?;
        let time = r.time()?;
        let m = r.count(16)?;
        if m == 0 {
            return Err(WireError::Value("empty sensing record"));
        }
        let points = (0..m)
            .map(|_| r.point(grid))
            .collect::<Result<Vec<_>, WireError>>()?;
        records.push(Record {
            robot,
            seq,
            time,
            points,
        });
    }
    if r.at != bytes.len() {
        return Err(WireError::Trailing(bytes.len() - r.at));
    }
    Ok(Packet {
        scenario,
        sender,
        time,
        states,
        digest,
        records,
    })
}
