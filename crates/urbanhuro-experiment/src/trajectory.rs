//! Trajectories of a run (`[record] trajectories = true`): every agent's cell and state per
//! minute, the order events and the cells sensed each minute (the paper's passive and active
//! sensing, Sec. III-A), in a compact binary file that `urbanhuro replay` ([`crate::replay`])
//! draws in the browser. Written from the simulator's state after each slot and its events, so
//! recording changes nothing in the run (same events, same hash).
//!
//! # File layout (`*.uhtr`, version 1)
//!
//! The whole file is one gzip member (RFC 1952; the browser's `DecompressionStream("gzip")`
//! reads it). Inside, all integers are unsigned LEB128 varints (`v`), signed ones zig-zag
//! encoded first (`z`), strings a varint length and UTF-8 bytes.
//!
//! ```text
//! magic  "UHTR"  version u8 = 1
//! header v width, v height, v cell_mm (cell side in millimetres), v start (first minute),
//!        v minutes (frames), v couriers, v robots, v orders, v rvs, v seed, v memory_min
//!        (sensing memory), string model
//! open   ceil(width*height/8) bytes: bit c%8 of byte c/8 set when cell c is open to some agent
//! orders per order, in run index order: z created-delta (from the previous order's created,
//!        the first from `start`), v pickup cell, v dropoff cell, v deadline - created
//! cells  per agent (couriers first, then robots): v cell before the first slot
//! frames `minutes` times, frame k = the state after slot start + k:
//!        per agent one status byte: bits 0-1 state (0 off duty, 1 idle, 2 heading to a pickup,
//!          3 carrying an order), bit 2 moved this minute
//!        per moved agent, in agent order: z dx, z dy (columns and rows moved)
//!        v event count, per event: u8 kind (1 assigned, 2 picked up, 3 delivered on time,
//!          4 delivered late, 5 overdue, 6 cancelled), v order, v agent + 1 (0 = none)
//!        v sensed count, then the minute's sensed cells ascending: v first, v deltas
//! ```
//!
//! Deltas keep a still agent at one byte per minute and a moving one at three; gzip folds the
//! long runs of equal status bytes. The varints are written by hand (a dozen lines, the same in
//! the page's decoder) rather than through a crate, since the browser side must match them bit
//! for bit anyway.

use flate2::read::GzDecoder;
use flate2::write::GzEncoder;
use std::io::{Read, Write};
use urbanhuro_sim::{AgentKind, City, Event, OrderState, Simulator};

const MAGIC: &[u8; 4] = b"UHTR";
const VERSION: u8 = 1;

/// Agent states of a frame's status byte (bits 0-1).
pub const OFF_DUTY: u8 = 0;
/// Idle (on duty, no order).
pub const IDLE: u8 = 1;
/// Holding assigned orders, none on board yet.
pub const TO_PICKUP: u8 = 2;
/// At least one order on board.
pub const CARRYING: u8 = 3;
const MOVED: u8 = 4;

/// Order event kinds of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum OrderEventKind {
    /// The dispatch layer assigned the order.
    Assigned = 1,
    /// Picked up.
    PickedUp = 2,
    /// Delivered by its deadline.
    DeliveredOnTime = 3,
    /// Delivered after its deadline.
    DeliveredLate = 4,
    /// Its deadline passed undelivered.
    Overdue = 5,
    /// Cancelled unassigned.
    Cancelled = 6,
}

impl OrderEventKind {
    fn from_u8(b: u8) -> Option<OrderEventKind> {
        use OrderEventKind::*;
        Some(match b {
            1 => Assigned,
            2 => PickedUp,
            3 => DeliveredOnTime,
            4 => DeliveredLate,
            5 => Overdue,
            6 => Cancelled,
            _ => return None,
        })
    }
}

/// What identifies a run in its trajectory file, and its name in every per-run file name
/// (`Display`: `MODEL-rvsN-seedS`; trajectories, MDRP solutions, partial records).
#[derive(Clone, Debug, PartialEq)]
pub struct RunLabel {
    /// Model name.
    pub model: String,
    /// Fleet size.
    pub rvs: u64,
    /// Seed.
    pub seed: u64,
}

impl RunLabel {
    /// Reads a `MODEL-rvsN-seedS` name (the model may contain dashes), `None` if it is not one.
    pub fn parse(name: &str) -> Option<RunLabel> {
        let (rest, seed) = name.rsplit_once("-seed")?;
        let (model, rvs) = rest.rsplit_once("-rvs")?;
        Some(RunLabel {
            model: model.to_string(),
            rvs: rvs.parse().ok()?,
            seed: seed.parse().ok()?,
        })
    }
}

impl std::fmt::Display for RunLabel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}-rvs{}-seed{}", self.model, self.rvs, self.seed)
    }
}

/// Records a run slot by slot; [`TrajectoryRecorder::finish`] gives the file's bytes.
pub struct TrajectoryRecorder {
    gz: GzEncoder<Vec<u8>>,
    frame: Vec<u8>,
    cells: Vec<u32>,
    width: u32,
    sensed: Vec<u32>,
    minutes: u32,
    frames_at: usize,
    buf: Vec<u8>,
}

fn put_v(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn put_z(out: &mut Vec<u8>, v: i64) {
    put_v(out, ((v << 1) ^ (v >> 63)) as u64);
}

fn put_str(out: &mut Vec<u8>, s: &str) {
    put_v(out, s.len() as u64);
    out.extend_from_slice(s.as_bytes());
}

fn status(city: &City, a: usize) -> u8 {
    let ag = &city.agents[a];
    if !ag.on_duty && ag.orders.is_empty() {
        return OFF_DUTY;
    }
    if ag.orders.is_empty() {
        return IDLE;
    }
    let on_board = ag
        .orders
        .iter()
        .any(|&o| matches!(city.orders[o as usize].state, OrderState::PickedUp(_)));
    if on_board {
        CARRYING
    } else {
        TO_PICKUP
    }
}

impl TrajectoryRecorder {
    /// Starts a file for the run `sim` is about to make (call before the first slot).
    pub fn new(sim: &Simulator, label: &RunLabel) -> TrajectoryRecorder {
        let city = sim.city();
        let g = &city.grid;
        let mut b = Vec::with_capacity(1 << 16);
        b.extend_from_slice(MAGIC);
        b.push(VERSION);
        let minutes = sim.end() - sim.start();
        for v in [
            g.width as u64,
            g.height as u64,
            (g.cell_m * 1000.0).round() as u64,
            sim.start() as u64,
            minutes as u64,
            city.n_couriers as u64,
            (city.agents.len() - city.n_couriers) as u64,
            city.orders.len() as u64,
            label.rvs,
            label.seed,
            city.cfg.sensing_memory_min as u64,
        ] {
            put_v(&mut b, v);
        }
        put_str(&mut b, &label.model);
        let n = g.len();
        let mut open = vec![0u8; n.div_ceil(8)];
        for c in 0..n {
            if g.open_to_any(c as u32) {
                open[c / 8] |= 1 << (c % 8);
            }
        }
        b.extend_from_slice(&open);
        let mut prev = sim.start() as i64;
        for o in &city.orders {
            put_z(&mut b, o.spec.created as i64 - prev);
            prev = o.spec.created as i64;
            put_v(&mut b, o.spec.pickup as u64);
            put_v(&mut b, o.spec.dropoff as u64);
            put_v(
                &mut b,
                o.spec.deadline.saturating_sub(o.spec.created) as u64,
            );
        }
        let cells: Vec<u32> = city.agents.iter().map(|a| a.cell).collect();
        for &c in &cells {
            put_v(&mut b, c as u64);
        }
        debug_assert!(city
            .agents
            .iter()
            .skip(city.n_couriers)
            .all(|a| a.kind == AgentKind::Robot));
        let mut gz = GzEncoder::new(Vec::new(), flate2::Compression::fast());
        gz.write_all(&b).expect("writing to memory");
        TrajectoryRecorder {
            gz,
            frame: Vec::new(),
            cells,
            width: g.width,
            sensed: Vec::new(),
            minutes,
            frames_at: 0,
            buf: Vec::new(),
        }
    }

    /// Adds the frame of the slot `sim` has just run (its state and its events).
    pub fn observe(&mut self, sim: &Simulator) {
        let city = sim.city();
        let w = self.width as i64;
        self.frame.clear();
        self.buf.clear();
        for (a, ag) in city.agents.iter().enumerate() {
            let mut s = status(city, a);
            let prev = self.cells[a];
            if ag.cell != prev {
                s |= MOVED;
                let (px, py) = (prev as i64 % w, prev as i64 / w);
                let (x, y) = (ag.cell as i64 % w, ag.cell as i64 / w);
                put_z(&mut self.buf, x - px);
                put_z(&mut self.buf, y - py);
                self.cells[a] = ag.cell;
            }
            self.frame.push(s);
        }
        self.frame.append(&mut self.buf);
        let mut events = Vec::new();
        self.sensed.clear();
        for e in sim.events() {
            let (kind, order, agent) = match *e {
                Event::OrderAssigned { order, agent, .. } => {
                    (OrderEventKind::Assigned, order, Some(agent))
                }
                Event::OrderPickedUp { order, agent, .. } => {
                    (OrderEventKind::PickedUp, order, Some(agent))
                }
                Event::OrderDelivered {
                    order,
                    agent,
                    delay_min,
                    ..
                } => {
                    let k = if delay_min > 0 {
                        OrderEventKind::DeliveredLate
                    } else {
                        OrderEventKind::DeliveredOnTime
                    };
                    (k, order, Some(agent))
                }
                Event::OrderOverdue { order, agent, .. } => (OrderEventKind::Overdue, order, agent),
                Event::OrderCancelled { order, .. } => (OrderEventKind::Cancelled, order, None),
                Event::Sensed { cell, .. } => {
                    self.sensed.push(cell);
                    continue;
                }
                _ => continue,
            };
            events.push((kind, order, agent));
        }
        put_v(&mut self.frame, events.len() as u64);
        for (k, o, a) in events {
            self.frame.push(k as u8);
            put_v(&mut self.frame, o as u64);
            put_v(&mut self.frame, a.map_or(0, |a| a as u64 + 1));
        }
        self.sensed.sort_unstable();
        self.sensed.dedup();
        put_v(&mut self.frame, self.sensed.len() as u64);
        let mut prev = 0u32;
        for (i, &c) in self.sensed.iter().enumerate() {
            put_v(&mut self.frame, (if i == 0 { c } else { c - prev }) as u64);
            prev = c;
        }
        self.gz.write_all(&self.frame).expect("writing to memory");
        self.frames_at += 1;
    }

    /// The file's bytes (gzip); every slot of the run must have been observed.
    pub fn finish(self) -> Vec<u8> {
        assert_eq!(
            self.frames_at, self.minutes as usize,
            "a trajectory needs one frame per slot"
        );
        self.gz.finish().expect("writing to memory")
    }
}

/// An order of a trajectory file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrajOrder {
    /// Creation minute.
    pub created: u32,
    /// Pickup cell.
    pub pickup: u32,
    /// Drop-off cell.
    pub dropoff: u32,
    /// Deadline minute.
    pub deadline: u32,
}

/// One minute of a trajectory file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Every agent's cell after the slot.
    pub cells: Vec<u32>,
    /// Every agent's state ([`OFF_DUTY`], [`IDLE`], [`TO_PICKUP`], [`CARRYING`]).
    pub states: Vec<u8>,
    /// Order events: kind, order, agent.
    pub events: Vec<(OrderEventKind, u32, Option<u32>)>,
    /// Cells sensed in the slot, ascending.
    pub sensed: Vec<u32>,
}

/// A decoded trajectory file (the reader of the layout above; the page has its own in JS).
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The run.
    pub label: RunLabel,
    /// Grid columns.
    pub width: u32,
    /// Grid rows.
    pub height: u32,
    /// Cell side in metres.
    pub cell_m: f64,
    /// First minute.
    pub start: u32,
    /// Couriers (agents `0..couriers`; robots follow).
    pub couriers: u32,
    /// Robots.
    pub robots: u32,
    /// Sensing memory in minutes.
    pub memory_min: u32,
    /// Cells open to some agent.
    pub open: Vec<bool>,
    /// Orders.
    pub orders: Vec<TrajOrder>,
    /// Agents' cells before the first slot.
    pub initial: Vec<u32>,
    /// One frame per minute from `start`.
    pub frames: Vec<Frame>,
}

/// A trajectory file that does not follow the layout.
#[derive(Debug, thiserror::Error)]
#[error("trajectory file: {0}")]
pub struct TrajectoryError(String);

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn err(&self, what: &str) -> TrajectoryError {
        TrajectoryError(format!("{what} at byte {} of {}", self.at, self.b.len()))
    }

    fn byte(&mut self) -> Result<u8, TrajectoryError> {
        let v = *self.b.get(self.at).ok_or_else(|| self.err("truncated"))?;
        self.at += 1;
        Ok(v)
    }

    fn v(&mut self) -> Result<u64, TrajectoryError> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = self.byte()?;
            v |= ((b & 0x7f) as u64) << shift;
            if b < 0x80 {
                return Ok(v);
            }
        }
        Err(self.err("varint longer than 64 bits"))
    }

    fn v32(&mut self) -> Result<u32, TrajectoryError> {
        let v = self.v()?;
        u32::try_from(v).map_err(|_| self.err("value beyond 32 bits"))
    }

    fn z(&mut self) -> Result<i64, TrajectoryError> {
        let v = self.v()?;
        Ok((v >> 1) as i64 ^ -((v & 1) as i64))
    }

    fn bytes(&mut self, n: usize) -> Result<&[u8], TrajectoryError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        let end = end.ok_or_else(|| self.err("truncated"))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
}

impl Trajectory {
    /// Decodes a file's bytes.
    pub fn decode(gz: &[u8]) -> Result<Trajectory, TrajectoryError> {
        let mut raw = Vec::new();
        GzDecoder::new(gz)
            .read_to_end(&mut raw)
            .map_err(|e| TrajectoryError(format!("not gzip: {e}")))?;
        let mut c = Cursor { b: &raw, at: 0 };
        if c.bytes(4)? != MAGIC {
            return Err(c.err("no UHTR magic"));
        }
        let version = c.byte()?;
        if version != VERSION {
            return Err(TrajectoryError(format!(
                "version {version}, this build reads {VERSION}"
            )));
        }
        let (width, height, cell_mm, start, minutes) =
            (c.v32()?, c.v32()?, c.v()?, c.v32()?, c.v32()?);
        let (couriers, robots, n_orders) = (c.v32()?, c.v32()?, c.v32()?);
        let (rvs, seed, memory_min) = (c.v()?, c.v()?, c.v32()?);
        let len = c.v()? as usize;
        let model = String::from_utf8(c.bytes(len)?.to_vec()).map_err(|_| c.err("model name"))?;
        let n = width as usize * height as usize;
        let open_bits = c.bytes(n.div_ceil(8))?;
        let open = (0..n)
            .map(|i| open_bits[i / 8] >> (i % 8) & 1 == 1)
            .collect();
        let mut orders = Vec::with_capacity(n_orders as usize);
        let mut created = start as i64;
        for _ in 0..n_orders {
            created += c.z()?;
            let created = u32::try_from(created).map_err(|_| c.err("order created minute"))?;
            let (pickup, dropoff, span) = (c.v32()?, c.v32()?, c.v32()?);
            orders.push(TrajOrder {
                created,
                pickup,
                dropoff,
                deadline: created + span,
            });
        }
        let agents = (couriers + robots) as usize;
        let mut cells = Vec::with_capacity(agents);
        for _ in 0..agents {
            cells.push(c.v32()?);
        }
        let initial = cells.clone();
        let mut frames = Vec::with_capacity(minutes as usize);
        for _ in 0..minutes {
            let st = c.bytes(agents)?.to_vec();
            for (a, s) in st.iter().enumerate() {
                if s & MOVED != 0 {
                    let (dx, dy) = (c.z()?, c.z()?);
                    let cell = cells[a] as i64 + dx + dy * width as i64;
                    cells[a] = u32::try_from(cell).map_err(|_| c.err("move off the grid"))?;
                }
            }
            let mut events = Vec::new();
            for _ in 0..c.v()? {
                let k = c.byte()?;
                let kind = OrderEventKind::from_u8(k).ok_or_else(|| c.err("event kind"))?;
                let (order, agent) = (c.v32()?, c.v32()?);
                events.push((kind, order, agent.checked_sub(1)));
            }
            let mut sensed = Vec::new();
            let mut cell = 0u32;
            for i in 0..c.v()? {
                let d = c.v32()?;
                cell = if i == 0 { d } else { cell + d };
                sensed.push(cell);
            }
            frames.push(Frame {
                cells: cells.clone(),
                states: st.iter().map(|s| s & 3).collect(),
                events,
                sensed,
            });
        }
        if c.at != raw.len() {
            return Err(c.err("trailing bytes"));
        }
        Ok(Trajectory {
            label: RunLabel { model, rvs, seed },
            width,
            height,
            cell_m: cell_mm as f64 / 1000.0,
            start,
            couriers,
            robots,
            memory_min,
            open,
            orders,
            initial,
            frames,
        })
    }
}

/// The file name of a run's trajectory inside `trajectories/`.
pub fn file_name(label: &RunLabel) -> String {
    format!("{label}.uhtr")
}
