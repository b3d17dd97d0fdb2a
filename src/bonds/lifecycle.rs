//! The cohesive bond lifecycle (Yade's Ip2 side of it, PHYSICS.md §1): new contacts get their law's
//! physics, and become bonds at cohesion activation (setCohesionNow: every real contact, once) and, when
//! enabled, at creation (setCohesionOnNewContacts). Breaking happens inside the law (`Forces` set), where
//! Yade decides it with the same step's trial forces: in tension beyond the normal adhesion, in shear beyond
//! the shear adhesion + friction; a broken pair that touches again later is a new contact and is bonded
//! again. Bond state is law history (`ContactHistory<L>`), not an entity.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use crate::collision::{PairContacts, Touch, WallContacts};
use crate::contact_laws::{ContactHistory, ContactLaw, LawParams, pair_geom, pair_info, pair_point, wall_geom, wall_info};
use crate::dynamics::StepControl;
use crate::geometry::Walls;
use crate::materials::Materials;
use crate::particles::ParticleCache;

/// New-contact physics and bond creation (set `Bonds`): every new contact gets `L::init`; it is bonded
/// when `bond_new_contacts` is on; on the activation step every real contact is bonded (setCohesionNow).
/// On ordinary steps only the narrow phase's `new_slots` are visited.
#[allow(clippy::too_many_arguments)]
pub fn init_contacts_and_bonds<L: ContactLaw>(
    params: Res<LawParams<L>>,
    materials: Res<Materials>,
    walls: Res<Walls>,
    cache: Res<ParticleCache>,
    ctl: Res<StepControl>,
    pc: Res<PairContacts>,
    wc: Res<WallContacts>,
    mut hist: ResMut<ContactHistory<L>>,
) {
    let p = &params.0;
    let (m, c, dt) = (&*materials, &*cache, ctl.dt_s);
    let (now, on_new) = (ctl.bond_now, ctl.bond_new_contacts);
    let hist = &mut *hist;
    // Yade's Ip2: a new contact gets fresh physics; bond it if asked (both steps for either contact kind).
    let init_and_bond = |touch: Touch, info: &crate::contact_laws::PairInfo, g: &crate::collision::ContactGeom, h: &mut L::History| {
        if touch == Touch::New {
            *h = L::init(p, info, g);
        }
        if now || on_new {
            L::bond(p, info, g, h);
        }
    };
    let pair_one = |slot: usize, h: &mut L::History| {
        let touch = pc.touch[slot];
        if touch != Touch::None {
            let (i, j) = (pc.pair[slot][0] as usize, pc.pair[slot][1] as usize);
            // an existing contact's geometry is the law pass's to store; this is the same computation
            let (now, prev) = pair_point(c, i, j, &pc.contact[slot], touch);
            init_and_bond(touch, &pair_info(m, c, i, j), &pair_geom(c, i, j, &now, prev, dt), h);
        }
    };
    let wall_one = |k: usize, h: &mut L::History| {
        let touch = wc.touch[k];
        if touch != Touch::None {
            let (w, part) = (wc.wall[k], wc.particle[k] as usize);
            init_and_bond(touch, &wall_info(m, &walls, c, w, part), &wall_geom(c, &walls, w, part, &wc.contact[k], touch, dt), h);
        }
    };
    if now {
        hist.pair.par_iter_mut().enumerate().with_min_len(2048).for_each(|(k, h)| pair_one(k, h));
        hist.wall.par_iter_mut().enumerate().with_min_len(2048).for_each(|(k, h)| wall_one(k, h));
    } else {
        for &k in &pc.new_slots {
            pair_one(k as usize, &mut hist.pair[k as usize]);
        }
        for &k in &wc.new_slots {
            wall_one(k as usize, &mut hist.wall[k as usize]);
        }
    }
}
