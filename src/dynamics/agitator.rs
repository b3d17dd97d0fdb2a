//! Agitator kinematics: a rigid body turning at a prescribed ω about the x axis (Yade's
//! RotationEngine with rotateAroundZero, PHYSICS.md §5).
//!
//! [`place_walls`] (set `Kinematics`) puts every part at the agitator's current angle θ_k before the
//! contacts of step k are computed; [`rotate_agitator`] (set `Integrate`) then advances θ by ω·dt, as
//! Yade's NewtonIntegrator moves kinematic bodies after the forces. Surface velocities are the exact
//! rigid-body velocities ω x̂ × c (Yade uses the chord velocity of each facet centre plus ω × (c − x_f);
//! the two differ by O((ω dt)²), a documented departure).

use bevy_ecs::prelude::*;

use crate::dynamics::StepControl;
use crate::geometry::{Agitator, BodyShape, WallPart, Walls};
use crate::particles::MaterialId;

/// Write every wall part's world shape and angular velocity into [`Walls`] (set `Kinematics`).
pub fn place_walls(
    mut walls: ResMut<Walls>,
    parts: Query<(&WallPart, &BodyShape, &MaterialId, Option<&ChildOf>)>,
    agitators: Query<&Agitator>,
) {
    let mut angle = 0.0;
    for (part, shape, mat, parent) in &parts {
        let entry = &mut walls.list[part.id as usize];
        entry.material = mat.0;
        match parent.and_then(|p| agitators.get(p.parent()).ok()) {
            Some(a) => {
                entry.shape = shape.0.rotated_about_x(a.angle_rad);
                angle = a.angle_rad;
                entry.omega_rad_per_s = a.omega_rad_per_s;
            }
            None => {
                entry.shape = shape.0;
                entry.omega_rad_per_s = 0.0;
            }
        }
        if let crate::geometry::Shape::Plate { e1, e2, .. } = entry.shape {
            entry.face_normal = e1.cross(e2);
        }
    }
    walls.agitator_angle_rad = angle;
}

/// Advance the agitator angle by ω·dt (set `Integrate`).
pub fn rotate_agitator(ctl: Res<StepControl>, mut agitators: Query<&mut Agitator>) {
    for mut a in &mut agitators {
        a.angle_rad += a.omega_rad_per_s * ctl.dt_s;
    }
}
