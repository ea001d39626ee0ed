//! A picture of the city at one minute, for the environments' `render()` (beyond the paper,
//! which shows only aggregate figures): the replay page's map ([`crate::replay`]) drawn into an
//! RGB image by the simulator's own state, so a caller can record every step.
//!
//! One pixel is a square of `scale x scale` cells (the smallest scale that fits the grid in the
//! requested size), coloured by the freshest of its cells on the replay page's sensing-age scale
//! (Sec. III-A's sensing memory: yellow = sensed this minute, through green and blue to purple at
//! the memory's end, grey = not sensed within it, beige = closed to everyone). Over it: waiting
//! pickups (green) and drop-offs of orders on board (purple) as small squares, red once the
//! order's deadline has passed, then couriers on duty (orange, dark orange with orders) and
//! robots (blue, dark blue with orders) as dots. North is up. Both sides are even (video
//! encoders need it), padded with the closed colour.
//!
//! The colours are those of `assets/replay.html` (a test reads them there).

use urbanhuro_sim::{AgentKind, City, OrderIdx, OrderState};

/// Robots idle / with orders.
pub const ROBOT: [[u8; 3]; 2] = [[31, 119, 180], [8, 48, 107]];
/// Couriers idle / with orders.
pub const COURIER: [[u8; 3]; 2] = [[255, 160, 60], [200, 80, 0]];
/// Cells nobody may enter.
pub const CLOSED: [u8; 3] = [236, 233, 226];
/// Cells not sensed within the memory.
pub const STALE: [u8; 3] = [150, 150, 150];
/// A waiting pickup.
pub const PICKUP: [u8; 3] = [0x2c, 0xa0, 0x2c];
/// The drop-off of an order on board.
pub const DROPOFF: [u8; 3] = [0x94, 0x67, 0xbd];
/// An order past its deadline.
pub const LATE: [u8; 3] = [0xd6, 0x27, 0x28];
/// The sensing-age scale, from sensed this minute to the memory's end.
pub const SCALE: [[u8; 3]; 5] = [
    [253, 231, 37],
    [94, 201, 98],
    [33, 145, 140],
    [59, 82, 139],
    [68, 1, 84],
];

/// An RGB image, rows from the top (north), 3 bytes a pixel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Pixels a row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Cells per pixel side.
    pub scale: u32,
    /// `height x width x 3` bytes.
    pub rgb: Vec<u8>,
}

/// The colour of a cell last sensed `age` minutes ago (the replay page's `ageColour`).
pub fn age_colour(age: i64, memory: u32) -> [u8; 3] {
    if age < 0 || age >= memory as i64 {
        return STALE;
    }
    let f = age as f64 / memory as f64 * (SCALE.len() - 1) as f64;
    let i = (f.floor() as usize).min(SCALE.len() - 2);
    let r = f - i as f64;
    let mut c = [0u8; 3];
    for (k, v) in c.iter_mut().enumerate() {
        let (a, b) = (SCALE[i][k] as f64, SCALE[i + 1][k] as f64);
        *v = (a + (b - a) * r).round() as u8;
    }
    c
}

/// Draws `city` at [`City::now`] in at most `max_side` pixels a side (at least 16).
pub fn draw(city: &City, max_side: u32) -> Frame {
    let g = &city.grid;
    let max_side = max_side.max(16);
    let scale = g.width.max(g.height).div_ceil(max_side).max(1);
    let (pw, ph) = (g.width.div_ceil(scale), g.height.div_ceil(scale));
    let (width, height) = (pw + pw % 2, ph + ph % 2);
    // The freshest minute sensed per pixel (-1: open, never sensed; -2: no open cell).
    let mut fresh = vec![-2i64; (pw * ph) as usize];
    for y in 0..g.height {
        let row = ((ph - 1 - y / scale) * pw) as usize;
        for x in 0..g.width {
            let c = y * g.width + x;
            if !g.open_to_any(c) {
                continue;
            }
            let p = &mut fresh[row + (x / scale) as usize];
            let t = city.last_sensed_at(c).map_or(-1, i64::from);
            *p = (*p).max(t);
        }
    }
    let memory = city.cfg.sensing_memory_min;
    let now = city.now as i64;
    let mut rgb = vec![0u8; (width * height * 3) as usize];
    for py in 0..height {
        for px in 0..width {
            let c = if px < pw && py < ph {
                match fresh[(py * pw + px) as usize] {
                    -2 => CLOSED,
                    -1 => STALE,
                    t => age_colour(now - t, memory),
                }
            } else {
                CLOSED
            };
            let o = ((py * width + px) * 3) as usize;
            rgb[o..o + 3].copy_from_slice(&c);
        }
    }
    let mut f = Frame {
        width,
        height,
        scale,
        rgb,
    };
    let px_of = |c: u32| {
        let (x, y) = (c % g.width, c / g.width);
        (x / scale, ph - 1 - y / scale)
    };
    // Orders: waiting pickups, drop-offs on board, red past the deadline.
    let mark = |f: &mut Frame, o: OrderIdx| {
        let order = city.order(o);
        let cell = match order.state {
            OrderState::PickedUp(_) => order.spec.dropoff,
            _ => order.spec.pickup,
        };
        let colour = if city.now > order.spec.deadline {
            LATE
        } else if matches!(order.state, OrderState::PickedUp(_)) {
            DROPOFF
        } else {
            PICKUP
        };
        let (x, y) = px_of(cell);
        f.square(x, y, 1, colour);
    };
    for &o in city.pending() {
        mark(&mut f, o);
    }
    for a in &city.agents {
        for &o in &a.orders {
            mark(&mut f, o);
        }
    }
    // Agents: couriers on duty, then robots on top.
    for (kind, colours) in [(AgentKind::Courier, COURIER), (AgentKind::Robot, ROBOT)] {
        for a in city.agents.iter().filter(|a| a.kind == kind && a.on_duty) {
            let (x, y) = px_of(a.cell);
            f.dot(x, y, colours[usize::from(!a.orders.is_empty())]);
        }
    }
    f
}

impl Frame {
    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let o = ((y as u32 * self.width + x as u32) * 3) as usize;
            self.rgb[o..o + 3].copy_from_slice(&c);
        }
    }

    /// A filled square of side `2 r + 1` around pixel `(x, y)`.
    fn square(&mut self, x: u32, y: u32, r: i64, c: [u8; 3]) {
        for dy in -r..=r {
            for dx in -r..=r {
                self.put(x as i64 + dx, y as i64 + dy, c);
            }
        }
    }

    /// A plus-shaped dot of 5 pixels around `(x, y)`.
    fn dot(&mut self, x: u32, y: u32, c: [u8; 3]) {
        let (x, y) = (x as i64, y as i64);
        for (dx, dy) in [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)] {
            self.put(x + dx, y + dy, c);
        }
    }

    /// The colour of pixel `(x, y)`.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let o = ((y * self.width + x) * 3) as usize;
        [self.rgb[o], self.rgb[o + 1], self.rgb[o + 2]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The numbers of `const NAME = ...;` in the replay page, in order.
    fn page_numbers(name: &str) -> Vec<u8> {
        let page = include_str!("../assets/replay.html");
        let start = page.find(&format!("{name} = ")).expect(name);
        let rest = &page[start + name.len() + 3..];
        let close = match rest.as_bytes()[0] {
            b'{' => "}",
            b'[' if rest.starts_with("[[") => "]]",
            b'[' => "]",
            _ => "\"",
        };
        let end = rest[1..].find(close).unwrap() + 1;
        let text = &rest[..end];
        if let Some(hex) = text.strip_prefix('"').and_then(|t| t.strip_prefix('#')) {
            return (0..3)
                .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap())
                .collect();
        }
        text.split(|c: char| !c.is_ascii_digit())
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().unwrap())
            .collect()
    }

    #[test]
    fn colours_are_the_replay_pages() {
        let flat = |v: &[[u8; 3]]| v.iter().flatten().copied().collect::<Vec<_>>();
        assert_eq!(page_numbers("ROBOT"), flat(&ROBOT));
        assert_eq!(page_numbers("COURIER"), flat(&COURIER));
        assert_eq!(page_numbers("SCALE"), flat(&SCALE));
        assert_eq!(page_numbers("CLOSED"), CLOSED);
        assert_eq!(page_numbers("STALE"), STALE);
        assert_eq!(page_numbers("PICKUP"), PICKUP);
        assert_eq!(page_numbers("DROPOFF"), DROPOFF);
        assert_eq!(page_numbers("LATE"), LATE);
    }

    #[test]
    fn age_scale_runs_from_yellow_to_grey() {
        assert_eq!(age_colour(0, 60), SCALE[0]);
        assert_eq!(age_colour(30, 60), SCALE[2]);
        let end = age_colour(59, 60);
        assert!((0..3).all(|k| end[k].abs_diff(SCALE[4][k]) < 8), "{end:?}");
        assert_eq!(age_colour(60, 60), STALE);
        assert_eq!(age_colour(-1, 60), STALE);
    }
}
