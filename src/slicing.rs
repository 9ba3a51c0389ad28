//! Proxy geometry for the texture-slicing methods (thesis sections 3.3, 4.2.2, 4.2.3), in render
//! space (the volume's box centred on the origin). Pure math: the GPU draws what this returns.
//!
//! - Object-aligned: three stacks of axis-aligned slices (six directions with their order); the
//!   stack is the axis with the largest component of the view direction, drawn back to front.
//! - View-aligned: planes perpendicular to the view direction, from the farthest to the nearest
//!   corner depth, each the convex polygon where the plane cuts the box: the plane is intersected
//!   with the box's 12 edges (the thesis's ray–plane method) and the points ordered by angle.

use glam::DVec3;

/// The 12 edges of the box `[-half, half]` as pairs of corners.
#[must_use]
pub fn box_edges(half: DVec3) -> [(DVec3, DVec3); 12] {
    let c = |x: f64, y: f64, z: f64| DVec3::new(x * half.x, y * half.y, z * half.z);
    [
        (c(-1., -1., -1.), c(1., -1., -1.)),
        (c(-1., 1., -1.), c(1., 1., -1.)),
        (c(-1., -1., 1.), c(1., -1., 1.)),
        (c(-1., 1., 1.), c(1., 1., 1.)),
        (c(-1., -1., -1.), c(-1., 1., -1.)),
        (c(1., -1., -1.), c(1., 1., -1.)),
        (c(-1., -1., 1.), c(-1., 1., 1.)),
        (c(1., -1., 1.), c(1., 1., 1.)),
        (c(-1., -1., -1.), c(-1., -1., 1.)),
        (c(1., -1., -1.), c(1., -1., 1.)),
        (c(-1., 1., -1.), c(-1., 1., 1.)),
        (c(1., 1., -1.), c(1., 1., 1.)),
    ]
}

/// The convex polygon where the plane `dot(n, p) = d` cuts the box, its vertices in order around
/// the plane's normal (counter-clockwise seen from +n); fewer than three points: empty.
///
/// Each edge P0 → P1 is intersected as in the thesis (Eq. 4.1–4.4): no intersection when the edge
/// is parallel to the plane, else the ratio along the edge, kept when it lies in [0, 1].
#[must_use]
pub fn plane_box_polygon(half: DVec3, n: DVec3, d: f64) -> Vec<DVec3> {
    let mut pts: Vec<DVec3> = Vec::with_capacity(6);
    for (p0, p1) in box_edges(half) {
        let dir = p1 - p0;
        let denom = n.dot(dir);
        if denom.abs() < 1e-15 {
            continue;
        }
        let ratio = (d - n.dot(p0)) / denom;
        if (0.0..=1.0).contains(&ratio) {
            let p = p0 + dir * ratio;
            // A plane through a corner meets three edges there: keep one point.
            if !pts
                .iter()
                .any(|q| (*q - p).length_squared() < 1e-20 * (1.0 + p.length_squared()))
            {
                pts.push(p);
            }
        }
    }
    if pts.len() < 3 {
        return Vec::new();
    }
    let centre = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
    let u = (pts[0] - centre).normalize_or(n.any_orthonormal_vector());
    let v = n.cross(u);
    pts.sort_by(|a, b| {
        let (da, db) = (*a - centre, *b - centre);
        da.dot(v)
            .atan2(da.dot(u))
            .total_cmp(&db.dot(v).atan2(db.dot(u)))
    });
    pts
}

/// The part of a convex polygon inside the box `[lo, hi]`, its vertices in the same order
/// (Sutherland–Hodgman, one axis-aligned plane at a time); fewer than three points: nothing.
#[must_use]
pub fn clip_to_box(poly: &[DVec3], lo: DVec3, hi: DVec3) -> Vec<DVec3> {
    let mut pts = poly.to_vec();
    for axis in 0..3 {
        let mut n = DVec3::ZERO;
        n[axis] = -1.0;
        pts = clip_to_halfspace(&pts, n, -lo[axis]);
        n[axis] = 1.0;
        pts = clip_to_halfspace(&pts, n, hi[axis]);
    }
    pts
}

/// The faces the clip planes cut: per plane (unit normal, offset; kept where n·p ≤ d), its
/// polygon inside the box `[lo, hi]` and on the kept side of the other planes (empty when the
/// plane cuts nothing that is kept). Together with the box's faces they bound the kept part.
#[must_use]
pub fn clip_faces(half: DVec3, lo: DVec3, hi: DVec3, planes: &[(DVec3, f64)]) -> Vec<Vec<DVec3>> {
    planes
        .iter()
        .enumerate()
        .map(|(k, &(n, d))| {
            let mut poly = clip_to_box(&plane_box_polygon(half, n, d), lo, hi);
            for (j, &(m, e)) in planes.iter().enumerate() {
                if j != k {
                    poly = clip_to_halfspace(&poly, m, e);
                }
            }
            poly
        })
        .collect()
}

/// A convex polygon cut to the half-space n·p ≤ d (Sutherland–Hodgman); empty when less than a
/// triangle is left.
#[must_use]
pub fn clip_to_halfspace(poly: &[DVec3], n: DVec3, d: f64) -> Vec<DVec3> {
    if poly.len() < 3 {
        return Vec::new();
    }
    // Signed distance inside the plane: ≥ 0 is kept.
    let inside = |p: DVec3| d - n.dot(p);
    let mut out = Vec::with_capacity(poly.len() + 1);
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (da, db) = (inside(a), inside(b));
        if da >= 0.0 {
            out.push(a);
        }
        if (da >= 0.0) != (db >= 0.0) {
            out.push(a + (b - a) * (da / (da - db)));
        }
    }
    if out.len() < 3 { Vec::new() } else { out }
}

/// View-aligned slices for a view direction `forward` (unit), spaced `spacing` apart, ordered
/// back to front (farthest first). Planes sit at depths `k · spacing` from the box centre, so the
/// set does not shift when the camera moves by less than a slice.
#[must_use]
pub fn view_aligned(
    half: DVec3,
    forward: DVec3,
    spacing: f64,
    max_slices: usize,
) -> Vec<Vec<DVec3>> {
    // Depth along the view direction of the box's corners, relative to the centre.
    let extent = half.x * forward.x.abs() + half.y * forward.y.abs() + half.z * forward.z.abs();
    let mut spacing = spacing;
    if 2.0 * extent / spacing > max_slices as f64 {
        spacing = 2.0 * extent / max_slices as f64;
    }
    let k_max = (extent / spacing).floor() as i64;
    (-k_max..=k_max)
        .rev()
        .map(|k| plane_box_polygon(half, forward, k as f64 * spacing))
        .filter(|p| !p.is_empty())
        .collect()
}

/// One stack of object-aligned slices: the axis (0, 1, 2), and quads ordered back to front.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectStack {
    pub axis: usize,
    /// Whether the view looks along +axis (then slices are drawn from the far, + side).
    pub positive: bool,
    pub quads: Vec<[DVec3; 4]>,
}

/// Object-aligned slices for a view direction `forward`: the stack whose axis has the largest
/// `|forward|` component, slices `spacing` apart along it (centred in the box), back to front.
#[must_use]
pub fn object_aligned(half: DVec3, forward: DVec3, spacing: f64, max_slices: usize) -> ObjectStack {
    let a = forward.abs();
    let axis = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    let positive = forward[axis] > 0.0;
    let h = half[axis];
    let mut spacing = spacing;
    if 2.0 * h / spacing > max_slices as f64 {
        spacing = 2.0 * h / max_slices as f64;
    }
    let k_max = (h / spacing).floor() as i64;
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let quad = |pos: f64| {
        let corner = |su: f64, sv: f64| {
            let mut p = DVec3::ZERO;
            p[axis] = pos;
            p[u] = su * half[u];
            p[v] = sv * half[v];
            p
        };
        [
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
        ]
    };
    // Back to front: looking along +axis the far slices have the largest coordinate.
    let ks: Vec<i64> = if positive {
        (-k_max..=k_max).rev().collect()
    } else {
        (-k_max..=k_max).collect()
    };
    ObjectStack {
        axis,
        positive,
        quads: ks.into_iter().map(|k| quad(k as f64 * spacing)).collect(),
    }
}

/// The depth range `[lo, hi]` along unit `dir` (relative to the box centre) of the occupied
/// macrocells' footprints, or `None` when every cell is empty. Cells are `cell` voxels a side
/// over a grid of `spacing`; a footprint reaches half a voxel past the cell's voxel centres.
#[must_use]
pub fn occupied_depths(
    half: DVec3,
    spacing: DVec3,
    cells: [usize; 3],
    occupancy: &[u8],
    cell: usize,
    dir: DVec3,
) -> Option<(f64, f64)> {
    let mut range: Option<(f64, f64)> = None;
    let size = spacing * cell as f64;
    for z in 0..cells[2] {
        for y in 0..cells[1] {
            for x in 0..cells[0] {
                if occupancy[x + cells[0] * (y + cells[1] * z)] == 0 {
                    continue;
                }
                let lo =
                    (DVec3::new(x as f64, y as f64, z as f64) * size - half - spacing).max(-half);
                let hi = (lo + size + 2.0 * spacing).min(half);
                let centre = 0.5 * (lo + hi);
                let r = (0.5 * (hi - lo)).dot(dir.abs());
                let d = centre.dot(dir);
                range = Some(range.map_or((d - r, d + r), |(a, b)| (a.min(d - r), b.max(d + r))));
            }
        }
    }
    range
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(poly: &[DVec3]) -> DVec3 {
        let mut a = DVec3::ZERO;
        for i in 0..poly.len() {
            a += poly[i].cross(poly[(i + 1) % poly.len()]);
        }
        a * 0.5
    }

    #[test]
    fn clipping_a_slice_to_a_box_keeps_the_part_inside() {
        let square = [
            DVec3::new(-1.0, -1.0, 0.0),
            DVec3::new(1.0, -1.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(-1.0, 1.0, 0.0),
        ];
        let area = |p: &[DVec3]| {
            (1..p.len() - 1)
                .map(|i| (p[i] - p[0]).cross(p[i + 1] - p[0]).z * 0.5)
                .sum::<f64>()
        };
        let c = clip_to_box(
            &square,
            DVec3::new(0.0, -2.0, -1.0),
            DVec3::new(2.0, 0.5, 1.0),
        );
        assert!((area(&c) - 1.5).abs() < 1e-12, "area {}", area(&c));
        assert!(c.iter().all(|p| p.x >= 0.0 && p.y <= 0.5));
        // A box that contains the polygon keeps it; one beside it keeps nothing; a plane in
        // the box's face is kept.
        assert_eq!(
            clip_to_box(&square, DVec3::splat(-2.0), DVec3::splat(2.0)),
            square
        );
        assert!(clip_to_box(&square, DVec3::new(1.5, -2.0, -1.0), DVec3::splat(2.0)).is_empty());
        assert_eq!(
            clip_to_box(&square, DVec3::new(-2.0, -2.0, 0.0), DVec3::splat(2.0)).len(),
            4
        );
    }

    #[test]
    fn axis_plane_cuts_a_rectangle() {
        let half = DVec3::new(1.0, 2.0, 3.0);
        let p = plane_box_polygon(half, DVec3::Z, 0.5);
        assert_eq!(p.len(), 4);
        assert!(p.iter().all(|q| (q.z - 0.5).abs() < 1e-12));
        // Ordered around +z: the signed area is +z and equals 2 × 4.
        let a = area(&p);
        assert!((a.z - 8.0).abs() < 1e-9, "{a}");
    }

    #[test]
    fn diagonal_plane_through_the_centre_is_a_hexagon() {
        let n = DVec3::ONE.normalize();
        let p = plane_box_polygon(DVec3::ONE, n, 0.0);
        assert_eq!(p.len(), 6);
        assert!(p.iter().all(|q| n.dot(*q).abs() < 1e-12));
        // Regular hexagon of side √2: area 3√3.
        assert!((area(&p).length() - 3.0 * 3f64.sqrt()).abs() < 1e-9);
        assert!(area(&p).dot(n) > 0.0, "counter-clockwise about n");
    }

    #[test]
    fn planes_outside_or_touching_a_corner_give_nothing() {
        let n = DVec3::ONE.normalize();
        assert!(plane_box_polygon(DVec3::ONE, n, 2.0).is_empty());
        assert!(plane_box_polygon(DVec3::ONE, n, 3f64.sqrt()).is_empty());
    }

    #[test]
    fn view_aligned_slices_go_back_to_front() {
        let f = DVec3::new(0.3, -0.5, 0.8).normalize();
        let s = view_aligned(DVec3::new(1.0, 1.5, 0.7), f, 0.05, 10_000);
        assert!(s.len() > 40);
        let depths: Vec<f64> = s.iter().map(|p| f.dot(p[0])).collect();
        assert!(depths.windows(2).all(|w| w[0] > w[1]), "farthest first");
        let bounded = view_aligned(DVec3::ONE, f, 1e-9, 100);
        assert!(bounded.len() <= 101);
    }

    #[test]
    fn occupied_depths_bound_the_occupied_cells() {
        // 2 × 1 × 1 cells of 8 voxels (spacing 1): only the +x cell is occupied.
        let half = DVec3::new(8.0, 4.0, 4.0);
        let r = occupied_depths(half, DVec3::ONE, [2, 1, 1], &[0, 1], 8, DVec3::X).expect("range");
        assert!(
            (r.0 - (-1.0)).abs() < 1e-12 && (r.1 - 8.0).abs() < 1e-12,
            "{r:?}"
        );
        assert!(occupied_depths(half, DVec3::ONE, [2, 1, 1], &[0, 0], 8, DVec3::X).is_none());
    }

    #[test]
    fn object_aligned_picks_the_dominant_axis_and_orders_back_to_front() {
        let half = DVec3::new(1.0, 1.0, 0.5);
        let st = object_aligned(half, DVec3::new(0.2, -0.9, 0.3).normalize(), 0.1, 1000);
        assert_eq!((st.axis, st.positive), (1, false));
        // Looking along −y: the far slices have the smallest y.
        assert!(st.quads.first().expect("q")[0].y < st.quads.last().expect("q")[0].y);
        assert_eq!(st.quads.len(), 21);
    }
}
