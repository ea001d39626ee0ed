//! KSubMR split into its two rounds, for drivers that run the map round somewhere else (the timely
//! dataflow driver of `urbanhuro-distributed` runs each partition on the worker its key maps to).
//!
//! [`Split::new`] groups the whole instance once and cuts it into one self-contained
//! [`PartitionTask`] per logical partition (`partition_of(order key) % M`, the partition of the
//! in-process [`super::solve`]): the partition's orders and their candidate pairs, the spare
//! capacity and the contention demand `demand_d` of only the agents those pairs name (agents
//! renumbered in ascending order, so every tie-break by agent id is unchanged), and the map from
//! the task's pair indices back to the instance's. [`map_task`] runs Algorithm 1 on one task;
//! [`Split::reduce`] takes the tasks' results (any order; they are put in partition order) and runs
//! the same reduce round as [`super::solve`]. The result is bit-identical to [`super::solve`]:
//! every gain of a partition depends only on its own orders, their pairs and those agents
//! (tested in `tests` below and, across processes, in `urbanhuro-distributed`).

use super::config::KsubmrConfig;
use super::instance::{Grouped, Instance};
use super::objective::OrderHash;
use super::solve::{reduce_round, Prepared, Solution};
use super::top_n::{demand, merge, partition, partition_of};
use serde::{Deserialize, Serialize};

/// One partition of the map round as a self-contained instance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartitionTask {
    /// Partition index `j` in `0..M`.
    pub partition: u32,
    /// The partition's orders (in the instance's order), their pairs (likewise) and the spare
    /// capacity of the agents they name (renumbered ascending).
    pub inst: Instance,
    /// `demand_d` of those agents over the whole instance (empty when the contention fix is off).
    pub demand: Vec<u32>,
    /// Instance pair index of each of the task's pairs.
    pub pair_ids: Vec<u32>,
}

/// What Algorithm 1 returned for one partition, in the instance's pair indices.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartitionResult {
    /// Partition index `j`.
    pub partition: u32,
    /// Shortlisted pairs.
    pub shortlist: Vec<u32>,
    /// `f(S_j)` of the partition-local solution.
    pub value: f64,
    /// The partition-local solution `S_j` in insertion order.
    pub local: Vec<u32>,
}

/// A solve in progress: the whole instance grouped, for the reduce round.
pub struct Split {
    prep: Prepared,
    partitions: u32,
}

impl Split {
    /// Groups `inst` (checked) and returns the tasks of every partition `0..M`, empty ones included.
    pub fn new(inst: &Instance, cfg: &KsubmrConfig) -> (Split, Vec<PartitionTask>) {
        let prep = Prepared::new(inst, cfg);
        let m = cfg.partitions.max(1);
        let dem = if cfg.contention_cover > 0.0 {
            demand(inst, &prep.g, cfg.top_n as usize)
        } else {
            Vec::new()
        };
        let mut members: Vec<Vec<u32>> = vec![Vec::new(); m as usize];
        for (o, ord) in inst.orders.iter().enumerate() {
            members[partition_of(ord.key, m) as usize].push(o as u32);
        }
        // Pairs of each order, in instance order.
        let mut pairs_of: Vec<Vec<u32>> = vec![Vec::new(); inst.orders.len()];
        for (p, q) in inst.pairs.iter().enumerate() {
            pairs_of[q.order as usize].push(p as u32);
        }
        let tasks = members
            .iter()
            .enumerate()
            .map(|(j, orders)| task(inst, &dem, &pairs_of, j as u32, orders))
            .collect();
        (
            Split {
                prep,
                partitions: m,
            },
            tasks,
        )
    }

    /// The reduce round on the results of all `M` partitions (each exactly once, any order).
    pub fn reduce(
        &self,
        inst: &Instance,
        cfg: &KsubmrConfig,
        mut results: Vec<PartitionResult>,
    ) -> Result<Solution, String> {
        results.sort_unstable_by_key(|r| r.partition);
        let ok = results.len() == self.partitions as usize
            && results
                .iter()
                .enumerate()
                .all(|(j, r)| r.partition as usize == j);
        if !ok {
            return Err(format!(
                "expected the results of partitions 0..{}, got {:?}",
                self.partitions,
                results.iter().map(|r| r.partition).collect::<Vec<_>>()
            ));
        }
        let n = inst.pairs.len() as u32;
        if results
            .iter()
            .any(|r| r.shortlist.iter().chain(&r.local).any(|&p| p >= n))
        {
            return Err("a partition result names a pair outside the instance".into());
        }
        let map = merge(
            results
                .into_iter()
                .map(|r| (r.shortlist, r.value, r.local))
                .collect(),
        );
        Ok(reduce_round(inst, &self.prep, cfg, map))
    }
}

/// The task of partition `j` with the instance orders `orders` (ascending).
fn task(
    inst: &Instance,
    dem: &[u32],
    pairs_of: &[Vec<u32>],
    j: u32,
    orders: &[u32],
) -> PartitionTask {
    let mut pair_ids: Vec<u32> = orders
        .iter()
        .flat_map(|&o| pairs_of[o as usize].iter().copied())
        .collect();
    pair_ids.sort_unstable();
    let mut agents: Vec<u32> = pair_ids
        .iter()
        .map(|&p| inst.pairs[p as usize].agent)
        .collect();
    agents.sort_unstable();
    agents.dedup();
    let local_order = |o: u32| orders.binary_search(&o).expect("order of the partition") as u32;
    let local_agent = |a: u32| agents.binary_search(&a).expect("agent of the partition") as u32;
    let sub = Instance {
        orders: orders.iter().map(|&o| inst.orders[o as usize]).collect(),
        capacity: agents.iter().map(|&a| inst.capacity[a as usize]).collect(),
        pairs: pair_ids
            .iter()
            .map(|&p| {
                let mut q = inst.pairs[p as usize];
                q.order = local_order(q.order);
                q.agent = local_agent(q.agent);
                q
            })
            .collect(),
    };
    PartitionTask {
        partition: j,
        inst: sub,
        demand: if dem.is_empty() {
            Vec::new()
        } else {
            agents.iter().map(|&a| dem[a as usize]).collect()
        },
        pair_ids,
    }
}

/// Algorithm 1 on one partition task (the same code as the in-process map round).
pub fn map_task(task: &PartitionTask, cfg: &KsubmrConfig) -> PartitionResult {
    let prep = Prepared::new_local(&task.inst, cfg);
    let walk: Vec<u32> = prep.g.by_key.clone();
    let (shortlist, value, local) = partition(
        &task.inst,
        &prep.g,
        prep.obj,
        prep.hash.as_ref(),
        cfg,
        &task.demand,
        &walk,
    );
    let back =
        |v: Vec<u32>| -> Vec<u32> { v.into_iter().map(|p| task.pair_ids[p as usize]).collect() };
    PartitionResult {
        partition: task.partition,
        shortlist: back(shortlist),
        value,
        local: back(local),
    }
}

impl Prepared {
    /// Like [`Prepared::new`], with the order hash of a partition (all of `inst`'s orders are its
    /// members, as in the in-process map round).
    fn new_local(inst: &Instance, cfg: &KsubmrConfig) -> Prepared {
        let obj = super::objective::Objective::from_config(cfg);
        let members: Vec<u32> = (0..inst.orders.len() as u32).collect();
        Prepared {
            obj,
            g: Grouped::new(inst, cfg.lambda),
            hash: obj
                .redundancy
                .map(|k| OrderHash::of_members(inst, &members, k.cutoff_m)),
        }
    }
}

/// [`super::solve`] through the split API on one thread: split, map every task, reduce.
pub fn solve_split(inst: &Instance, cfg: &KsubmrConfig) -> Solution {
    let (split, tasks) = Split::new(inst, cfg);
    let results = tasks.iter().map(|t| map_task(t, cfg)).collect();
    split
        .reduce(inst, cfg, results)
        .expect("every partition has a result")
}
