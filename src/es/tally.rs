//! What episodes did besides their return, for a generation's diagnostics.

/// What episodes did besides their return, summed over a generation for
/// its diagnostics (rates and means come from the sums). Fields a task does
/// not know stay 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Tally {
    /// Episodes counted (the rollout counts them; an episode's own is 0).
    pub episodes: u64,
    /// Episodes the env ended before their time limit (falls).
    pub terminated: u64,
    /// Goals (flags, controller goals) set and reached, and the sums of the
    /// distance each was set at and of its progress 1 − d/d_c.
    pub goals_set: u64,
    pub goals_reached: u64,
    pub goal_distance_sum: f64,
    pub goal_progress_sum: f64,
    /// Controller outputs, and those with |tanh| > 0.99.
    pub controller_outputs: u64,
    pub controller_saturated: u64,
}

impl Tally {
    pub fn add(&mut self, other: &Tally) {
        self.episodes += other.episodes;
        self.terminated += other.terminated;
        self.goals_set += other.goals_set;
        self.goals_reached += other.goals_reached;
        self.goal_distance_sum += other.goal_distance_sum;
        self.goal_progress_sum += other.goal_progress_sum;
        self.controller_outputs += other.controller_outputs;
        self.controller_saturated += other.controller_saturated;
    }

    /// `part / whole`, `None` when nothing was counted.
    fn ratio(part: f64, whole: u64) -> Option<f64> {
        (whole > 0).then(|| part / whole as f64)
    }

    pub fn termination_rate(&self) -> Option<f64> {
        Self::ratio(self.terminated as f64, self.episodes)
    }

    pub fn goal_reach_rate(&self) -> Option<f64> {
        Self::ratio(self.goals_reached as f64, self.goals_set)
    }

    pub fn mean_goal_distance(&self) -> Option<f64> {
        Self::ratio(self.goal_distance_sum, self.goals_set)
    }

    pub fn mean_goal_progress(&self) -> Option<f64> {
        Self::ratio(self.goal_progress_sum, self.goals_set)
    }

    pub fn controller_saturation(&self) -> Option<f64> {
        Self::ratio(self.controller_saturated as f64, self.controller_outputs)
    }
}
