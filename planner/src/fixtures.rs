//! Shapes and worlds shared by the unit tests.

use crate::geometry::{ConvexPolygon, Vec2};
use crate::world::World;

/// The square [0, 1]².
pub fn unit_square() -> ConvexPolygon {
    ConvexPolygon::new(&[
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(0.0, 1.0),
    ])
    .expect("a square is convex")
}

/// The paper's standard map: start (0, 0), goal (10, 10), a 3 m block at (5, 5).
pub fn block_world() -> World {
    World::from_toml_str(
        "name='t'\nstart=[0.0,0.0]\ngoal=[10.0,10.0]\nbounds={min=[-1.0,-1.0],max=[11.0,11.0]}\n\
         [[obstacles]]\nname='block'\nvertices=[[3.5,3.5],[6.5,3.5],[6.5,6.5],[3.5,6.5]]\n",
        "t",
    )
    .expect("the block world is valid")
}
