//! The f64 CPU reference renderer. It follows the rules of [`crate::render`] exactly, with no
//! GPU: the same camera, classification, iso layers, shading and compositing. It samples either a
//! phantom's analytic field (exact values and gradients) or a volume trilinearly, at any step,
//! in parallel over pixels. Pre-integrated segments it integrates exactly
//! (`crate::transfer::preintegrate::segment`), where the GPU looks them up in a table.

use glam::DVec3;
use rayon::prelude::*;

use crate::camera::{OrbitCamera, Ray};
use crate::render::{
    BlendMode, BoxGeometry, Gradients, ISO_REFINEMENTS, MIN_GRADIENT, REFINE_BELOW_ALPHA,
    REFINE_OPACITY, REFINE_STEPS, RenderSettings, SampleAt, Span, TERMINATION_ALPHA, jitter,
    ray_span, sample_offset, sample_t, segments,
};
use crate::skipping::StepGrid;
use crate::transfer::preintegrate::{breakpoints, segment};
use crate::transfer::segment_opacity;
use crate::volume::Volume;
use crate::volume::phantom::Field;

/// Where the reference gets values and gradients. Points are in render space.
pub trait Sampler: Sync {
    /// Value in data units.
    fn value(&self, p: DVec3) -> f64;
    /// Gradient in data units per world unit; `h` is the central-difference step in world units
    /// per axis (samplers with an exact gradient ignore it).
    fn gradient(&self, p: DVec3, h: DVec3) -> DVec3;
    /// The voxels sampled, if any: adaptive sampling's cells bound them (an analytic sampler
    /// has none and samples with fixed steps).
    fn volume(&self) -> Option<&Volume> {
        None
    }
}

/// Trilinear interpolation of a volume's voxels, clamped at the edges like a texture sampler.
pub struct Trilinear<'a> {
    volume: &'a Volume,
    geometry: BoxGeometry,
}

impl<'a> Trilinear<'a> {
    #[must_use]
    pub fn new(volume: &'a Volume) -> Self {
        Self {
            volume,
            geometry: BoxGeometry::of(volume),
        }
    }

    fn at(&self, x: usize, y: usize, z: usize) -> f64 {
        self.volume.value(x, y, z)
    }
}

impl Sampler for Trilinear<'_> {
    fn value(&self, p: DVec3) -> f64 {
        interpolate(
            &self.geometry,
            p,
            |x, y, z| self.at(x, y, z),
            |a, b, t| a + (b - a) * t,
        )
    }

    fn gradient(&self, p: DVec3, h: DVec3) -> DVec3 {
        central_difference(self, p, h)
    }

    fn volume(&self) -> Option<&Volume> {
        Some(self.volume)
    }
}

/// Trilinear interpolation at a render-space point of values at the voxel centres of
/// `geometry`, clamped at the edges like a texture sampler: the volume's values, or the
/// precomputed gradients.
fn interpolate<T: Copy>(
    geometry: &BoxGeometry,
    p: DVec3,
    at: impl Fn(usize, usize, usize) -> T,
    lerp: impl Fn(T, T, f64) -> T,
) -> T {
    let [nx, ny, nz] = geometry.dims;
    let max = DVec3::new((nx - 1) as f64, (ny - 1) as f64, (nz - 1) as f64);
    let v = geometry.voxel_from_render(p).clamp(DVec3::ZERO, max);
    let base = v.floor();
    let f = v - base;
    let (x0, y0, z0) = (base.x as usize, base.y as usize, base.z as usize);
    let (x1, y1, z1) = (
        (x0 + 1).min(nx - 1),
        (y0 + 1).min(ny - 1),
        (z0 + 1).min(nz - 1),
    );
    let c00 = lerp(at(x0, y0, z0), at(x1, y0, z0), f.x);
    let c10 = lerp(at(x0, y1, z0), at(x1, y1, z0), f.x);
    let c01 = lerp(at(x0, y0, z1), at(x1, y0, z1), f.x);
    let c11 = lerp(at(x0, y1, z1), at(x1, y1, z1), f.x);
    lerp(lerp(c00, c10, f.y), lerp(c01, c11, f.y), f.z)
}

/// Central differences (f(p + h) − f(p − h)) / 2h per axis.
pub fn central_difference(s: &(impl Sampler + ?Sized), p: DVec3, h: DVec3) -> DVec3 {
    let d = |e: DVec3| s.value(p + e) - s.value(p - e);
    DVec3::new(
        d(DVec3::X * h.x) / (2.0 * h.x),
        d(DVec3::Y * h.y) / (2.0 * h.y),
        d(DVec3::Z * h.z) / (2.0 * h.z),
    )
}

/// A phantom's analytic field. Render space is phantom space when the phantom was sampled with
/// its nodes on the cube's faces (see `volume::phantom`), so points pass straight through.
pub struct Analytic<'a> {
    pub field: &'a dyn Field,
    /// Use the analytic gradient (true) or central differences of the exact field (false).
    pub exact_gradient: bool,
}

impl Sampler for Analytic<'_> {
    fn value(&self, p: DVec3) -> f64 {
        self.field.value(p)
    }

    fn gradient(&self, p: DVec3, h: DVec3) -> DVec3 {
        if self.exact_gradient {
            self.field.gradient(p)
        } else {
            central_difference(self, p, h)
        }
    }
}

/// Gradients at the voxel centres, interpolated trilinearly between them (clamped at the edges
/// like the volume): what [`Gradients::Precomputed`] shades with, the GPU's gradient texture in
/// f64.
pub struct GradientGrid {
    geometry: BoxGeometry,
    g: Vec<DVec3>,
}

impl GradientGrid {
    /// The sampler's gradient (central differences of step `h`, or exact) at every voxel centre.
    #[must_use]
    pub fn build(sampler: &dyn Sampler, geometry: &BoxGeometry, h: DVec3) -> Self {
        let [nx, ny, nz] = geometry.dims;
        let g = (0..nx * ny * nz)
            .into_par_iter()
            .map(|i| {
                let (x, y, z) = (i % nx, i / nx % ny, i / (nx * ny));
                let c = (DVec3::new(x as f64, y as f64, z as f64) + 0.5) * geometry.spacing
                    - geometry.half;
                sampler.gradient(c, h)
            })
            .collect();
        Self {
            geometry: *geometry,
            g,
        }
    }

    /// The interpolated gradient at a render-space point.
    #[must_use]
    pub fn at(&self, p: DVec3) -> DVec3 {
        let [nx, ny, _] = self.geometry.dims;
        interpolate(
            &self.geometry,
            p,
            |x, y, z| self.g[x + nx * (y + ny * z)],
            DVec3::lerp,
        )
    }
}

/// The gradient grid a scene's settings shade with, if they ask for precomputed gradients.
fn gradient_grid(sampler: &dyn Sampler, scene: &Scene<'_>) -> Option<GradientGrid> {
    let sh = &scene.settings.shading;
    (scene.settings.needs_gradients() && sh.gradients == Gradients::Precomputed).then(|| {
        GradientGrid::build(
            sampler,
            &scene.geometry,
            scene.geometry.spacing * sh.gradient_step,
        )
    })
}

/// The iso crossing of `value` between (ta, va) and (tb, vb), which lie on opposite sides of
/// `iso`: [`ISO_REFINEMENTS`] Illinois (modified regula falsi) steps, the GPU's rule in f64.
pub fn refine_iso(
    value: impl Fn(f64) -> f64,
    iso: f64,
    (ta, va): (f64, f64),
    (tb, vb): (f64, f64),
) -> f64 {
    let below = va < iso;
    let (mut a, mut b, mut fa, mut fb) = (ta, tb, va - iso, vb - iso);
    let (mut m, mut kept) = (0.5 * (a + b), 0);
    for _ in 0..ISO_REFINEMENTS {
        let w = (-fa / (fb - fa)).clamp(0.0, 1.0);
        m = a + w * (b - a);
        let f = value(m) - iso;
        if (f < 0.0) == below {
            (a, fa) = (m, f);
            if kept == 1 {
                fb *= 0.5;
            }
            kept = 1;
        } else {
            (b, fb) = (m, f);
            if kept == -1 {
                fa *= 0.5;
            }
            kept = -1;
        }
    }
    m
}

/// An image in linear RGBA, f64, row-major from the top-left.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f64; 4]>,
}

impl Image {
    /// 8-bit RGBA (colour clamped to [0, 1], rounded), as written to PNG.
    #[must_use]
    pub fn to_rgba8(&self) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8))
            .collect()
    }
}

/// What the reference needs to know about the volume besides the sampler.
#[derive(Debug, Clone, Copy)]
pub struct Scene<'a> {
    pub geometry: BoxGeometry,
    /// The volume's value range (data units): the domain of normalized values.
    pub range: [f64; 2],
    pub settings: &'a RenderSettings,
    pub camera: &'a OrbitCamera,
}

/// Render a `width × height` image.
#[must_use]
pub fn render(sampler: &dyn Sampler, scene: &Scene<'_>, width: u32, height: u32) -> Image {
    render_with_progress(sampler, scene, width, height, &|_| {})
}

/// [`render`], calling `progress(pixels done)` as rows finish (from the worker threads).
#[must_use]
pub fn render_with_progress(
    sampler: &dyn Sampler,
    scene: &Scene<'_>,
    width: u32,
    height: u32,
    progress: &(dyn Fn(u64) + Sync),
) -> Image {
    let never = std::sync::atomic::AtomicBool::new(false);
    render_cancellable(sampler, scene, width, height, progress, &never)
        .expect("a rendering nobody cancels finishes")
}

/// [`render_with_progress`] that stops early once `cancel` is set (the pixels not yet begun
/// are skipped), returning `None` then.
#[must_use]
pub fn render_cancellable(
    sampler: &dyn Sampler,
    scene: &Scene<'_>,
    width: u32,
    height: u32,
    progress: &(dyn Fn(u64) + Sync),
    cancel: &std::sync::atomic::AtomicBool,
) -> Option<Image> {
    use std::sync::atomic::Ordering;
    let done = std::sync::atomic::AtomicU64::new(0);
    let frame = scene.camera.frame(scene.geometry.radius(), width, height);
    let grid = gradient_grid(sampler, scene);
    let prepared = Prepared::new(sampler, scene, grid.as_ref());
    let pixels = (0..width * height)
        .into_par_iter()
        .map(|i| {
            if cancel.load(Ordering::Relaxed) {
                return [0.0; 4];
            }
            let (x, y) = (i % width, i / width);
            let ray = frame.ray(f64::from(x) + 0.5, f64::from(y) + 0.5, width, height);
            let s = scene.settings;
            let offset = sample_offset(s.sample_at, s.jitter.then(|| jitter(x, y)));
            let px = trace_ray(sampler, scene, &ray, offset, &prepared);
            if x + 1 == width {
                let n = u64::from(width);
                progress(done.fetch_add(n, Ordering::Relaxed) + n);
            }
            px
        })
        .collect();
    (!cancel.load(Ordering::Relaxed)).then_some(Image {
        width,
        height,
        pixels,
    })
}

/// Integrate one ray; returns premultiplied RGB over the background, and the opacity. `offset`
/// places each sample in its segment ([`sample_offset`]: 0 or 0.5 without jitter).
/// With precomputed gradients it builds their grid first; [`trace_with`] takes one.
#[must_use]
pub fn trace(sampler: &dyn Sampler, scene: &Scene<'_>, ray: &Ray, offset: f64) -> [f64; 4] {
    let grid = gradient_grid(sampler, scene);
    trace_with(sampler, scene, ray, offset, grid.as_ref())
}

/// [`trace`] with the gradient grid of precomputed gradients (`None`: central differences at
/// each sample).
#[must_use]
pub fn trace_with(
    sampler: &dyn Sampler,
    scene: &Scene<'_>,
    ray: &Ray,
    offset: f64,
    grid: Option<&GradientGrid>,
) -> [f64; 4] {
    let prepared = Prepared::new(sampler, scene, grid);
    trace_ray(sampler, scene, ray, offset, &prepared)
}

/// What a render computes once for all its rays.
struct Prepared<'g> {
    /// Precomputed gradients, when shading asks for them.
    grid: Option<&'g GradientGrid>,
    /// Where the classification bends, for pre-integrated segments (none otherwise).
    bends: Vec<f64>,
    /// Adaptive sampling's segment lengths, when they apply and the sampler has voxels.
    steps: Option<StepGrid>,
}

impl<'g> Prepared<'g> {
    fn new(sampler: &dyn Sampler, scene: &Scene<'_>, grid: Option<&'g GradientGrid>) -> Self {
        let s = scene.settings;
        let bends = if s.pre_integrated() {
            breakpoints(&s.classification, scene.range)
        } else {
            Vec::new()
        };
        let steps = if s.adaptive() {
            sampler.volume().map(|v| StepGrid::of_volume(v, s))
        } else {
            None
        };
        Self { grid, bends, steps }
    }
}

/// [`trace_with`] with the classification's bends from [`pre_bends`].
fn trace_ray(
    sampler: &dyn Sampler,
    scene: &Scene<'_>,
    ray: &Ray,
    offset: f64,
    prepared: &Prepared<'_>,
) -> [f64; 4] {
    let grid = prepared.grid;
    let bends = &prepared.bends[..];
    let s = scene.settings;
    let bg = s.background;
    let geo = &scene.geometry;
    let Some(Span {
        t0,
        t1,
        entry_plane,
    }) = ray_span(geo, &s.crop, &s.clip, ray.origin, ray.dir)
    else {
        return [bg[0], bg[1], bg[2], 0.0];
    };
    let (n, dt) = segments(t0, t1, s.step * geo.voxel(), s.max_steps);
    let sample_t = |i: u32| sample_t(s.sample_at, t0, t1, dt, i, offset);
    let seg_len = |i: u32| {
        let a = t0 + f64::from(i) * dt;
        (a + dt).min(t1) - a
    };
    let at = |t: f64| ray.origin + ray.dir * t;
    let range = scene.range;
    let span = (range[1] - range[0]).max(f64::MIN_POSITIVE);
    match s.blend {
        BlendMode::Composite => {}
        mode => {
            let mut acc = match mode {
                BlendMode::Maximum => f64::NEG_INFINITY,
                BlendMode::Minimum => f64::INFINITY,
                _ => 0.0,
            };
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for i in 0..n {
                let v = sampler.value(at(sample_t(i)));
                (lo, hi) = (lo.min(v), hi.max(v));
                acc = match mode {
                    BlendMode::Maximum => acc.max(v),
                    BlendMode::Minimum => acc.min(v),
                    _ => acc + v * seg_len(i),
                };
            }
            if mode == BlendMode::Average {
                // Within its samples, as on the GPU (rounding must not leave the value range).
                acc = (acc / (t1 - t0)).clamp(lo, hi);
            }
            let c = s.classification.eval(acc, range);
            let a = c[3];
            return [
                c[0] * a + bg[0] * (1.0 - a),
                c[1] * a + bg[1] * (1.0 - a),
                c[2] * a + bg[2] * (1.0 - a),
                a,
            ];
        }
    }
    let voxel = geo.voxel();
    let h = geo.spacing * s.shading.gradient_step;
    // The gradient shading and gradient opacity use (data units per world unit).
    let gradient = |p: DVec3| grid.map_or_else(|| sampler.gradient(p, h), |grid| grid.at(p));
    let gradient_factor = |p: DVec3| {
        if s.gradient_opacity_on() {
            s.gradient_opacity.eval(gradient(p).length())
        } else {
            1.0
        }
    };
    // A composited sample's classification: the 2D transfer function needs the gradient.
    let classify = |v: f64, p: DVec3| {
        if s.tf2d_on() {
            s.classify(v, gradient(p).length(), range)
        } else {
            s.classification.eval(v, range)
        }
    };
    let shade = |c: [f64; 3], p: DVec3| -> [f64; 3] {
        let sh = &s.shading;
        if !sh.enabled {
            return c;
        }
        // Gradient in normalized value per voxel decides whether it can be normalized.
        let g = gradient(p);
        let g_voxel = g * geo.spacing / span;
        let (diffuse, specular) = if g_voxel.length() < MIN_GRADIENT {
            (1.0, 0.0)
        } else {
            let nrm = g.normalize();
            let cos = nrm.dot(-ray.dir).abs();
            (cos, cos.powf(sh.shininess))
        };
        c.map(|ci| ci * (sh.ambient + sh.diffuse * diffuse) + sh.specular * specular)
    };
    let mut col = [0.0f64; 3];
    let mut alpha = 0.0f64;
    let add = |rgb: [f64; 3], a: f64, col: &mut [f64; 3], alpha: &mut f64| {
        let w = (1.0 - *alpha) * a;
        for k in 0..3 {
            col[k] += w * rgb[k];
        }
        *alpha += w;
    };
    // The cap of the clip plane the ray enters through: the innermost iso layer containing the
    // entry point, then its classification, shaded with the plane's normal.
    if let (true, Some(k)) = (s.clip.cap, entry_plane) {
        let p = at(t0);
        let v = sampler.value(p);
        let (n, _) = s.clip.planes[k].unit();
        let shade_n = |c: [f64; 3]| -> [f64; 3] {
            let sh = &s.shading;
            if !sh.enabled {
                return c;
            }
            let cos = n.dot(-ray.dir).abs();
            c.map(|ci| ci * (sh.ambient + sh.diffuse * cos) + sh.specular * cos.powf(sh.shininess))
        };
        let inner = s
            .layers
            .iter()
            .filter(|l| v >= l.value)
            .max_by(|a, b| a.value.total_cmp(&b.value));
        if let Some(l) = inner {
            add(shade_n(l.color), l.opacity, &mut col, &mut alpha);
        }
        let c = classify(v, p);
        if c[3] > 0.0 {
            let a = c[3] * gradient_factor(p);
            add(shade_n([c[0], c[1], c[2]]), a, &mut col, &mut alpha);
        }
    }
    // Iso hits between the samples (tp, vp) and (t, v), nearest first.
    let iso_hits =
        |(tp, vp): (f64, f64), (t, v): (f64, f64), col: &mut [f64; 3], alpha: &mut f64| {
            let mut hits: Vec<(f64, usize)> = s
                .layers
                .iter()
                .enumerate()
                .filter(|(_, l)| (vp < l.value) != (v < l.value))
                .map(|(k, l)| {
                    let th = refine_iso(|t| sampler.value(at(t)), l.value, (tp, vp), (t, v));
                    (th, k)
                })
                .collect();
            hits.sort_by(|x, y| x.0.total_cmp(&y.0));
            for (th, k) in hits {
                let l = &s.layers[k];
                let rgb = shade(l.color, at(th));
                add(rgb, l.opacity, col, alpha);
            }
        };
    if s.pre_integrated() {
        // Segments between consecutive samples at their ends, each integrated exactly.
        let (mut ta, mut va) = (t0, sampler.value(at(t0)));
        for i in 0..n {
            let tb = if i + 1 == n {
                t1
            } else {
                t0 + f64::from(i + 1) * dt
            };
            let vb = sampler.value(at(tb));
            iso_hits((ta, va), (tb, vb), &mut col, &mut alpha);
            let e = segment(&s.classification, range, bends, va, vb, (tb - ta) / voxel);
            if e[3] > 0.0 {
                let m = at(0.5 * (ta + tb));
                let rgb = shade([e[0], e[1], e[2]].map(|c| c / e[3]), m);
                add(rgb, e[3] * gradient_factor(m), &mut col, &mut alpha);
            }
            if s.early_termination && alpha >= TERMINATION_ALPHA {
                break;
            }
            (ta, va) = (tb, vb);
        }
        return [
            col[0] + (1.0 - alpha) * bg[0],
            col[1] + (1.0 - alpha) * bg[1],
            col[2] + (1.0 - alpha) * bg[2],
            alpha,
        ];
    }
    // Midpoint samples leave half a segment at each end: the entry and exit values close them.
    let ends = s.sample_at == SampleAt::Mid && !s.layers.is_empty();
    let mut prev: Option<(f64, f64)> = ends.then(|| (t0, sampler.value(at(t0))));
    let mut terminated = false;
    let mut i = 0u32;
    while i < n {
        // Adaptive (src/render.rs): m aligned steps, or a leap out of an empty cell; one step
        // is the fixed rule's segment.
        let (m, leap) = prepared.steps.as_ref().map_or((1, None), |g| {
            g.segment(geo, ray.origin, ray.dir, t0, dt, n, i, offset)
        });
        let (t, len) = if m == 1 {
            (sample_t(i), seg_len(i))
        } else {
            // Midpoint samples (adaptive segments take no other).
            let a = t0 + f64::from(i) * dt;
            let len = (a + f64::from(m) * dt).min(t1) - a;
            (a + offset * len, len)
        };
        let p = at(t);
        let v = sampler.value(p);
        if let Some(pv) = prev {
            iso_hits(pv, (t, v), &mut col, &mut alpha);
        }
        prev = Some((t, v));
        if let Some(next) = leap {
            // Out of an empty cell: the samples leapt lie in it and are transparent; iso
            // layers keep one-step brackets (the leap's last sample is taken).
            let last = next.min(n) - 1;
            if last > i && !s.layers.is_empty() {
                let tl = sample_t(last);
                prev = Some((tl, sampler.value(at(tl))));
            }
            i = next;
            continue;
        }
        let c = classify(v, p);
        if s.refined() {
            // Refined (src/render.rs `Sampling::Refined`): sub-segments where this segment's
            // or the next one's sample has an opacity over one step above the threshold (what
            // is composited: the classification's times any gradient-opacity factor), until
            // the ray is nearly opaque.
            let here = segment_opacity(c[3], s.step) * gradient_factor(p);
            let next = if i + 1 < n {
                let pn = at(sample_t(i + 1));
                let cn = classify(sampler.value(pn), pn);
                segment_opacity(cn[3], s.step) * gradient_factor(pn)
            } else {
                0.0
            };
            if here.max(next) > REFINE_OPACITY && alpha < REFINE_BELOW_ALPHA {
                // Sub-segment q sampled at (q + u) / K of the segment; the one holding the
                // segment's sample (its offset) at that sample.
                let a0 = t0 + f64::from(i) * dt;
                let k = f64::from(REFINE_STEPS);
                let sub = len / k;
                let s_m = ((offset * k).floor() as u32).min(REFINE_STEPS - 1);
                let u = offset * k - f64::from(s_m);
                for q in 0..REFINE_STEPS {
                    let pq = if q == s_m {
                        p
                    } else {
                        at(a0 + (f64::from(q) + u) * sub)
                    };
                    let cq = classify(sampler.value(pq), pq);
                    if cq[3] > 0.0 {
                        let rgb = shade([cq[0], cq[1], cq[2]], pq);
                        let a = segment_opacity(cq[3], sub / voxel) * gradient_factor(pq);
                        add(rgb, a, &mut col, &mut alpha);
                    }
                    if s.early_termination && alpha >= TERMINATION_ALPHA {
                        terminated = true;
                        break;
                    }
                }
                if terminated {
                    break;
                }
                i += 1;
                continue;
            }
        }
        i += m;
        if c[3] > 0.0 {
            let a = segment_opacity(c[3], len / voxel) * gradient_factor(p);
            let rgb = shade([c[0], c[1], c[2]], p);
            add(rgb, a, &mut col, &mut alpha);
        }
        if s.early_termination && alpha >= TERMINATION_ALPHA {
            terminated = true;
            break;
        }
    }
    if let (true, false, Some(pv)) = (ends, terminated, prev) {
        iso_hits(pv, (t1, sampler.value(at(t1))), &mut col, &mut alpha);
    }
    [
        col[0] + (1.0 - alpha) * bg[0],
        col[1] + (1.0 - alpha) * bg[1],
        col[2] + (1.0 - alpha) * bg[2],
        alpha,
    ]
}
