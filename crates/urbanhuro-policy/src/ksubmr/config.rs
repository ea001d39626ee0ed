//! The `[ksubmr]` section of an experiment file: parameters of KSubMR order dispatch
//! (paper Sec. III-B.2, Algorithms 1-2; model-spec section 5). Each field names its paper symbol.

use serde::{Deserialize, Serialize};
use urbanhuro_sim::ConfigError;

/// Shape of the pairwise redundancy kernel `k(dis)` inside `rho(S)` (Eq. 14).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelShape {
    /// `exp(-dis^2 / (2 sigma^2))`, the Gaussian (RBF) reading: with `sigma` = 250 m its influence
    /// radius is a few hundred metres, as the paper says of `sigma` ("controls the effective
    /// influence radius"). The default; see [`crate::ksubmr::objective`] for why.
    Gaussian,
    /// `exp(-dis / (2 sigma^2))`, Eq. (14) as printed (dis in metres). With `sigma` = 250 m the
    /// length scale is `2 sigma^2` = 125 km, so the kernel is nearly 1 across a whole city and
    /// `rho(S)` is close to 1: the sensing term almost vanishes. Truncating it at `cutoff_sigmas`
    /// is a large change of the objective, not a small error; set a cutoff above the city's
    /// diameter to evaluate it exactly (each gain then touches every chosen assignment).
    Exponential,
}

/// How KSubMR measures the sensing value `v_s` of a pair (`ksubmr.sensing_value`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensingValueKind {
    /// Model-spec section 5 as written: a courier's `v_s` is the unsensed weight on its route (a
    /// count of cells, tens on a long route), a robot's the routing layer's
    /// [`urbanhuro_sim::SensingValue::rv_sensing_values`] (DSRQN: `V_reg(drop-off) -
    /// V_reg(current)`, a Q-value difference of order 1).
    Gross,
    /// One unit for both, cells newly sensed beyond what the agent's time would sense
    /// otherwise: a courier's route weight minus the slot's unsensed weight per route cell times
    /// its route's length (so a longer route is not worth more by being longer), a robot's from
    /// [`urbanhuro_sim::SensingValue::rv_net_sensing_values`] (DSRQN: the route weight, minus the
    /// cells the robot would sense on its own in the same moves, plus `V_reg(drop-off) -
    /// V_reg(current)`).
    Net,
}

/// Which candidates the deadline guard judges by their whole plan (`plan_slack`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanSlack {
    /// Every candidate by the new order's slack when served after what it holds.
    Off,
    /// Robot candidates by their whole plan, couriers as `off`.
    Robots,
    /// Every candidate by its whole plan.
    All,
}

impl PlanSlack {
    /// Whether candidates of this kind are judged by their whole plan.
    pub fn covers(self, robot: bool) -> bool {
        match self {
            PlanSlack::Off => false,
            PlanSlack::Robots => robot,
            PlanSlack::All => true,
        }
    }
}

/// KSubMR parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KsubmrConfig {
    /// `M`: logical partitions of the pending orders for the map round (Algorithm 1), keyed by a
    /// hash of the order id; independent of the number of threads (paper: one per worker; spec: 8).
    pub partitions: u32,
    /// `N`: agents each order shortlists in the map round (Algorithm 1; paper: 5). The adaptive
    /// shortlist may extend it up to `max_top_n` under contention (see `contention_cover`).
    pub top_n: u32,
    /// Upper bound of the adaptive shortlist length (at most `candidates`).
    pub max_top_n: u32,
    /// Contention fix of the map round: a shortlist grows past `top_n` until the expected spare
    /// capacity it covers, `sum_d c_d / demand_d` over its agents (demand_d = orders that rank `d`
    /// among their first `top_n` candidates), reaches this value. 0 = the paper's plain Top-N.
    pub contention_cover: f64,
    /// `epsilon` of the threshold greedy (Algorithm 2): tau decreases by the factor `(1 - eps)` from
    /// `tau_0` (largest single-pair gain) and stops at `eps * tau_0` (spec: 0.1).
    pub epsilon: f64,
    /// Final fill pass after Algorithm 2: orders still unassigned try every candidate (not only
    /// their shortlist) on the residual capacities, with the same thresholds and then any positive
    /// gain. Part of the contention fix.
    pub fill_pass: bool,
    /// RandGreeDi's safeguard: also keep the best partition-local greedy solution of the map round
    /// and return it if it beats the reduce round.
    pub safeguard: bool,
    /// `sigma` of Eq. (14), metres (spec: 250).
    pub sigma_m: f64,
    /// KernelShape of Eq. (14): `gaussian` (default) or `exponential` (as printed).
    pub kernel: KernelShape,
    /// The kernel is truncated to 0 beyond `cutoff_sigmas * sigma_m` metres (Gaussian at 4 sigma:
    /// `exp(-8)` = 3.4e-4). Both the incremental gains and the from-scratch objective use the same
    /// truncated kernel, so they agree exactly.
    pub cutoff_sigmas: f64,
    /// `lambda` of Eq. (5), weight of the sensing value `v_s` against `r_d` (spec: 1).
    pub lambda: f64,
    /// How `v_s` is measured ([`SensingValueKind`]; default `net`, a deviation from the spec's
    /// `gross`, see DESIGN.md "One unit for the sensing value").
    pub sensing_value: SensingValueKind,
    /// A pair's `v_s` is scaled by `min(1, slack / sensing_slack_min)` (0 below no slack, 0 =
    /// off): sensing may spend only the slack a candidate has beyond this many minutes.
    pub sensing_slack_min: f64,
    /// Use the redundancy penalty `rho(S)` (Eq. 13-14); off = the modular objective
    /// `sum r_d + lambda * sum v_s`.
    pub redundancy: bool,
    /// `K`: candidate agents per order, the nearest available agents by travel time to the pickup.
    pub candidates: u32,
    /// Candidate agents must reach the pickup within this many minutes (from their current cell).
    pub max_candidate_minutes: f64,
    /// Deadline guard (minutes). When an order has candidates whose estimated handover is at
    /// least this long before its deadline, only those candidates are kept; otherwise only its
    /// soonest candidate is kept. Negative disables the guard (the paper's literal objective,
    /// where lateness costs only the `beta^delay` discount of Eq. 1). See the module doc of
    /// `candidates` for why this is on by default.
    pub deadline_guard_min: f64,
    /// Which candidates the deadline guard judges by their whole plan: `off` (the new order's
    /// slack when served after the held ones), `robots` or `all`. Judged by the whole plan, a
    /// candidate's slack is the least over its held orders and the new one with the order added
    /// (`City::plan_slack_with`: the earliest-deadline walk that agents follow), so a new
    /// earlier-deadline order cannot make the held ones late. See the README, "DSRQN against
    /// other routers".
    pub plan_slack: PlanSlack,
    /// After the solve, an agent given several orders in one slot keeps only those that its
    /// whole plan can take together without losing the slack its plan has with each of them
    /// alone, capped at the guard (`candidates::joint_guard`); the others stay pending for the
    /// next slot.
    pub joint_guard: bool,
    /// Graceful overload (beyond the paper; [`super::rescue`], on by default under every rule
    /// set): before the solve, each pending order whose deadline has already passed goes,
    /// oldest first, to the available agent with the earliest estimated handover (one such
    /// order per agent and slot); after it, each pending order the solve left unassigned goes,
    /// oldest first, to the free agent (at any distance) that hands it over soonest. No order
    /// is left to be cancelled while an agent that may take it is free.
    pub rescue: bool,
    /// MDRP rules only ([`urbanhuro_sim::mdrp`]; beyond the paper): after the solve, each courier
    /// given an order also takes the slot's other pending orders of that restaurant, oldest
    /// first, while its bundle's least slack stays at least what it was or the guard
    /// (`candidates::bundle_fill`). Under the grid rules it does nothing.
    pub bundle_fill: bool,
}

impl Default for KsubmrConfig {
    fn default() -> Self {
        KsubmrConfig {
            partitions: 8,
            top_n: 5,
            max_top_n: 12,
            contention_cover: 1.0,
            epsilon: 0.1,
            fill_pass: true,
            safeguard: true,
            sigma_m: 250.0,
            kernel: KernelShape::Gaussian,
            cutoff_sigmas: 4.0,
            lambda: 1.0,
            sensing_value: SensingValueKind::Net,
            sensing_slack_min: 30.0,
            redundancy: true,
            candidates: 12,
            max_candidate_minutes: 30.0,
            deadline_guard_min: 3.0,
            plan_slack: PlanSlack::All,
            joint_guard: true,
            rescue: true,
            bundle_fill: true,
        }
    }
}

fn check(ok: bool, key: &str, reason: &str) -> Result<(), ConfigError> {
    ConfigError::check(ok, format!("ksubmr.{key}"), reason)
}

impl KsubmrConfig {
    /// Rejects values the algorithms cannot use, naming the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(self.partitions >= 1, "partitions", "must be at least 1")?;
        check(self.top_n >= 1, "top_n", "must be at least 1")?;
        check(
            self.max_top_n >= self.top_n,
            "max_top_n",
            "must be at least top_n",
        )?;
        check(self.candidates >= 1, "candidates", "must be at least 1")?;
        ConfigError::non_negative(self.contention_cover, "ksubmr.contention_cover")?;
        check(
            self.epsilon > 0.0 && self.epsilon < 1.0,
            "epsilon",
            "must be in (0, 1)",
        )?;
        check(
            self.sigma_m.is_finite() && self.sigma_m > 0.0,
            "sigma_m",
            "must be a positive number of metres",
        )?;
        check(
            self.cutoff_sigmas.is_finite() && self.cutoff_sigmas > 0.0,
            "cutoff_sigmas",
            "must be a positive number",
        )?;
        ConfigError::non_negative(self.lambda, "ksubmr.lambda")?;
        check(
            self.sensing_slack_min.is_finite() && self.sensing_slack_min >= 0.0,
            "sensing_slack_min",
            "must be a finite number of minutes >= 0",
        )?;
        check(
            self.max_candidate_minutes > 0.0,
            "max_candidate_minutes",
            "must be positive (inf allowed)",
        )?;
        Ok(())
    }

    /// The kernel cutoff in metres.
    pub fn cutoff_m(&self) -> f64 {
        self.cutoff_sigmas * self.sigma_m
    }

    /// Number of threshold rounds of Algorithm 2: the smallest `r` with `(1 - eps)^r <= eps`,
    /// i.e. `ceil(ln eps / ln(1 - eps))` (22 for eps = 0.1). The loop never runs more rounds.
    pub fn threshold_rounds(&self) -> u32 {
        ((self.epsilon.ln() / (1.0 - self.epsilon).ln())
            .ceil()
            .max(1.0)) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_parse_from_toml() {
        KsubmrConfig::default().validate().unwrap();
        let c: KsubmrConfig = toml::from_str("top_n = 7\nkernel = \"exponential\"").unwrap();
        assert_eq!(c.top_n, 7);
        assert_eq!(c.kernel, KernelShape::Exponential);
        let c: KsubmrConfig = toml::from_str("plan_slack = \"robots\"").unwrap();
        assert!(c.plan_slack.covers(true) && !c.plan_slack.covers(false));
        assert!(toml::from_str::<KsubmrConfig>("plan_slack = \"some\"").is_err());
        assert!(toml::from_str::<KsubmrConfig>("topn = 7").is_err());
        assert_eq!(KsubmrConfig::default().threshold_rounds(), 22);
    }

    #[test]
    fn bad_values_name_their_key() {
        let c = KsubmrConfig {
            epsilon: 1.0,
            ..Default::default()
        };
        assert_eq!(c.validate().unwrap_err().key, "ksubmr.epsilon");
    }
}
