//! Settings that are legal but useless (a budget below every cost, a start on
//! the goal, ...): reported, never refused.

use super::*;

impl Scenario {
    /// Legal but suspicious settings, one sentence each: no UAVs, a budget
    /// below every UAV's cost (no UAV can ever be asked), UAVs that cost more
    /// than the budget, unused rings, a start on the goal.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.uavs.is_empty() {
            out.push(
                "the scenario has no UAVs: the robot relies on its own sensor only".to_owned(),
            );
        } else {
            let cheapest = self
                .uavs
                .iter()
                .map(|u| u.cost)
                .fold(f64::INFINITY, f64::min);
            if self.budget < cheapest {
                out.push(format!(
                    "budget {} is below every UAV's cost (the cheapest costs {cheapest}): no UAV can ever be asked",
                    self.budget
                ));
            } else {
                // The cheapest UAVs first: how many could one step afford?
                let mut costs: Vec<f64> = self.uavs.iter().map(|u| u.cost).collect();
                costs.sort_by(f64::total_cmp);
                let mut total = 0.0;
                let affordable = costs
                    .iter()
                    .take_while(|&&c| {
                        total += c;
                        total <= self.budget
                    })
                    .count();
                if affordable > limits::MAX_UAVS_PER_REQUEST {
                    out.push(format!(
                        "budget {} affords up to {affordable} UAVs in one step, but a request carries at most {} (limits::MAX_UAVS_PER_REQUEST): the robot asks the first {} its policy picks",
                        self.budget,
                        limits::MAX_UAVS_PER_REQUEST,
                        limits::MAX_UAVS_PER_REQUEST
                    ));
                }
                for (i, uav) in self.uavs.iter().enumerate() {
                    if uav.cost > self.budget {
                        out.push(format!(
                            "uavs[{i}] (id {}) costs {}, more than the budget {}: it can never be asked",
                            uav.id, uav.cost, self.budget
                        ));
                    }
                }
            }
        }
        for (i, ring) in self.rings.iter().enumerate() {
            let used = self
                .uavs
                .iter()
                .any(|u| matches!(&u.patrol, Patrol::Ring { ring: r, .. } if r == &ring.name));
            if !used {
                out.push(format!(
                    "rings[{i}] ({:?}) is not patrolled by any UAV",
                    ring.name
                ));
            }
        }
        if self.map.start == self.map.goal {
            out.push(format!(
                "map.start is the goal (cell {}): every episode ends after one step",
                self.map.goal
            ));
        }
        out
    }
}
