//! Analytic phantoms: closed-form value and gradient on the cube [−1, 1]³, usable unsampled (by
//! the CPU reference renderer) or sampled onto a grid of any size.
//!
//! Sampling puts node i at x = −1 + 2i/(N − 1), so the grid's first and last voxel centres sit on
//! the faces of the cube and `world_from_voxel` maps voxel indices straight into phantom space.
//!
//! Addresses: `phantom:NAME[:SIZE[:TYPE]]`, SIZE `N` or `NXxNYxNZ` (default 64), TYPE `f32`
//! (default), `u16` or `u8`. Integer types store the value quantized over the phantom's range,
//! with the value map taking it back to phantom units.

use std::f64::consts::PI;

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::{Dims, Placement, SpacingUnit, ValueMap, Volume, VoxelData, VoxelType};

/// A scalar field with a closed-form value and gradient.
pub trait Field: Send + Sync {
    /// The value at `p` (phantom space, the cube [−1, 1]³; zero outside where the phantom has
    /// no support).
    fn value(&self, p: DVec3) -> f64;
    /// The gradient at `p`. Piecewise-constant phantoms return zero (their gradient is zero
    /// almost everywhere and a Dirac measure on the boundaries).
    fn gradient(&self, p: DVec3) -> DVec3;
    /// Bounds `[lo, hi]` of the value over the cube.
    fn value_range(&self) -> [f64; 2];
}

/// Marschner–Lobb test signal (Marschner & Lobb 1994).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarschnerLobb {
    pub f_m: f64,
    pub alpha: f64,
}

impl Default for MarschnerLobb {
    fn default() -> Self {
        Self {
            f_m: 6.0,
            alpha: 0.25,
        }
    }
}

impl MarschnerLobb {
    fn rho_r(&self, r: f64) -> f64 {
        (2.0 * PI * self.f_m * (PI * r / 2.0).cos()).cos()
    }
}

impl Field for MarschnerLobb {
    fn value(&self, p: DVec3) -> f64 {
        let r = p.x.hypot(p.y);
        (1.0 - (PI * p.z / 2.0).sin() + self.alpha * (1.0 + self.rho_r(r)))
            / (2.0 * (1.0 + self.alpha))
    }

    fn gradient(&self, p: DVec3) -> DVec3 {
        let k = 1.0 / (2.0 * (1.0 + self.alpha));
        let r = p.x.hypot(p.y);
        let dz = -k * (PI / 2.0) * (PI * p.z / 2.0).cos();
        // ρ_r'(r) = π² f_M sin(πr/2) sin(2π f_M cos(πr/2)); ρ_r'(r)/r is finite as r → 0
        // (sin(πr/2)/r → π/2), so use that limit on the axis.
        let s = (PI * r / 2.0).sin();
        let inner = (2.0 * PI * self.f_m * (PI * r / 2.0).cos()).sin();
        let over_r = if r > 1e-12 { s / r } else { PI / 2.0 };
        let d_over_r = PI * PI * self.f_m * over_r * inner;
        DVec3::new(
            k * self.alpha * d_over_r * p.x,
            k * self.alpha * d_over_r * p.y,
            dz,
        )
    }

    fn value_range(&self) -> [f64; 2] {
        [0.0, 1.0]
    }
}

/// One ellipsoid of constant density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipsoid {
    pub density: f64,
    pub centre: DVec3,
    pub semi_axes: DVec3,
    /// Rotation taking world offsets into the ellipsoid's frame.
    pub frame_from_world: DMat3,
}

impl Ellipsoid {
    #[must_use]
    pub fn contains(&self, p: DVec3) -> bool {
        let q = self.frame_from_world * (p - self.centre) / self.semi_axes;
        q.length_squared() <= 1.0
    }

    /// Length of the part of the line `origin + t·dir` (t in [t0, t1]) inside the ellipsoid,
    /// in units of t (exact; `dir` need not be normalized).
    #[must_use]
    pub fn chord(&self, origin: DVec3, dir: DVec3, t0: f64, t1: f64) -> f64 {
        let o = self.frame_from_world * (origin - self.centre) / self.semi_axes;
        let d = self.frame_from_world * dir / self.semi_axes;
        let a = d.length_squared();
        let b = o.dot(d);
        let c = o.length_squared() - 1.0;
        let disc = b * b - a * c;
        if a <= 0.0 || disc <= 0.0 {
            return 0.0;
        }
        let s = disc.sqrt();
        let (ta, tb) = ((-b - s) / a, (-b + s) / a);
        (tb.min(t1) - ta.max(t0)).max(0.0)
    }
}

/// The 3D Shepp–Logan head phantom in its modified (higher-contrast) form: ten ellipsoids whose
/// densities add, values in [0, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct SheppLogan {
    pub ellipsoids: Vec<Ellipsoid>,
}

/// Euler angles (degrees) φ, θ, ψ in the z-x-z convention of the classic `phantom3d`.
fn euler_zxz(phi: f64, theta: f64, psi: f64) -> DMat3 {
    let (phi, theta, psi) = (phi.to_radians(), theta.to_radians(), psi.to_radians());
    let (cf, sf) = (phi.cos(), phi.sin());
    let (ct, st) = (theta.cos(), theta.sin());
    let (cp, sp) = (psi.cos(), psi.sin());
    // Rows of the rotation; DMat3::from_cols takes columns, so transpose at the end.
    DMat3::from_cols(
        DVec3::new(cp * cf - ct * sf * sp, cp * sf + ct * cf * sp, sp * st),
        DVec3::new(-sp * cf - ct * sf * cp, -sp * sf + ct * cf * cp, cp * st),
        DVec3::new(st * sf, -st * cf, ct),
    )
    .transpose()
}

impl Default for SheppLogan {
    fn default() -> Self {
        // density, a, b, c, x0, y0, z0, phi, theta, psi
        const E: [[f64; 10]; 10] = [
            [1.0, 0.69, 0.92, 0.81, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [-0.8, 0.6624, 0.874, 0.78, 0.0, -0.0184, 0.0, 0.0, 0.0, 0.0],
            [-0.2, 0.11, 0.31, 0.22, 0.22, 0.0, 0.0, -18.0, 0.0, 10.0],
            [-0.2, 0.16, 0.41, 0.28, -0.22, 0.0, 0.0, 18.0, 0.0, 10.0],
            [0.1, 0.21, 0.25, 0.41, 0.0, 0.35, -0.15, 0.0, 0.0, 0.0],
            [0.1, 0.046, 0.046, 0.05, 0.0, 0.1, 0.25, 0.0, 0.0, 0.0],
            [0.1, 0.046, 0.046, 0.05, 0.0, -0.1, 0.25, 0.0, 0.0, 0.0],
            [0.1, 0.046, 0.023, 0.05, -0.08, -0.605, 0.0, 0.0, 0.0, 0.0],
            [0.1, 0.023, 0.023, 0.02, 0.0, -0.606, 0.0, 0.0, 0.0, 0.0],
            [0.1, 0.023, 0.046, 0.02, 0.06, -0.605, 0.0, 0.0, 0.0, 0.0],
        ];
        Self {
            ellipsoids: E
                .iter()
                .map(|e| Ellipsoid {
                    density: e[0],
                    semi_axes: DVec3::new(e[1], e[2], e[3]),
                    centre: DVec3::new(e[4], e[5], e[6]),
                    frame_from_world: euler_zxz(e[7], e[8], e[9]),
                })
                .collect(),
        }
    }
}

impl Field for SheppLogan {
    fn value(&self, p: DVec3) -> f64 {
        let sum: f64 = self
            .ellipsoids
            .iter()
            .filter(|e| e.contains(p))
            .map(|e| e.density)
            .sum();
        // The densities are multiples of 0.1: snap away the rounding of their sum (1 − 0.8 − 0.2
        // would otherwise be −5.6e-17, not 0).
        (sum * 1e12).round() / 1e12
    }

    fn gradient(&self, _p: DVec3) -> DVec3 {
        DVec3::ZERO
    }

    fn value_range(&self) -> [f64; 2] {
        [0.0, 1.0]
    }
}

/// Value 1 inside the axis-aligned cube [−h, h]³, 0 outside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HomogeneousBox {
    pub half: f64,
}

impl Field for HomogeneousBox {
    fn value(&self, p: DVec3) -> f64 {
        if p.abs().max_element() <= self.half {
            1.0
        } else {
            0.0
        }
    }
    fn gradient(&self, _p: DVec3) -> DVec3 {
        DVec3::ZERO
    }
    fn value_range(&self) -> [f64; 2] {
        [0.0, 1.0]
    }
}

/// Value 1 inside the sphere of radius `radius` about the origin, 0 outside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    pub radius: f64,
}

impl Field for Sphere {
    fn value(&self, p: DVec3) -> f64 {
        if p.length_squared() <= self.radius * self.radius {
            1.0
        } else {
            0.0
        }
    }
    fn gradient(&self, _p: DVec3) -> DVec3 {
        DVec3::ZERO
    }
    fn value_range(&self) -> [f64; 2] {
        [0.0, 1.0]
    }
}

/// `amplitude · exp(−|p − centre|² / 2σ²)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussianBlob {
    pub amplitude: f64,
    pub centre: DVec3,
    pub sigma: f64,
}

impl Field for GaussianBlob {
    fn value(&self, p: DVec3) -> f64 {
        let d = p - self.centre;
        self.amplitude * (-d.length_squared() / (2.0 * self.sigma * self.sigma)).exp()
    }
    fn gradient(&self, p: DVec3) -> DVec3 {
        let d = p - self.centre;
        -self.value(p) * d / (self.sigma * self.sigma)
    }
    fn value_range(&self) -> [f64; 2] {
        [0.0, self.amplitude]
    }
}

/// Structure at every scale, for multi-resolution tests: inside the ball of radius 0.9 a sum of
/// `octaves` separable waves, octave k the product of cosines of frequency π·2^k·(1, 1.13, 1.27)
/// along x, y, z with amplitude 2^−k (so every octave adds about the same gradient), mapped to
/// [0, 1]; zero outside the ball (empty space for skipping). Separable, so a block of the grid is
/// computed from one table of cosines per axis and octave (fast enough for volumes of 10¹⁰ voxels).
#[derive(Debug, Clone, PartialEq)]
pub struct Octaves {
    pub octaves: u32,
}

impl Octaves {
    const RADIUS: f64 = 0.9;
    const STRETCH: [f64; 3] = [1.0, 1.13, 1.27];

    /// Octave k's frequency along `axis` and its phase.
    fn wave(k: u32, axis: usize) -> (f64, f64) {
        let f = PI * 2f64.powi(k as i32) * Self::STRETCH[axis];
        (f, 0.7 * f64::from(k) + 0.9 * axis as f64)
    }

    fn weight(k: u32) -> f64 {
        0.5f64.powi(k as i32)
    }

    fn norm(&self) -> f64 {
        (0..self.octaves).map(Self::weight).sum()
    }

    /// The value from each axis's cosines (the same arithmetic for a point and a block).
    fn combine(&self, cx: &[f64], cy: &[f64], cz: &[f64]) -> f64 {
        let mut sum = 0.0;
        for k in 0..self.octaves as usize {
            sum += Self::weight(k as u32) * cx[k] * cy[k] * cz[k];
        }
        0.5 + 0.5 * sum / self.norm()
    }

    fn cosines(&self, axis: usize, c: f64) -> Vec<f64> {
        (0..self.octaves)
            .map(|k| {
                let (f, phase) = Self::wave(k, axis);
                f.mul_add(c, phase).cos()
            })
            .collect()
    }
}

impl Field for Octaves {
    fn value(&self, p: DVec3) -> f64 {
        if p.length_squared() > Self::RADIUS * Self::RADIUS {
            return 0.0;
        }
        self.combine(
            &self.cosines(0, p.x),
            &self.cosines(1, p.y),
            &self.cosines(2, p.z),
        )
    }

    fn gradient(&self, p: DVec3) -> DVec3 {
        if p.length_squared() > Self::RADIUS * Self::RADIUS {
            return DVec3::ZERO;
        }
        let c = [
            self.cosines(0, p.x),
            self.cosines(1, p.y),
            self.cosines(2, p.z),
        ];
        let q = p.to_array();
        let mut g = [0.0; 3];
        for k in 0..self.octaves {
            let w = Self::weight(k);
            for (axis, ga) in g.iter_mut().enumerate() {
                let (f, phase) = Self::wave(k, axis);
                let d = -f * f.mul_add(q[axis], phase).sin();
                let others: f64 = (0..3)
                    .filter(|&a| a != axis)
                    .map(|a| c[a][k as usize])
                    .product();
                *ga += w * d * others;
            }
        }
        DVec3::from_array(g) * (0.5 / self.norm())
    }

    fn value_range(&self) -> [f64; 2] {
        [0.0, 1.0]
    }
}

/// The phantoms by name.
#[derive(Debug, Clone, PartialEq)]
pub enum Phantom {
    Octaves(Octaves),
    MarschnerLobb(MarschnerLobb),
    SheppLogan(SheppLogan),
    Box(HomogeneousBox),
    Sphere(Sphere),
    Gaussian(GaussianBlob),
}

/// Names accepted in `phantom:NAME`.
pub const NAMES: [&str; 6] = [
    "marschner-lobb",
    "shepp-logan",
    "box",
    "sphere",
    "gaussian",
    "octaves",
];

impl Phantom {
    /// The phantom of a name in [`NAMES`], with its standard parameters.
    #[must_use]
    pub fn by_name(name: &str) -> Option<Self> {
        Some(match name {
            "marschner-lobb" | "ml" => Self::MarschnerLobb(MarschnerLobb::default()),
            "shepp-logan" => Self::SheppLogan(SheppLogan::default()),
            "box" => Self::Box(HomogeneousBox { half: 0.5 }),
            "sphere" => Self::Sphere(Sphere { radius: 0.75 }),
            "octaves" => Self::Octaves(Octaves { octaves: 12 }),
            "gaussian" => Self::Gaussian(GaussianBlob {
                amplitude: 1.0,
                centre: DVec3::ZERO,
                sigma: 0.25,
            }),
            _ => return None,
        })
    }

    #[must_use]
    pub fn field(&self) -> &dyn Field {
        match self {
            Self::MarschnerLobb(f) => f,
            Self::SheppLogan(f) => f,
            Self::Box(f) => f,
            Self::Sphere(f) => f,
            Self::Gaussian(f) => f,
            Self::Octaves(f) => f,
        }
    }

    /// Sample onto a grid (see the module docs for node positions and quantization).
    #[must_use]
    pub fn sample(&self, name: &str, dims: Dims, ty: VoxelType) -> Volume {
        let [nx, ny, nz] = dims;
        // One z-slab at a time, in parallel, through the same block evaluation chunked writers use.
        let slab = |z: usize| self.block(dims, ty, [0, 0, z], [nx, ny, 1]);
        fn collect<T: Send>(
            nz: usize,
            slab: impl Fn(usize) -> Vec<f64> + Sync,
            cast: fn(f64) -> T,
        ) -> Vec<T> {
            (0..nz)
                .into_par_iter()
                .flat_map_iter(|z| slab(z).into_iter().map(cast))
                .collect()
        }
        let data = match ty {
            VoxelType::F32 => VoxelData::F32(collect(nz, slab, |v| v as f32)),
            VoxelType::U8 => VoxelData::U8(collect(nz, slab, |v| v as u8)),
            VoxelType::U16 => VoxelData::U16(collect(nz, slab, |v| v as u16)),
            VoxelType::I16 => VoxelData::I16(collect(nz, slab, |v| v as i16)),
        };
        Volume::new(name, dims, data, self.value_map(ty), Self::placement(dims))
    }

    /// The stored values of the block `origin + shape` (x, y, z) of a `dims` grid, x fastest, as
    /// [`Self::sample`] stores them (integer types: exact integers in f64).
    #[must_use]
    pub fn block(
        &self,
        dims: Dims,
        ty: VoxelType,
        origin: [usize; 3],
        shape: [usize; 3],
    ) -> Vec<f64> {
        let coord = |i: usize, n: usize| {
            if n > 1 {
                -1.0 + 2.0 * i as f64 / (n - 1) as f64
            } else {
                0.0
            }
        };
        let axis = |a: usize| -> Vec<f64> {
            (0..shape[a])
                .map(|i| coord(origin[a] + i, dims[a]))
                .collect()
        };
        let (xs, ys, zs) = (axis(0), axis(1), axis(2));
        let mut out = Vec::with_capacity(shape.iter().product());
        if let Self::Octaves(o) = self {
            let tables = |a: usize, cs: &[f64]| -> Vec<Vec<f64>> {
                cs.iter().map(|&c| o.cosines(a, c)).collect()
            };
            let (tx, ty_, tz) = (tables(0, &xs), tables(1, &ys), tables(2, &zs));
            let r2 = Octaves::RADIUS * Octaves::RADIUS;
            for (k, &z) in zs.iter().enumerate() {
                for (j, &y) in ys.iter().enumerate() {
                    for (i, &x) in xs.iter().enumerate() {
                        let p = DVec3::new(x, y, z);
                        let v = if p.length_squared() > r2 {
                            0.0
                        } else {
                            o.combine(&tx[i], &ty_[j], &tz[k])
                        };
                        out.push(self.quantize(v, ty));
                    }
                }
            }
            return out;
        }
        let field = self.field();
        for &z in &zs {
            for &y in &ys {
                for &x in &xs {
                    out.push(self.quantize(field.value(DVec3::new(x, y, z)), ty));
                }
            }
        }
        out
    }

    /// A field value as stored in type `ty`: f32 as is, integer types quantized over the range.
    fn quantize(&self, v: f64, ty: VoxelType) -> f64 {
        let Some(max) = Self::quantum(ty) else {
            return v;
        };
        let [lo, hi] = self.field().value_range();
        let scale = if hi > lo { max / (hi - lo) } else { 0.0 };
        ((v - lo) * scale).round().clamp(0.0, max)
    }

    /// The largest stored value of an integer type (the quantization's top).
    fn quantum(ty: VoxelType) -> Option<f64> {
        match ty {
            VoxelType::F32 => None,
            VoxelType::U8 => Some(255.0),
            VoxelType::U16 => Some(65535.0),
            VoxelType::I16 => Some(32767.0),
        }
    }

    /// The stored value of voxel (x, y, z) of a `dims` grid of type `ty`, as [`Self::sample`]
    /// stores it.
    #[must_use]
    pub fn stored(&self, x: usize, y: usize, z: usize, dims: Dims, ty: VoxelType) -> f64 {
        self.block(dims, ty, [x, y, z], [1, 1, 1])[0]
    }

    /// The map from stored values of type `ty` back to phantom units.
    #[must_use]
    pub fn value_map(&self, ty: VoxelType) -> ValueMap {
        let Some(max) = Self::quantum(ty) else {
            return ValueMap::IDENTITY;
        };
        let [lo, hi] = self.field().value_range();
        ValueMap {
            slope: if hi > lo { (hi - lo) / max } else { 1.0 },
            intercept: lo,
        }
    }

    /// Where a `dims` grid sits: its first and last nodes on the faces of [−1, 1]³.
    #[must_use]
    pub fn placement(dims: Dims) -> Placement {
        let step = |n: usize| if n > 1 { 2.0 / (n - 1) as f64 } else { 2.0 };
        let first = |n: usize| if n > 1 { -1.0 } else { 0.0 };
        Placement {
            spacing: DVec3::new(step(dims[0]), step(dims[1]), step(dims[2])),
            origin: DVec3::new(first(dims[0]), first(dims[1]), first(dims[2])),
            axes: DMat3::IDENTITY,
            unit: SpacingUnit::Phantom,
            patient: crate::volume::PatientFrame::Unknown,
        }
    }
}

/// Largest phantom side accepted in an address.
pub const MAX_SIDE: usize = 2048;

/// A parsed phantom address: which field, its grid and the stored type.
#[derive(Debug, Clone)]
pub struct PhantomSpec {
    pub phantom: Phantom,
    pub dims: [usize; 3],
    pub ty: VoxelType,
}

impl PhantomSpec {
    /// A bound on the bytes in memory at the peak of sampling: the stored voxels twice (the
    /// parallel collection's pieces and the buffer they are joined into, at worst) and one
    /// z-slab of f64 values per thread.
    #[must_use]
    pub fn peak_bytes(&self) -> u128 {
        let voxels = self.dims.iter().map(|&n| n as u128).product::<u128>();
        let slab = (self.dims[0] * self.dims[1]) as u128 * 8;
        2 * voxels * self.ty.size() as u128 + rayon::current_num_threads() as u128 * slab
    }

    /// Sample the field.
    #[must_use]
    pub fn sample(&self, name: &str) -> Volume {
        self.phantom.sample(name, self.dims, self.ty)
    }
}

/// Parse `NAME[:SIZE[:TYPE]]` (the part after `phantom:`) without sampling it.
pub fn parse_spec(spec: &str) -> Result<PhantomSpec, String> {
    parse_spec_up_to(spec, MAX_SIDE)
}

/// [`parse_spec`] with sides up to `max_side` (phantoms written chunk by chunk are not held in
/// memory and may be larger).
pub fn parse_spec_up_to(spec: &str, max_side: usize) -> Result<PhantomSpec, String> {
    let mut parts = spec.split(':');
    let name = parts.next().unwrap_or_default();
    let phantom = Phantom::by_name(name)
        .ok_or_else(|| format!("unknown phantom '{name}' (known: {})", NAMES.join(", ")))?;
    let dims = match parts.next() {
        None | Some("") => [64; 3],
        Some(s) => {
            let nums: Vec<usize> = s
                .split('x')
                .map(str::parse)
                .collect::<Result<_, _>>()
                .map_err(|_| format!("phantom size '{s}' is not N or NXxNYxNZ"))?;
            let dims = match nums.as_slice() {
                [n] => [*n; 3],
                [x, y, z] => [*x, *y, *z],
                _ => return Err(format!("phantom size '{s}' is not N or NXxNYxNZ")),
            };
            if dims.iter().any(|&n| n == 0 || n > max_side) {
                return Err(format!(
                    "phantom size '{s}': each side must be 1…{max_side}"
                ));
            }
            dims
        }
    };
    let ty = match parts.next() {
        None | Some("") => VoxelType::F32,
        Some(t) => VoxelType::parse(t)
            .ok_or_else(|| format!("phantom type '{t}' is not u8, u16, i16 or f32"))?,
    };
    if let Some(extra) = parts.next() {
        return Err(format!("unexpected ':{extra}' in phantom address"));
    }
    Ok(PhantomSpec { phantom, dims, ty })
}

/// Parse `NAME[:SIZE[:TYPE]]` (the part after `phantom:`) and sample it, within the default
/// memory limit (`voxview::volume::io::load` applies the caller's).
pub fn from_spec(spec: &str) -> Result<Volume, String> {
    let p = parse_spec(spec)?;
    if p.peak_bytes() > u128::from(super::DEFAULT_MAX_BYTES) {
        return Err(format!(
            "phantom of {:?} voxels needs {} bytes, more than the limit of {} bytes",
            p.dims,
            p.peak_bytes(),
            super::DEFAULT_MAX_BYTES
        ));
    }
    Ok(p.sample(&format!("phantom:{spec}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of the value agree with the analytic gradient.
    fn check_gradient(f: &dyn Field, points: &[DVec3], tol: f64) {
        let h = 1e-5;
        for &p in points {
            let g = f.gradient(p);
            let fd = DVec3::new(
                f.value(p + DVec3::X * h) - f.value(p - DVec3::X * h),
                f.value(p + DVec3::Y * h) - f.value(p - DVec3::Y * h),
                f.value(p + DVec3::Z * h) - f.value(p - DVec3::Z * h),
            ) / (2.0 * h);
            assert!(
                (g - fd).length() <= tol * (1.0 + fd.length()),
                "at {p}: {g} vs {fd}"
            );
        }
    }

    fn points() -> Vec<DVec3> {
        let mut v = vec![DVec3::new(0.0, 0.0, 0.3), DVec3::new(1e-9, 0.0, -0.2)];
        let mut s = 12345u64;
        for _ in 0..200 {
            let mut r = || {
                s = s
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                ((s >> 11) as f64 / (1u64 << 53) as f64).mul_add(2.0, -1.0)
            };
            v.push(DVec3::new(r(), r(), r()));
        }
        v
    }

    #[test]
    fn marschner_lobb_gradient_matches_finite_differences() {
        check_gradient(&MarschnerLobb::default(), &points(), 1e-6);
    }

    #[test]
    fn octaves_gradient_matches_finite_differences_inside_the_ball() {
        let inside: Vec<DVec3> = points().into_iter().filter(|p| p.length() < 0.89).collect();
        assert!(inside.len() > 50);
        check_gradient(&Octaves { octaves: 6 }, &inside, 1e-6);
        let f = Octaves { octaves: 12 };
        assert!(inside.iter().all(|&p| (0.0..=1.0).contains(&f.value(p))));
        assert_eq!(f.value(DVec3::splat(0.6)), 0.0);
    }

    #[test]
    fn gaussian_gradient_matches_finite_differences() {
        let g = GaussianBlob {
            amplitude: 2.0,
            centre: DVec3::new(0.1, -0.2, 0.05),
            sigma: 0.3,
        };
        check_gradient(&g, &points(), 1e-6);
    }

    #[test]
    fn marschner_lobb_known_values() {
        let ml = MarschnerLobb::default();
        // At the origin: ρ_r(0) = cos(2π·6) = 1, so ρ = (1 + 2α) / (2(1+α)) = 0.6.
        assert!((ml.value(DVec3::ZERO) - 0.6).abs() < 1e-12);
        // At z = 1 on the axis: (1 − 1 + 2α)/(2(1+α)) = 0.2.
        assert!((ml.value(DVec3::Z) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn shepp_logan_regions() {
        let sl = SheppLogan::default();
        assert!(
            (sl.value(DVec3::new(0.0, 0.0, 0.0)) - 0.2).abs() < 1e-12,
            "brain"
        );
        assert!(
            (sl.value(DVec3::new(0.0, 0.9, 0.0)) - 1.0).abs() < 1e-12,
            "skull"
        );
        assert_eq!(sl.value(DVec3::new(0.95, 0.95, 0.0)), 0.0, "outside");
        assert!(
            sl.value(DVec3::new(0.22, 0.0, 0.0)).abs() < 1e-12,
            "ventricle"
        );
    }

    #[test]
    fn ellipsoid_chord_is_exact_for_a_sphere() {
        let e = Ellipsoid {
            density: 1.0,
            centre: DVec3::ZERO,
            semi_axes: DVec3::splat(0.5),
            frame_from_world: DMat3::IDENTITY,
        };
        // Line at distance b = 0.3 from the centre: chord 2√(R² − b²) = 0.8.
        let c = e.chord(DVec3::new(-2.0, 0.3, 0.0), DVec3::X, 0.0, 10.0);
        assert!((c - 0.8).abs() < 1e-12);
        assert_eq!(
            e.chord(DVec3::new(-2.0, 0.6, 0.0), DVec3::X, 0.0, 10.0),
            0.0
        );
    }

    #[test]
    fn sampling_places_nodes_on_the_cube() {
        let v = from_spec("gaussian:5").expect("spec");
        assert_eq!(v.dims(), [5, 5, 5]);
        assert!((v.spacing().x - 0.5).abs() < 1e-12);
        assert!((v.value(2, 2, 2) - 1.0).abs() < 1e-6);
        let w = v
            .world_from_voxel()
            .transform_point3(DVec3::new(4.0, 0.0, 2.0));
        assert!((w - DVec3::new(1.0, -1.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn quantized_phantom_maps_back_to_phantom_units() {
        let v = from_spec("marschner-lobb:17:u16").expect("spec");
        let f = MarschnerLobb::default();
        let exact = f.value(DVec3::new(-1.0 + 2.0 * 3.0 / 16.0, 0.25, 1.0));
        assert!((v.value(3, 10, 16) - exact).abs() <= 0.5 / 65535.0 + 1e-12);
    }

    #[test]
    fn bad_specs_are_errors() {
        for s in [
            "nope",
            "box:0",
            "box:3x3",
            "box:abc",
            "box:8:u32",
            "box:8:f32:x",
            "box:99999",
        ] {
            assert!(from_spec(s).is_err(), "{s}");
        }
    }
}
