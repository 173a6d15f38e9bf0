//! FCC lattices in reduced units (length a): the ball carved from a lattice by a sphere and
//! the plate as a box of lattice sites. Both use the same nearest-neighbour distance and
//! orientation (cube axes along x, y, z). Plain f64; the GPU gets f32 copies.

use glam::DVec3;

/// Volume per particle of an FCC packing with unit nearest-neighbour distance.
pub use crate::units::V0;

/// Sites of an FCC lattice with nearest-neighbour distance `nn` within `radius` of the
/// origin (a site sits at the origin). Sorted by (z, y, x) so that memory order is spatial.
pub fn ball(radius: f64, nn: f64) -> Vec<DVec3> {
    let h = nn / std::f64::consts::SQRT_2; // half the cube edge
    let k = (radius / h).ceil() as i64 + 1;
    let r2 = radius * radius * (1.0 + 1e-12);
    sites_where(k, k, h, |p| p.length_squared() <= r2)
}

/// Sites of an FCC lattice with nearest-neighbour distance `nn` inside a cylinder about the
/// z axis of `radius` and `length`, centred on the origin (a site sits at the origin). Sorted
/// by (z, y, x), as [`ball`].
pub fn cylinder(radius: f64, length: f64, nn: f64) -> Vec<DVec3> {
    let h = nn / std::f64::consts::SQRT_2; // half the cube edge
    let kr = (radius / h).ceil() as i64 + 1;
    let kz = (0.5 * length / h).ceil() as i64 + 1;
    let r2 = radius * radius * (1.0 + 1e-12);
    let half = 0.5 * length * (1.0 + 1e-12);
    sites_where(kr, kz, h, |p| p.x * p.x + p.y * p.y <= r2 && p.z.abs() <= half)
}

/// Sites of the FCC lattice (axes along x, y, z as for [`cylinder`]) inside a cylinder of
/// `radius` and `length` centred on the origin whose axis is the unit vector `axis`: a rod
/// tilted in the lattice. With `axis` = z it holds the sites of [`cylinder`].
pub fn cylinder_along(radius: f64, length: f64, nn: f64, axis: DVec3) -> Vec<DVec3> {
    let h = nn / std::f64::consts::SQRT_2;
    let k = ((radius + 0.5 * length) / h).ceil() as i64 + 1;
    let r2 = radius * radius * (1.0 + 1e-12);
    let half = 0.5 * length * (1.0 + 1e-12);
    sites_where(k, k, h, |p| {
        let t = p.dot(axis);
        t.abs() <= half && (p - t * axis).length_squared() <= r2
    })
}

/// The FCC sites (half-cube edge `h`) with |x|, |y| <= `kr` h and |z| <= `kz` h for which
/// `inside` holds, sorted by (z, y, x).
fn sites_where(kr: i64, kz: i64, h: f64, inside: impl Fn(DVec3) -> bool) -> Vec<DVec3> {
    let mut out = Vec::new();
    for iz in -kz..=kz {
        for iy in -kr..=kr {
            for ix in -kr..=kr {
                if (ix + iy + iz).rem_euclid(2) != 0 {
                    continue;
                }
                let p = DVec3::new(ix as f64, iy as f64, iz as f64) * h;
                if inside(p) {
                    out.push(p);
                }
            }
        }
    }
    out
}

/// A plate of FCC sites: x, y in [-half_width, half_width] (rounded to whole half-cells, the
/// axis x = y = 0 passing through a column of sites), z from 0 (the top layer) down to
/// -thickness. Returns the sites and, for each, whether it is in the top layer.
pub fn plate(half_width: f64, thickness: f64, nn: f64) -> (Vec<DVec3>, Vec<bool>) {
    plate_shifted(half_width, thickness, nn, [0.0, 0.0])
}

/// [`plate`] with the lattice moved sideways by `offset` (a) inside the same box: the impact
/// axis x = y = 0 then meets the lattice at another point of its cell. The box is the
/// unshifted plate's (whole half-cells), so the plate's size does not change with the offset;
/// only which sites fall inside it does.
pub fn plate_shifted(half_width: f64, thickness: f64, nn: f64, offset: [f64; 2]) -> (Vec<DVec3>, Vec<bool>) {
    let h = nn / std::f64::consts::SQRT_2;
    let nw = (half_width / h).round().max(1.0) as i64;
    let nt = (thickness / h).round().max(1.0) as i64;
    let edge = nw as f64 * h * (1.0 + 1e-12);
    // Index ranges wide enough for any offset of up to a whole cube edge (2h) either way.
    let (sx, sy) = ((offset[0] / h).round() as i64, (offset[1] / h).round() as i64);
    let mut sites = Vec::new();
    let mut top = Vec::new();
    for kz in 0..=nt {
        let iz = -kz;
        for iy in (-nw - sy - 2)..=(nw - sy + 2) {
            let y = iy as f64 * h + offset[1];
            if y.abs() > edge {
                continue;
            }
            for ix in (-nw - sx - 2)..=(nw - sx + 2) {
                if (ix + iy + iz).rem_euclid(2) != 0 {
                    continue;
                }
                let x = ix as f64 * h + offset[0];
                if x.abs() > edge {
                    continue;
                }
                sites.push(DVec3::new(x, y, iz as f64 * h));
                top.push(kz == 0);
            }
        }
    }
    // Top layer first and y increasing within a layer: the renderer's preset cameras (above,
    // and at -y for the section) then draw roughly front to back.
    (sites, top)
}

/// The edge of the FCC lattice's cubic cell, a: the lattice repeats sideways (along x and
/// y) with this period, so impact points within one such square cover every distinct one.
pub fn cube_edge(nn: f64) -> f64 {
    nn * std::f64::consts::SQRT_2
}

/// Number density of an FCC lattice with nearest-neighbour distance `nn`, 1/a^3.
pub fn density(nn: f64) -> f64 {
    1.0 / (V0 * nn * nn * nn)
}
