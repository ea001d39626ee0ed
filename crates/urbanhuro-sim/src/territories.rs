//! A partition of the robot-open cells into one territory per robot (beyond the paper; used by
//! the territory sweep router of `urbanhuro-policy` and by DSRQN's territory features,
//! `urbanhuro-dsrqn`'s feature layout 3).
//!
//! The robot-open cells in Hilbert-curve order ([`fast_hilbert`]) are cut into as many runs of
//! equal length as there are robots (a run of a Hilbert curve is compact); the robots sorted by
//! the Hilbert index of the cells they stand in take the runs in order, so each robot's
//! territory lies near where it stood when the partition was built. Both users build it from
//! the city at their first call of a run (the robots' start cells), so they agree.

use crate::{AgentIdx, CellId, City};

/// No territory: a cell closed to robots, or an agent that is not a robot.
pub const NO_TERRITORY: u32 = u32::MAX;

/// One territory per robot (see the module doc).
#[derive(Default, Clone, Debug)]
pub struct Territories {
    /// Territory per cell.
    territory: Vec<u32>,
    /// Cells of territory `t`: `cells[start[t]..start[t + 1]]`, in curve order.
    cells: Vec<CellId>,
    start: Vec<usize>,
    /// Territory per agent index.
    owner: Vec<u32>,
}

impl Territories {
    /// Cuts the robot-open cells of `city` into one territory per robot.
    pub fn build(city: &City) -> Territories {
        let g = &city.grid;
        let side = g.width.max(g.height).max(1);
        let order = (u32::BITS - (side - 1).leading_zeros()).max(1) as u8;
        let key = |c: CellId| {
            let (x, y) = g.xy(c);
            fast_hilbert::xy2h(x as u32, y as u32, order)
        };
        let mut open: Vec<(u64, CellId)> = (0..g.len() as CellId)
            .filter(|&c| g.rv_accessible(c))
            .map(|c| (key(c), c))
            .collect();
        open.sort_unstable();
        let mut robots: Vec<(u64, AgentIdx)> = city
            .robots()
            .map(|a| (key(city.agent(a).cell), a))
            .collect();
        robots.sort_unstable();
        let k = robots.len().max(1);
        let n = open.len();
        let mut territory = vec![NO_TERRITORY; g.len()];
        let cells: Vec<CellId> = open.iter().map(|&(_, c)| c).collect();
        // Territory t holds curve positions [t * n / k, (t + 1) * n / k).
        let start: Vec<usize> = (0..=k).map(|t| t * n / k).collect();
        for t in 0..k {
            for &c in &cells[start[t]..start[t + 1]] {
                territory[c as usize] = t as u32;
            }
        }
        let mut owner = vec![NO_TERRITORY; city.agents.len()];
        for (t, &(_, a)) in robots.iter().enumerate() {
            owner[a as usize] = t as u32;
        }
        Territories {
            territory,
            cells,
            start,
            owner,
        }
    }

    /// Whether the partition was built for a city with `agents` agents (an empty one was not).
    pub fn fits(&self, agents: usize) -> bool {
        self.owner.len() == agents
    }

    /// The number of territories.
    pub fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// Whether there is no territory (not built).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The territory of agent `a`, [`NO_TERRITORY`] for a courier or an agent the partition does
    /// not know.
    #[inline]
    pub fn of_agent(&self, a: AgentIdx) -> u32 {
        self.owner.get(a as usize).copied().unwrap_or(NO_TERRITORY)
    }

    /// The territory of cell `c`, [`NO_TERRITORY`] for a cell closed to robots.
    #[inline]
    pub fn of_cell(&self, c: CellId) -> u32 {
        self.territory
            .get(c as usize)
            .copied()
            .unwrap_or(NO_TERRITORY)
    }

    /// The cells of territory `t` in curve order; none for [`NO_TERRITORY`].
    pub fn cells_of(&self, t: u32) -> &[CellId] {
        if t == NO_TERRITORY || t as usize >= self.len() {
            return &[];
        }
        &self.cells[self.start[t as usize]..self.start[t as usize + 1]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Environment, Grid, RewardConfig, Scenario, SimConfig, Simulator};

    /// On an uneven split (7 robots, 1,200 cells) every open cell is in exactly one territory,
    /// sizes differ by at most one cell, and each robot owns one.
    #[test]
    fn territories_partition_the_open_cells() {
        let (w, h, n) = (40u32, 30u32, 7usize);
        let sc = Scenario {
            name: "parts".into(),
            grid: Grid::open(w, h, 50.0),
            orders: vec![],
            couriers: vec![],
            rv_starts: (0..n as u32).map(|i| (i * 173) % (w * h)).collect(),
            environment: Environment::default(),
            mdrp: None,
        };
        let sim = Simulator::new(&sc, n, SimConfig::default(), RewardConfig::default()).unwrap();
        let city = sim.city();
        let t = Territories::build(city);
        assert_eq!(t.len(), n);
        assert!(t.fits(city.agents.len()));
        let sizes: Vec<usize> = (0..n as u32).map(|k| t.cells_of(k).len()).collect();
        assert_eq!(sizes.iter().sum::<usize>(), (w * h) as usize);
        assert!(sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1);
        for k in 0..n as u32 {
            assert!(t.cells_of(k).iter().all(|&c| t.of_cell(c) == k));
        }
        let mut owners: Vec<u32> = city.robots().map(|a| t.of_agent(a)).collect();
        owners.sort_unstable();
        assert_eq!(owners, (0..n as u32).collect::<Vec<_>>());
        assert!(t.cells_of(NO_TERRITORY).is_empty());
    }
}
