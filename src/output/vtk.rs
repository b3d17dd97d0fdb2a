//! VTK XML output for ParaView: particles as a `.vtu` point cloud, walls and agitator surfaces as a
//! `.vtp` triangle mesh at their current angle, and a `.pvd` collection per run.
//!
//! Particles carry `radius` \[m\], `velocity` \[m/s\], `angular_velocity` \[rad/s\], `bonds` and `contacts`
//! as point data (in ParaView: *Point Gaussian* with the `radius` array as scale gives the spheres).
//! Files are ASCII (readable, diffable) and written atomically.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::collision::{PairContacts, WallContacts};
use crate::contact_laws::ActiveLaw;
use crate::geometry::{Shape, Walls};
use crate::particles::ParticleCache;
use crate::protocol::report::write_atomic;

/// The box the drum occupies \[m\], to draw infinite planes and the open U-profile.
#[derive(Clone, Copy, Debug)]
pub struct DrumBox {
    pub length_m: f64,
    pub half_width_m: f64,
    pub cover_height_m: f64,
}

/// A time series of frames in one folder.
#[derive(Clone, Debug)]
pub struct VtkSeries {
    pub dir: PathBuf,
    /// File name prefix (e.g. `mix_0.95`).
    pub prefix: String,
    /// (time \[s\], particle file, surface file) per frame.
    pub frames: Vec<(f64, String, String)>,
}

impl VtkSeries {
    pub fn new(dir: &Path, prefix: &str) -> Self {
        Self { dir: dir.to_path_buf(), prefix: prefix.to_string(), frames: Vec::new() }
    }

    /// Frames 1..=k were written by an earlier part of this run (resumed from a checkpoint), every
    /// `every_s` seconds: list them in the `.pvd` again.
    pub fn assume_frames(&mut self, k: u64, every_s: f64) {
        for j in 1..=k {
            let (pf, sf) = self.names(j);
            self.frames.push((j as f64 * every_s, pf, sf));
        }
    }

    fn names(&self, k: u64) -> (String, String) {
        (format!("{}_particles_{k:05}.vtu", self.prefix), format!("{}_surfaces_{k:05}.vtp", self.prefix))
    }

    /// Write the current state as the next frame (numbered from 1) and update the `.pvd`.
    pub fn write_frame(&mut self, world: &World, time_s: f64, drum: &DrumBox) -> Result<(), String> {
        std::fs::create_dir_all(&self.dir).map_err(|e| format!("cannot create {}: {e}", self.dir.display()))?;
        let (pf, sf) = self.names(self.frames.len() as u64 + 1);
        write_atomic(&self.dir.join(&pf), particles_vtu(world).as_bytes())?;
        write_atomic(&self.dir.join(&sf), surfaces_vtp(world.resource::<Walls>(), drum).as_bytes())?;
        self.frames.push((time_s, pf, sf));
        write_atomic(&self.dir.join(format!("{}.pvd", self.prefix)), self.pvd().as_bytes())
    }

    /// The `.pvd` collection: particles as part 0, surfaces as part 1 of every time step.
    pub fn pvd(&self) -> String {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n",
        );
        for (t, p, w) in &self.frames {
            let _ = writeln!(s, "<DataSet timestep=\"{t:.9e}\" part=\"0\" file=\"{p}\"/>");
            let _ = writeln!(s, "<DataSet timestep=\"{t:.9e}\" part=\"1\" file=\"{w}\"/>");
        }
        s + "</Collection>\n</VTKFile>\n"
    }
}

fn data_array(s: &mut String, name: &str, components: usize, values: impl Iterator<Item = f64>) {
    let _ = writeln!(s, "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"ascii\">");
    for v in values {
        let _ = write!(s, "{v:.9e} ");
    }
    s.push_str("\n</DataArray>\n");
}

/// Bonds and contacts per particle from the contact arrays.
fn counts(world: &World, n: usize) -> (Vec<u32>, Vec<u32>) {
    let pc = world.resource::<PairContacts>();
    let wc = world.resource::<WallContacts>();
    let bonded = (world.resource::<ActiveLaw>().bonded_slots)(world);
    let (mut bonds, mut contacts) = (vec![0u32; n], vec![0u32; n]);
    for (k, pair) in pc.pair.iter().enumerate() {
        if pc.touch.get(k).is_some_and(|t| t.is_real()) {
            for &p in pair {
                contacts[p as usize] += 1;
                if bonded.get(k).copied().unwrap_or(false) {
                    bonds[p as usize] += 1;
                }
            }
        }
    }
    for (&p, t) in wc.particle.iter().zip(&wc.touch) {
        if t.is_real() {
            contacts[p as usize] += 1;
        }
    }
    (bonds, contacts)
}

/// The particles as a VTK UnstructuredGrid of vertices.
pub fn particles_vtu(world: &World) -> String {
    let c = world.resource::<ParticleCache>();
    let n = c.len();
    let (bonds, contacts) = counts(world, n);
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n",
    );
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">");
    s.push_str("<PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    data_array(&mut s, "radius", 1, c.radius.iter().copied());
    data_array(&mut s, "velocity", 3, c.vel.iter().flat_map(|v| [v.x, v.y, v.z]));
    data_array(&mut s, "angular_velocity", 3, c.ang_vel.iter().flat_map(|v| [v.x, v.y, v.z]));
    data_array(&mut s, "bonds", 1, bonds.iter().map(|&b| b as f64));
    data_array(&mut s, "contacts", 1, contacts.iter().map(|&b| b as f64));
    s.push_str("</PointData>\n<Points>\n");
    data_array(&mut s, "points", 3, c.pos.iter().flat_map(|p| [p.x, p.y, p.z]));
    s.push_str("</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for k in 0..n {
        let _ = write!(s, "{k} ");
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for k in 0..n {
        let _ = write!(s, "{} ", k + 1);
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for _ in 0..n {
        s.push_str("1 "); // VTK_VERTEX
    }
    s.push_str("\n</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    s
}

/// Triangles of one shape inside the drum box.
pub fn triangulate(shape: &Shape, drum: &DrumBox, out_pts: &mut Vec<DVec3>, out_tri: &mut Vec<[usize; 3]>) {
    let quad = |p: [DVec3; 4], pts: &mut Vec<DVec3>, tri: &mut Vec<[usize; 3]>| {
        let b = pts.len();
        pts.extend(p);
        tri.push([b, b + 1, b + 2]);
        tri.push([b, b + 2, b + 3]);
    };
    let (l, w, h) = (drum.length_m, drum.half_width_m, drum.cover_height_m);
    const SEG: usize = 32;
    match *shape {
        Shape::Plane { point, normal } => {
            // the plane's rectangle across the drum's bounding box
            let centre = DVec3::new(0.5 * l, 0.0, 0.5 * (h - w));
            let c = centre - normal * (centre - point).dot(normal);
            let (t1, t2) = normal.any_orthonormal_pair();
            let half = 0.5 * (l * l + 4.0 * w * w + (h + w) * (h + w)).sqrt();
            let (a, b) = if normal.x.abs() > 0.9 {
                (DVec3::Y * w, DVec3::Z * 0.5 * (h + w))
            } else if normal.z.abs() > 0.9 {
                (DVec3::X * 0.5 * l, DVec3::Y * w)
            } else {
                (t1 * half, t2 * half)
            };
            quad([c - a - b, c + a - b, c + a + b, c - a + b], out_pts, out_tri);
        }
        Shape::Trough { radius_m: r } => {
            // half-cylinder z ≤ 0, then the two side walls up to the cover
            for k in 0..SEG {
                let (a0, a1) = (std::f64::consts::PI * k as f64 / SEG as f64, std::f64::consts::PI * (k + 1) as f64 / SEG as f64);
                let p = |a: f64, x: f64| DVec3::new(x, r * a.cos(), -r * a.sin());
                quad([p(a0, 0.0), p(a0, l), p(a1, l), p(a1, 0.0)], out_pts, out_tri);
            }
            for y in [-r, r] {
                quad([DVec3::new(0.0, y, 0.0), DVec3::new(l, y, 0.0), DVec3::new(l, y, h), DVec3::new(0.0, y, h)], out_pts, out_tri);
            }
        }
        Shape::Shaft { radius_m: r } => {
            for k in 0..SEG {
                let (a0, a1) = (std::f64::consts::TAU * k as f64 / SEG as f64, std::f64::consts::TAU * (k + 1) as f64 / SEG as f64);
                let p = |a: f64, x: f64| DVec3::new(x, r * a.cos(), r * a.sin());
                quad([p(a0, 0.0), p(a0, l), p(a1, l), p(a1, 0.0)], out_pts, out_tri);
            }
        }
        Shape::Plate { center, e1, half1_m, e2, half2_m } => {
            let (a, b) = (e1 * half1_m, e2 * half2_m);
            quad([center - a - b, center + a - b, center + a + b, center - a + b], out_pts, out_tri);
        }
    }
}

/// All wall and agitator parts, world frame, as a VTK PolyData of triangles with a `part` cell array.
pub fn surfaces_vtp(walls: &Walls, drum: &DrumBox) -> String {
    let (mut pts, mut tri, mut part) = (Vec::new(), Vec::new(), Vec::new());
    for (id, w) in walls.list.iter().enumerate() {
        let before = tri.len();
        triangulate(&w.shape, drum, &mut pts, &mut tri);
        part.extend(std::iter::repeat_n(id as f64, tri.len() - before));
    }
    let mut s =
        String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n<PolyData>\n");
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{}\" NumberOfPolys=\"{}\">", pts.len(), tri.len());
    s.push_str("<CellData Scalars=\"part\">\n");
    data_array(&mut s, "part", 1, part.into_iter());
    s.push_str("</CellData>\n<Points>\n");
    data_array(&mut s, "points", 3, pts.iter().flat_map(|p| [p.x, p.y, p.z]));
    s.push_str("</Points>\n<Polys>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for t in &tri {
        let _ = write!(s, "{} {} {} ", t[0], t[1], t[2]);
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for k in 0..tri.len() {
        let _ = write!(s, "{} ", 3 * (k + 1));
    }
    s.push_str("\n</DataArray>\n</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    s
}
