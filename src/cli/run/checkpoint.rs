//! `checkpoint.bin`: the codec of a run's resumable state. The file is the 7-byte magic
//! `PODSCKP` and the format version's digit, the length of a JSON header (little-endian
//! `u64`), the header ([`CheckpointHeader`]: iteration, time, robots, the streamed files'
//! lengths, strategy, hidden targets; every `f64` as its bits), the POD map as `f32` bits (and
//! Fig. 1's middle map when it was taken), and from version 3 on the SHA-256 of all that.
//! Reading checks each part in that order, so a damaged or foreign file is refused, never
//! resumed from.

use super::write_atomic;
use super::CHECKPOINT;
use crate::error::{Error, Result};
use crate::sim::Checkpoint;
use crate::strategy::BuiltIn;
use crate::targets::HiddenTarget;
use std::path::Path;

/// A robot in `checkpoint.bin`: floating-point values as their bits, so that they come back
/// exactly whatever a JSON parser does with decimals.
#[derive(serde::Serialize, serde::Deserialize)]
struct RobotBits {
    id: u32,
    x: u64,
    y: u64,
    home: u32,
}

/// What `checkpoint.bin` holds besides the map (`f64` values as bits).
#[derive(serde::Serialize, serde::Deserialize)]
pub(super) struct CheckpointHeader {
    version: u32,
    iteration: u32,
    time: u64,
    initial_mass: u64,
    robots: Vec<RobotBits>,
    /// Byte lengths of metrics.jsonl and trajectories.csv at this point.
    pub(super) jsonl_len: u64,
    pub(super) trajectories_len: u64,
    /// The middle map of Fig. 1 when it was taken already, and the robots then (bits).
    mid: bool,
    #[serde(default)]
    mid_robots: Vec<[u64; 2]>,
    /// The strategy (version 1 files: the paper's).
    #[serde(default)]
    strategy: BuiltIn,
    /// The hidden targets (detection times as bits).
    #[serde(default)]
    targets: Vec<TargetBits>,
    /// Per robot id: the strategy's own progress.
    #[serde(default)]
    progress: Vec<u32>,
    /// Looks so far.
    #[serde(default)]
    looks: u64,
    /// Asynchronous execution: the hops in progress.
    #[serde(default)]
    hops: Vec<HopBits>,
}

/// A hop in progress in `checkpoint.bin` (its points as bits).
#[derive(serde::Serialize, serde::Deserialize)]
struct HopBits {
    id: u32,
    goal: Option<(usize, usize)>,
    cell: Option<u32>,
    steps: Vec<[u64; 2]>,
    homes: Vec<u32>,
    track: Vec<[u64; 2]>,
    marks: Vec<u32>,
    done: u32,
    reached: bool,
}

impl HopBits {
    fn of(h: &crate::sim::Hop) -> Self {
        // every field by name: a field added to Hop does not compile here until it is stored
        let crate::sim::Hop {
            id,
            goal,
            cell,
            steps,
            homes,
            track,
            marks,
            done,
            reached,
        } = h;
        let bits = |v: &[[f64; 2]]| v.iter().map(|p| [p[0].to_bits(), p[1].to_bits()]).collect();
        HopBits {
            id: *id,
            goal: *goal,
            cell: *cell,
            steps: bits(steps),
            homes: homes.clone(),
            track: bits(track),
            marks: marks.clone(),
            done: *done,
            reached: *reached,
        }
    }

    fn hop(&self) -> crate::sim::Hop {
        let pts = |v: &[[u64; 2]]| {
            v.iter()
                .map(|p| [f64::from_bits(p[0]), f64::from_bits(p[1])])
                .collect()
        };
        crate::sim::Hop {
            id: self.id,
            goal: self.goal,
            cell: self.cell,
            steps: pts(&self.steps),
            homes: self.homes.clone(),
            track: pts(&self.track),
            marks: self.marks.clone(),
            done: self.done,
            reached: self.reached,
        }
    }
}

/// A hidden target in `checkpoint.bin` (its detection time as bits).
#[derive(serde::Serialize, serde::Deserialize)]
struct TargetBits {
    cell: u32,
    detected: Option<u64>,
    iteration: Option<u32>,
}

/// The checkpoint format written: 2 adds the strategy, the hidden targets and the strategy's
/// progress to version 1 (which reads back with the defaults: the paper's strategy, none); 3
/// ends the file with the SHA-256 of everything before it ([`CHECKSUM`] bytes), so that any
/// damaged byte is refused rather than resumed from.
const CHECKPOINT_VERSION: u32 = 3;

/// Bytes of the SHA-256 trailer of version-3 checkpoints.
const CHECKSUM: usize = 32;

/// The first 7 bytes of a checkpoint; the 8th is the format version's digit (`3`), or `1`
/// for versions 1 and 2, which shared one magic.
const MAGIC: &[u8; 7] = b"PODSCKP";

/// The 8th byte of a checkpoint of format `version`.
fn magic_digit(version: u32) -> u8 {
    if version < 3 {
        b'1'
    } else {
        b'0' + version as u8
    }
}

/// Fig. 1's middle panel: the map and the robots' positions.
pub(super) type Mid = (Vec<f32>, Vec<[f64; 2]>);

/// Writes `DIR/checkpoint.bin` (atomically) for `ck`, with the lengths `jsonl` and `traj` of
/// the streamed files and Fig. 1's middle panel `mid` when it was taken.
pub(super) fn write_checkpoint(
    dir: &Path,
    ck: &Checkpoint,
    jsonl: u64,
    traj: u64,
    mid: Option<&Mid>,
) -> Result<()> {
    let head = CheckpointHeader {
        version: CHECKPOINT_VERSION,
        iteration: ck.iteration,
        time: ck.time.to_bits(),
        initial_mass: ck.initial_mass.to_bits(),
        robots: ck
            .robots
            .iter()
            .map(|r| RobotBits {
                id: r.id,
                x: r.position[0].to_bits(),
                y: r.position[1].to_bits(),
                home: r.home,
            })
            .collect(),
        jsonl_len: jsonl,
        trajectories_len: traj,
        mid: mid.is_some(),
        mid_robots: mid
            .map(|m| {
                m.1.iter()
                    .map(|p| [p[0].to_bits(), p[1].to_bits()])
                    .collect()
            })
            .unwrap_or_default(),
        strategy: ck
            .strategy
            .parse()
            .map_err(|e: crate::strategy::UnknownStrategy| {
                Error::Usage(format!("run --resume runs built-in strategies only: {e}"))
            })?,
        targets: ck
            .targets
            .iter()
            .map(|t| TargetBits {
                cell: t.cell,
                detected: t.detected.map(f64::to_bits),
                iteration: t.iteration,
            })
            .collect(),
        progress: ck.progress.clone(),
        looks: ck.looks,
        hops: ck.hops.iter().map(HopBits::of).collect(),
    };
    let json = serde_json::to_vec(&head).expect("serialisable");
    let mut bytes = Vec::with_capacity(16 + json.len() + ck.pod.len() * 8);
    bytes.extend_from_slice(MAGIC);
    bytes.push(magic_digit(CHECKPOINT_VERSION));
    bytes.extend_from_slice(&(json.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&json);
    for v in &ck.pod {
        bytes.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    if let Some(m) = mid {
        for v in &m.0 {
            bytes.extend_from_slice(&v.to_bits().to_le_bytes());
        }
    }
    use sha2::Digest;
    let sum = sha2::Sha256::digest(&bytes);
    bytes.extend_from_slice(&sum);
    write_atomic(&dir.join(CHECKPOINT), &bytes)
}

/// Reads `DIR/checkpoint.bin` of a run on a grid of `cells` cells: its header, the state to
/// resume and Fig. 1's middle panel when it was taken. The file is admitted and bounded in size
/// before it is read, then checked part by part ([`checked_parts`]).
pub(super) fn read_checkpoint(
    dir: &Path,
    cells: usize,
) -> Result<(CheckpointHeader, Checkpoint, Option<Mid>)> {
    let p = dir.join(CHECKPOINT);
    use crate::scenario::input::{admit, read_input, InputKind};
    // a regular file, and no larger than a header plus two maps: checked before reading (the
    // header holds at most MAX_TARGETS hidden targets of under 80 bytes each)
    let len = admit(&p, InputKind::RunState)?;
    let most = (1 << 20)
        + 8 * cells as u64
        + 16 * (1 << 20)
        + 80 * crate::scenario::MAX_TARGETS as u64
        + CHECKSUM as u64;
    if len > most {
        return Err(Error::format(
            &p,
            format!("is {len} bytes; a checkpoint of a {cells}-cell grid is at most {most}"),
        ));
    }
    let bytes = read_input(&p, InputKind::RunState)?;
    let (head, rest) = checked_parts(&p, &bytes, cells)?;
    let floats: Vec<f32> = rest
        .chunks_exact(4)
        .map(|c| f32::from_bits(u32::from_le_bytes(c.try_into().expect("4 bytes"))))
        .collect();
    let (ck, mid) = restore(&head, floats, cells);
    Ok((head, ck, mid))
}

/// The header and the map bytes of checkpoint `bytes` (read from `p`), checked in file order:
/// the magic, the header, its version against the magic's, the checksum (version 3 on), and
/// one or two maps of `cells` cells.
fn checked_parts<'a>(
    p: &Path,
    bytes: &'a [u8],
    cells: usize,
) -> Result<(CheckpointHeader, &'a [u8])> {
    let bad = |m: &str| Error::format(p, format!("not a podsearch checkpoint: {m}"));
    if bytes.len() < 16 || &bytes[..7] != MAGIC {
        return Err(bad("wrong magic"));
    }
    let n = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes")) as usize;
    let json = bytes
        .get(16..16 + n)
        .ok_or_else(|| bad("truncated header"))?;
    let head: CheckpointHeader = serde_json::from_slice(json).map_err(|e| bad(&e.to_string()))?;
    if head.version == 0 || head.version > CHECKPOINT_VERSION {
        return Err(bad(&format!(
            "format version {} (this podsearch reads 1 to {CHECKPOINT_VERSION})",
            head.version
        )));
    }
    if bytes[7] != magic_digit(head.version) {
        return Err(bad(&format!(
            "its magic is of format version {} but its header says {}",
            char::from(bytes[7]).escape_default(),
            head.version
        )));
    }
    let maps = 1 + head.mid as usize;
    let mut rest = &bytes[16 + n..];
    if head.version >= 3 {
        use sha2::Digest;
        let Some(body) = bytes.len().checked_sub(CHECKSUM).filter(|&b| b >= 16 + n) else {
            return Err(bad("truncated (no checksum)"));
        };
        if sha2::Sha256::digest(&bytes[..body]).as_slice() != &bytes[body..] {
            return Err(bad("its checksum does not match (the file is damaged)"));
        }
        rest = &bytes[16 + n..body];
    }
    if rest.len() != maps * cells * 4 {
        return Err(bad(&format!(
            "{} map bytes for {} cells",
            rest.len(),
            cells
        )));
    }
    Ok((head, rest))
}

/// The state `head` and the map values `floats` (the map, then the middle map when there is
/// one) of a checked checkpoint stand for, on a grid of `cells` cells.
fn restore(head: &CheckpointHeader, floats: Vec<f32>, cells: usize) -> (Checkpoint, Option<Mid>) {
    let mid = head.mid.then(|| {
        let pos = head
            .mid_robots
            .iter()
            .map(|b| [f64::from_bits(b[0]), f64::from_bits(b[1])])
            .collect();
        (floats[cells..].to_vec(), pos)
    });
    let ck = Checkpoint {
        iteration: head.iteration,
        time: f64::from_bits(head.time),
        initial_mass: f64::from_bits(head.initial_mass),
        robots: head
            .robots
            .iter()
            .map(|r| crate::sim::Robot {
                id: r.id,
                position: [f64::from_bits(r.x), f64::from_bits(r.y)],
                home: r.home,
            })
            .collect(),
        pod: floats[..cells].to_vec(),
        strategy: head.strategy.name().into(),
        targets: head
            .targets
            .iter()
            .map(|t| HiddenTarget {
                cell: t.cell,
                detected: t.detected.map(f64::from_bits),
                iteration: t.iteration,
            })
            .collect(),
        progress: head.progress.clone(),
        looks: head.looks,
        hops: head.hops.iter().map(HopBits::hop).collect(),
    };
    (ck, mid)
}
