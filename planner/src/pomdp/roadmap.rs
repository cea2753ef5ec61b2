//! The long-horizon extension of the POMDP baseline: a cost-to-go roadmap built backwards
//! from the goal (after the paper's use of belief-space roadmaps from goal to start), so the
//! depth-limited tree search is not myopic. It is a grid over the map; every cell holds the
//! length of the shortest path to the goal among the obstacles grown by the clearance a
//! step right after a scan needs (κ·σ(Δt)). The value of a belief is the time to drive that
//! path plus the final scan when σ is still above the goal's bound.

use crate::geometry::{ConvexPolygon, Vec2};
use crate::grid_path::Grid;
use crate::world::World;

#[derive(Debug, Clone)]
pub struct Roadmap {
    grid: Grid,
    /// Path length to the goal per cell, m (∞ where the goal is unreachable).
    distance: Vec<f64>,
    goal: Vec2,
    goal_cell: usize,
}

impl Roadmap {
    /// Builds the roadmap for `world` with obstacles grown by `clearance`, m.
    pub fn new(world: &World, clearance: f64, resolution: f64) -> Roadmap {
        let grown: Vec<ConvexPolygon> = world.inflated_polygons().iter().map(|o| o.offset(clearance)).collect();
        let grid = Grid::new(&world.bounds, resolution);
        let free: Vec<bool> = (0..grid.cells())
            .map(|c| grown.iter().all(|o| o.max_outside_distance(grid.center(c)) >= 0.0))
            .collect();
        let distance = grid.distance_field(world.goal, |c| free[c]);
        Roadmap {
            grid,
            distance,
            goal: world.goal,
            goal_cell: grid.cell_of(world.goal),
        }
    }

    /// Path length from `p` to the goal, m: the cell's value plus the way to its centre
    /// (∞ when the cell cannot reach the goal).
    pub fn distance(&self, p: Vec2) -> f64 {
        let c = self.grid.cell_of(p);
        if c == self.goal_cell {
            return (p - self.goal).norm();
        }
        self.distance[c] + (self.grid.center(c) - p).norm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_grows_away_from_the_goal_and_goes_around_obstacles() {
        let text = r#"
name = "t"
start = [0.0, 0.0]
goal = [10.0, 0.0]
bounds = { min = [-1.0, -5.0], max = [11.0, 5.0] }
[[obstacles]]
vertices = [[4.0, -3.0], [6.0, -3.0], [6.0, 3.0], [4.0, 3.0]]
"#;
        let w = World::from_toml_str(text, "<t>").unwrap();
        let r = Roadmap::new(&w, 0.0, 0.1);
        assert!(r.distance(Vec2::new(10.0, 0.0)) < 1e-12);
        assert!((r.distance(Vec2::new(9.0, 0.0)) - 1.0).abs() < 0.15);
        assert!(r.distance(Vec2::new(8.0, 0.0)) < r.distance(Vec2::new(7.0, 0.0)));
        // From the start the way leads around the 6 m wall: longer than the straight 10 m.
        let d = r.distance(Vec2::new(0.0, 0.0));
        assert!(d > 11.0 && d < 13.5, "{d}");
    }
}
