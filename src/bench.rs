//! `voxview bench`: run time against error for every method and step, with the f64 CPU reference
//! as ground truth; CSV, a Markdown table, and a PNG plot of time against error per method.
//! Every method runs as it ships: empty-space skipping on, early termination as the preset says.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use crate::camera::OrbitCamera;
use crate::cpu::{self, Scene, Trilinear};
use crate::gpu::GpuContext;
use crate::gpu::scene::{RenderRequest, VolumeScene};
use crate::method::{Method, MethodOptions};
use crate::metrics::{self, Metrics};
use crate::render::{
    BoxGeometry, Gradients, Integration, RenderSettings, SampleAt, Sampling, ray_span, segments,
};
use crate::skipping::StepGrid;
use crate::volume::Volume;

/// One measurement.
#[derive(Debug, Clone)]
pub struct Row {
    pub volume: String,
    pub method: Method,
    pub sample_at: SampleAt,
    pub integration: Integration,
    pub sampling: Sampling,
    pub gradients: Gradients,
    /// Whether the configuration shades (its gradients matter only then).
    pub shaded: bool,
    /// Step in voxels.
    pub step: f64,
    /// The median of the timed rounds ([`run`]).
    pub median_ms: f64,
    pub samples: u64,
    pub error: Metrics,
}

impl Row {
    /// Where the samples are: `start` or `mid` (post-classified), `ends` (pre-integrated
    /// segments sample their ends).
    #[must_use]
    pub fn samples_at(&self) -> &'static str {
        match self.integration {
            Integration::Post => self.sample_at.name(),
            Integration::Pre => "ends",
        }
    }

    /// The configuration in words: method, samples, gradients, sampling and step.
    #[must_use]
    pub fn configuration(&self) -> String {
        format!(
            "{} {} {}{} step {}",
            self.method.name(),
            self.samples_at(),
            self.gradients.name(),
            sampling_suffix(self.sampling),
            self.step
        )
    }

    #[must_use]
    pub fn samples_per_second(&self) -> f64 {
        self.samples as f64 / (self.median_ms * 1e-3)
    }
}

/// What to run for one volume.
pub struct Job<'a> {
    pub name: &'a str,
    pub volume: &'a Volume,
    pub settings: &'a RenderSettings,
    pub camera: &'a OrbitCamera,
}

/// Samples along every pixel's ray at this step (the ray caster's count; the slicing methods take
/// about as many, one per slice a ray crosses).
#[must_use]
pub fn sample_count(
    geo: &BoxGeometry,
    cam: &OrbitCamera,
    s: &RenderSettings,
    size: (u32, u32),
) -> u64 {
    count_segments(geo, cam, s, size, None)
}

/// [`sample_count`], with adaptive segments counted as the ray caster takes them: one sample a
/// segment, its multipliers from the volume (segments leapt out of empty cells count one each,
/// as [`sample_count`] counts the segments skipping leaps over).
#[must_use]
pub fn sample_count_of(
    volume: &Volume,
    geo: &BoxGeometry,
    cam: &OrbitCamera,
    s: &RenderSettings,
    size: (u32, u32),
) -> u64 {
    let steps = s.adaptive().then(|| StepGrid::of_volume(volume, s));
    count_segments(geo, cam, s, size, steps.as_ref())
}

fn count_segments(
    geo: &BoxGeometry,
    cam: &OrbitCamera,
    s: &RenderSettings,
    (w, h): (u32, u32),
    steps: Option<&StepGrid>,
) -> u64 {
    let frame = cam.frame(geo.radius(), w, h);
    let offset = crate::render::sample_offset(s.sample_at, None);
    let mut total = 0u64;
    for y in 0..h {
        for x in 0..w {
            let r = frame.ray(f64::from(x) + 0.5, f64::from(y) + 0.5, w, h);
            let Some(sp) = ray_span(geo, &s.crop, &s.clip, r.origin, r.dir) else {
                continue;
            };
            let (n, dt) = segments(sp.t0, sp.t1, s.step * geo.voxel(), s.max_steps);
            let Some(steps) = steps else {
                total += u64::from(n);
                continue;
            };
            let mut i = 0u32;
            while i < n {
                let (m, leap) = steps.segment(geo, r.origin, r.dir, sp.t0, dt, n, i, offset);
                // A long segment is one sample; leapt segments count one each.
                let next = leap.unwrap_or((i + m).min(n));
                total += u64::from(if leap.is_some() { next - i } else { 1 });
                i = next;
            }
        }
    }
    total
}

fn opaque(mut px: Vec<u8>) -> Vec<u8> {
    px.iter_mut().skip(3).step_by(4).for_each(|a| *a = 255);
    px
}

/// The configurations a run measures: every combination of these.
pub struct Axes<'a> {
    pub methods: &'a [Method],
    pub sample_at: &'a [SampleAt],
    /// Post-classified and/or pre-integrated segments (sample positions apply to the first).
    pub classification: &'a [Integration],
    /// Fixed, adaptive and/or refined segments (each runs only where it applies:
    /// [`RenderSettings::adaptive`], [`RenderSettings::refined`], ray casting).
    pub sampling: &'a [Sampling],
    /// Gradient sources (they matter only to shaded settings).
    pub gradients: &'a [Gradients],
    /// Shading on and/or off (each against a reference with the same shading).
    pub shading: &'a [bool],
    pub steps: &'a [f64],
}

/// One configuration of a run.
#[derive(Debug, Clone, Copy)]
struct Config {
    method: Method,
    sample_at: SampleAt,
    integration: Integration,
    sampling: Sampling,
    gradients: Gradients,
    shaded: bool,
    step: f64,
}

impl Config {
    /// The job's settings with this configuration's, without jitter.
    fn settings(&self, base: &RenderSettings) -> RenderSettings {
        let mut s = base.clone();
        s.jitter = false;
        s.step = self.step;
        s.sample_at = self.sample_at;
        s.integration = self.integration;
        s.sampling = self.sampling;
        s.shading.gradients = self.gradients;
        s.shading.enabled = self.shaded;
        s
    }

    /// Whether the renderer draws this configuration's segments: adaptive and refined ones
    /// apply to ray casting where the settings' own rule says ([`RenderSettings::adaptive`],
    /// [`RenderSettings::refined`]); elsewhere the image would be the fixed one under another
    /// name.
    fn applies(&self, base: &RenderSettings) -> bool {
        let s = self.settings(base);
        match self.sampling {
            Sampling::Fixed => true,
            Sampling::Adaptive => self.method == Method::Raycast && s.adaptive(),
            Sampling::Refined => self.method == Method::Raycast && s.refined(),
        }
    }
}

impl Axes<'_> {
    /// Every configuration that applies to `base` ([`Config::applies`]), in order: method,
    /// classification, sample position (post-classified only: pre-integrated segments sample
    /// their ends), sampling, shading, gradients (shaded only: unshaded configurations take
    /// none), then step.
    fn configs(&self, base: &RenderSettings) -> Vec<Config> {
        let mut out = Vec::new();
        for &method in self.methods {
            for &integration in self.classification {
                let positions = match integration {
                    Integration::Post => self.sample_at,
                    Integration::Pre => &self.sample_at[..self.sample_at.len().min(1)],
                };
                for &sample_at in positions {
                    for &sampling in self.sampling {
                        for &shaded in self.shading {
                            let sources = if shaded {
                                self.gradients
                            } else {
                                &self.gradients[..self.gradients.len().min(1)]
                            };
                            for &gradients in sources {
                                for &step in self.steps {
                                    let c = Config {
                                        method,
                                        sample_at,
                                        integration,
                                        sampling,
                                        gradients,
                                        shaded,
                                        step,
                                    };
                                    if c.applies(base) {
                                        out.push(c);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// How a configuration's shading is named where a run has both: after its sampling.
fn shading_name(shaded: bool) -> &'static str {
    if shaded { " shaded" } else { " unshaded" }
}

/// How a configuration's sampling is named after its method and gradients: nothing for fixed
/// segments.
fn sampling_suffix(sampling: Sampling) -> &'static str {
    match sampling {
        Sampling::Fixed => "",
        Sampling::Adaptive => " adaptive",
        Sampling::Refined => " refined",
    }
}

/// The error a cancelled [`run`] returns.
pub const CANCELLED: &str = "cancelled";

/// Run every configuration for one volume. `progress(done, total, label)` is called before each
/// measurement; once `cancel` is set the run stops (the reference part way, or between
/// measurements) with the error [`CANCELLED`].
pub fn run(
    ctx: &GpuContext,
    job: &Job<'_>,
    axes: &Axes<'_>,
    size: (u32, u32),
    runs: usize,
    progress: &mut dyn FnMut(usize, usize, &str),
    cancel: &std::sync::atomic::AtomicBool,
) -> Result<Vec<Row>, String> {
    let cancelled = || cancel.load(std::sync::atomic::Ordering::Relaxed);
    let v = job.volume;
    let geo = BoxGeometry::of(v);
    let mut gpu = VolumeScene::new(ctx, v)?;
    // Ground truth: the CPU reference at a quarter of the finest step, no jitter, midpoint
    // samples (second order: the closest to the integral for the samples it takes), gradients
    // by central differences at each sample (the rule precomputed gradients approximate).
    let configs = axes.configs(job.settings);
    let finest = axes.steps.iter().copied().fold(f64::INFINITY, f64::min);
    let mut truths: Vec<(bool, Vec<u8>)> = Vec::new();
    for &shaded in axes.shading {
        if truths.iter().any(|(s, _)| *s == shaded) || !configs.iter().any(|c| c.shaded == shaded) {
            continue;
        }
        let mut truth_settings = job.settings.clone();
        truth_settings.jitter = false;
        truth_settings.sample_at = SampleAt::Mid;
        truth_settings.shading.gradients = Gradients::OnTheFly;
        truth_settings.shading.enabled = shaded;
        truth_settings.step = finest / 4.0;
        truth_settings.sampling = Sampling::Fixed;
        let what = if axes.shading.len() > 1 {
            shading_name(shaded)
        } else {
            ""
        };
        progress(
            0,
            configs.len(),
            &format!("{}: CPU reference{what}", job.name),
        );
        let scene = Scene {
            geometry: geo,
            range: v.range(),
            settings: &truth_settings,
            camera: job.camera,
        };
        let truth =
            cpu::render_cancellable(&Trilinear::new(v), &scene, size.0, size.1, &|_| {}, cancel)
                .ok_or_else(|| CANCELLED.to_string())?;
        truths.push((shaded, opaque(truth.to_rgba8())));
    }
    // The scene keeps every configuration's tables, occupancy and gradient volume, so that the
    // timed rounds below measure renderings alone.
    gpu.keep_resources();
    let requests: Vec<RenderRequest> = configs
        .iter()
        .map(|c| {
            // Every method as it ships: with empty-space skipping (empty cells for the ray
            // caster, empty slices for slicing), slicing with path-corrected opacity.
            RenderRequest {
                options: MethodOptions {
                    skip: true,
                    correct_path: true,
                    ..MethodOptions::default()
                },
                ..RenderRequest::new(c.method, c.settings(job.settings), *job.camera, size)
            }
        })
        .collect();
    let label = |c: &Config| {
        format!(
            "{} {} {} {} {}{} {} step {}",
            job.name,
            c.method.name(),
            c.integration.name(),
            c.sample_at.name(),
            c.sampling.name(),
            shading_name(c.shaded),
            c.gradients.name(),
            c.step
        )
    };
    let rounds = runs.max(1);
    let total = configs.len() * (1 + rounds);
    // First each configuration once: its pipelines, tables and occupancy made, its image
    // against the truth (untimed).
    let mut rows = Vec::new();
    for (k, (c, request)) in configs.iter().zip(&requests).enumerate() {
        if cancelled() {
            return Err(CANCELLED.into());
        }
        progress(k, total, &label(c));
        let image = gpu.render_image(request)?;
        let truth = truths
            .iter()
            .find(|(s, _)| *s == c.shaded)
            .map(|(_, t)| t)
            .ok_or("no reference for a configuration's shading")?;
        let error = metrics::compare_rgba8(size.0, size.1, truth, &opaque(image.to_rgba8()))?;
        rows.push(Row {
            volume: job.name.to_string(),
            method: c.method,
            sample_at: c.sample_at,
            integration: c.integration,
            sampling: c.sampling,
            gradients: c.gradients,
            shaded: c.shaded,
            step: c.step,
            median_ms: 0.0,
            samples: sample_count_of(v, &geo, job.camera, &request.settings, size),
            error,
        });
    }
    // Then the timed rounds: every configuration once a round, each round starting one
    // configuration later, so that a slow minute of the machine falls on all of them alike
    // and none always follows the same other.
    let made = gpu.stats;
    let mut times = vec![Vec::with_capacity(rounds); configs.len()];
    for round in 0..rounds {
        for i in 0..configs.len() {
            if cancelled() {
                return Err(CANCELLED.into());
            }
            let k = (i + round) % configs.len();
            progress(
                configs.len() * (1 + round) + i,
                total,
                &format!("{} (round {} of {rounds})", label(&configs[k]), round + 1),
            );
            let t = Instant::now();
            let _img = gpu.render(&requests[k])?;
            ctx.wait();
            times[k].push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    if gpu.stats != made {
        return Err(format!(
            "{}: the timed rounds made tables or volumes again ({made:?} before, {:?} after)",
            job.name, gpu.stats
        ));
    }
    for (row, mut t) in rows.iter_mut().zip(times) {
        t.sort_by(f64::total_cmp);
        row.median_ms = t[t.len() / 2];
    }
    progress(total, total, &format!("{}: done", job.name));
    Ok(rows)
}

/// The rows as CSV.
#[must_use]
pub fn csv(rows: &[Row]) -> String {
    let mut out = String::from(
        "volume,method,classification,sample_at,sampling,gradients,shading,step_voxels,median_ms,samples,samples_per_s,rmse_lsb,max_lsb,psnr_db,flip_mean\n",
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{:.3},{},{:.0},{:.4},{},{:.3},{:.5}",
            r.volume,
            r.method.name(),
            r.integration.name(),
            r.samples_at(),
            r.sampling.name(),
            r.gradients.name(),
            if r.shaded { "on" } else { "off" },
            r.step,
            r.median_ms,
            r.samples,
            r.samples_per_second(),
            r.error.rmse,
            r.error.max_abs,
            r.error.psnr,
            r.error.flip_mean
        );
    }
    out
}

/// The rows as a Markdown table.
#[must_use]
pub fn markdown(rows: &[Row]) -> String {
    let mut out = String::from(
        "| volume | method | classification | sample at | sampling | gradients | shading | step (voxels) | median ms | Msamples/s | RMSE (LSB) | max (LSB) | PSNR (dB) | FLIP |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.1} | {:.1} | {:.3} | {} | {:.1} | {:.4} |",
            r.volume,
            r.method.name(),
            r.integration.name(),
            r.samples_at(),
            r.sampling.name(),
            r.gradients.name(),
            if r.shaded { "on" } else { "off" },
            r.step,
            r.median_ms,
            r.samples_per_second() / 1e6,
            r.error.rmse,
            r.error.max_abs,
            r.error.psnr,
            r.error.flip_mean
        );
    }
    out
}

/// The error targets of the equal-error table, RMSE in 8-bit steps.
pub const ERROR_TARGETS: [f64; 3] = [2.0, 1.0, 0.5];

/// The scenes of a run: each volume with each shading it ran (a shading's images are measured
/// against their own reference), named by the volume alone where it ran one.
fn scenes(rows: &[Row]) -> Vec<(String, &str, bool)> {
    let mut out: Vec<(String, &str, bool)> = Vec::new();
    for r in rows {
        if !out.iter().any(|(_, v, s)| *v == r.volume && *s == r.shaded) {
            out.push((String::new(), &r.volume, r.shaded));
        }
    }
    let names: Vec<String> = out
        .iter()
        .map(|(_, v, s)| {
            if out.iter().filter(|(_, w, _)| w == v).count() > 1 {
                format!("{v},{}", shading_name(*s))
            } else {
                (*v).to_string()
            }
        })
        .collect();
    for (o, n) in out.iter_mut().zip(names) {
        o.0 = n;
    }
    out
}

/// The equal-error table: for each volume and RMSE target, the fastest configuration with the
/// rule before this round's levers (start-of-segment samples, post-classified, gradients on the
/// fly), the fastest post-classified and the fastest pre-integrated configuration that meet
/// it, and the speedup of the faster of those two over the first. A speedup is only meaningful
/// where the two need different work: timings vary by some ±25 % between runs on a noisy
/// machine.
#[must_use]
pub fn equal_error(rows: &[Row], targets: &[f64]) -> String {
    let mut out = String::from(
        "| volume | RMSE ≤ (LSB) | fastest, start & post & on-the-fly | fastest post-classified | fastest pre-integrated | speedup |\n|---|---|---|---|---|---|\n",
    );
    let describe = |r: Option<&Row>| {
        r.map_or_else(
            || "none meets it".to_string(),
            |r| {
                format!(
                    "{}: {:.1} ms ({:.2} LSB)",
                    r.configuration(),
                    r.median_ms,
                    r.error.rmse
                )
            },
        )
    };
    for (name, v, shaded) in scenes(rows) {
        let of = |r: &&Row| r.volume == v && r.shaded == shaded;
        for &target in targets {
            let fastest = |keep: &dyn Fn(&Row) -> bool| {
                rows.iter()
                    .filter(of)
                    .filter(|r| r.error.rmse <= target && keep(r))
                    .min_by(|a, b| a.median_ms.total_cmp(&b.median_ms))
            };
            // Gradients on the fly where they were measured (unshaded scenes run one source).
            let measured = rows
                .iter()
                .filter(of)
                .any(|r| r.gradients == Gradients::OnTheFly);
            let base = fastest(&|r| {
                r.sample_at == SampleAt::Start
                    && r.integration == Integration::Post
                    && r.sampling == Sampling::Fixed
                    && (r.gradients == Gradients::OnTheFly || !measured)
            });
            let post = fastest(&|r| r.integration == Integration::Post);
            let pre = fastest(&|r| r.integration == Integration::Pre);
            let best = fastest(&|_| true);
            let speedup = match (base, best) {
                (Some(s), Some(b)) => format!("{:.2}×", s.median_ms / b.median_ms),
                _ => "–".to_string(),
            };
            let _ = writeln!(
                out,
                "| {name} | {target} | {} | {} | {} | {speedup} |",
                describe(base),
                describe(post),
                describe(pre)
            );
        }
    }
    out
}

/// What shading costs: for each configuration a run measured shaded and unshaded (the same
/// volume, method, samples, sampling and step; its gradients the shaded one's), the two
/// median times and their ratio — from the same timed rounds, so the machine's drift falls on
/// both. Empty where no run had both.
#[must_use]
pub fn shading_cost(rows: &[Row]) -> String {
    let mut out = String::new();
    for shaded in rows.iter().filter(|r| r.shaded) {
        let Some(flat) = rows.iter().find(|r| {
            !r.shaded
                && r.volume == shaded.volume
                && r.method == shaded.method
                && r.integration == shaded.integration
                && r.sample_at == shaded.sample_at
                && r.sampling == shaded.sampling
                && r.step.to_bits() == shaded.step.to_bits()
        }) else {
            continue;
        };
        if out.is_empty() {
            out.push_str(
                "| volume | configuration (shaded) | shaded ms | unshaded ms | shaded / unshaded |\n|---|---|---|---|---|\n",
            );
        }
        let _ = writeln!(
            out,
            "| {} | {} | {:.1} | {:.1} | {:.2} |",
            shaded.volume,
            shaded.configuration(),
            shaded.median_ms,
            flat.median_ms,
            shaded.median_ms / flat.median_ms
        );
    }
    out
}

/// A font for the plot's labels, from the usual system places; `None` draws no text.
fn font() -> Option<&'static [u8]> {
    [
        "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
    ]
    .iter()
    .find_map(|p| std::fs::read(p).ok())
    .map(|b| &*Box::leak(b.into_boxed_slice()))
}

/// Plot median frame time (x, log) against RMSE (y, log) per method, one volume, as a PNG.
pub fn plot(rows: &[Row], title: &str, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let (w, h) = (900u32, 600u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    let labels = font().is_some_and(|f| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, f).is_ok()
    });
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let t = |r: &Row| r.median_ms.max(1e-3);
        let e = |r: &Row| r.error.rmse.max(1e-3);
        let (tmin, tmax) = rows
            .iter()
            .map(t)
            .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
        let (emin, emax) = rows
            .iter()
            .map(e)
            .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
        if rows.is_empty() {
            return Err("nothing to plot".into());
        }
        let mut builder = ChartBuilder::on(&root);
        builder
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(70);
        if labels {
            builder.caption(title, ("sans-serif", 24));
        }
        let mut chart = builder
            .build_cartesian_2d(
                (tmin * 0.8..tmax * 1.25).log_scale(),
                (emin * 0.8..emax * 1.25).log_scale(),
            )
            .map_err(|e| e.to_string())?;
        let mut mesh = chart.configure_mesh();
        if labels {
            mesh.x_desc("median frame time (ms)")
                .y_desc("RMSE against the CPU reference (8-bit steps)");
        } else {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw().map_err(|e| e.to_string())?;
        let colours = [
            RGBColor(31, 119, 180),
            RGBColor(214, 39, 40),
            RGBColor(44, 160, 44),
        ];
        let series: Vec<(SampleAt, Integration, Sampling)> = vec![
            (SampleAt::Start, Integration::Post, Sampling::Fixed),
            (SampleAt::Mid, Integration::Post, Sampling::Fixed),
            (SampleAt::Start, Integration::Pre, Sampling::Fixed),
            (SampleAt::Mid, Integration::Pre, Sampling::Fixed),
            (SampleAt::Start, Integration::Post, Sampling::Adaptive),
            (SampleAt::Mid, Integration::Post, Sampling::Adaptive),
            (SampleAt::Mid, Integration::Post, Sampling::Refined),
        ];
        // Where both gradient sources ran, one line each (on the fly drawn thinner).
        let both = rows.iter().any(|r| r.gradients == Gradients::OnTheFly)
            && rows.iter().any(|r| r.gradients == Gradients::Precomputed);
        let sources = [Gradients::Precomputed, Gradients::OnTheFly];
        let lines = series
            .iter()
            .flat_map(|&(at, i, s)| sources.map(|g| (at, i, s, g)));
        for (k, method) in Method::VOLUME_GPU.into_iter().enumerate() {
            for (at, integration, sampling, gradients) in lines.clone() {
                // In step order, coarse to fine.
                let mut by_step: Vec<&Row> = rows
                    .iter()
                    .filter(|r| {
                        r.method == method
                            && r.sample_at == at
                            && r.integration == integration
                            && r.sampling == sampling
                            && (r.gradients == gradients || !both)
                    })
                    .collect();
                if !both && gradients == Gradients::OnTheFly {
                    continue;
                }
                if by_step.is_empty() {
                    continue;
                }
                by_step.sort_by(|a, b| b.step.total_cmp(&a.step));
                let pts: Vec<(f64, f64)> = by_step.iter().map(|r| (t(r), e(r))).collect();
                // Midpoint samples in the method's colour, start-of-segment lighter,
                // pre-integrated darker (and drawn with squares).
                let RGBColor(r, g, b) = colours[k];
                // Adaptive segments in purple shades, refined ones in teal.
                let (r, g, b) = match sampling {
                    Sampling::Fixed => (r, g, b),
                    Sampling::Adaptive => (148, 103, 189),
                    Sampling::Refined => (23, 160, 160),
                };
                let c = match (integration, at) {
                    (Integration::Pre, _) => RGBColor(r / 2, g / 2, b / 2),
                    (Integration::Post, SampleAt::Mid) => RGBColor(r, g, b),
                    (Integration::Post, SampleAt::Start) => {
                        let light = |v: u8| v + (255 - v) / 2;
                        RGBColor(light(r), light(g), light(b))
                    }
                };
                let name = format!(
                    "{} {}{}{}",
                    method.name(),
                    by_step[0].samples_at(),
                    if both {
                        format!(" {}", gradients.name())
                    } else {
                        String::new()
                    },
                    sampling_suffix(sampling)
                );
                let width = if gradients == Gradients::OnTheFly {
                    1
                } else {
                    2
                };
                let drawn = chart
                    .draw_series(LineSeries::new(pts.clone(), c.stroke_width(width)))
                    .map_err(|e| e.to_string())?;
                if labels {
                    drawn.label(name).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(width))
                    });
                }
                if integration == Integration::Pre {
                    chart
                        .draw_series(
                            pts.iter().map(|&(x, y)| {
                                Rectangle::new([(x, y), (x, y)], c.stroke_width(10))
                            }),
                        )
                        .map_err(|e| e.to_string())?;
                } else {
                    chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, 5, c.filled())))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        if labels {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    let rgba: Vec<u8> = buf
        .chunks(3)
        .flat_map(|c| [c[0], c[1], c[2], 255])
        .collect();
    metrics::write_png(path, w, h, &rgba)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::{Classification, IsoLayer, TransferFunction};

    /// Adaptive and refined configurations run only where the renderer draws them: ray
    /// casting with midpoint samples and post-classified segments, refined with no iso layers.
    #[test]
    fn configurations_run_only_where_their_segments_apply() {
        let axes = Axes {
            methods: &[Method::Raycast, Method::SliceView],
            sample_at: &[SampleAt::Start, SampleAt::Mid],
            classification: &[Integration::Post, Integration::Pre],
            sampling: &[Sampling::Fixed, Sampling::Adaptive, Sampling::Refined],
            gradients: &[Gradients::OnTheFly],
            shading: &[false],
            steps: &[1.0],
        };
        let names = |base: &RenderSettings| -> Vec<String> {
            axes.configs(base)
                .iter()
                .filter(|c| c.sampling != Sampling::Fixed)
                .map(|c| {
                    format!(
                        "{} {} {} {}",
                        c.method.name(),
                        c.integration.name(),
                        c.sample_at.name(),
                        c.sampling.name()
                    )
                })
                .collect()
        };
        let plain = RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.2, 0.8, 0.5)));
        assert_eq!(
            names(&plain),
            ["raycast post mid adaptive", "raycast post mid refined"]
        );
        let layered = RenderSettings {
            layers: vec![IsoLayer {
                value: 0.5,
                color: [1.0; 3],
                opacity: 1.0,
            }],
            ..plain.clone()
        };
        assert_eq!(names(&layered), ["raycast post mid adaptive"]);
        // Fixed segments run everywhere: 2 methods × (2 post positions + 1 pre).
        let fixed = axes
            .configs(&plain)
            .iter()
            .filter(|c| c.sampling == Sampling::Fixed)
            .count();
        assert_eq!(fixed, 6);
    }
}
