//! The GPU side of the workstation: one volume texture shared by the 3D view, the three slice
//! views and the compare tab, the pipelines, and the `egui_wgpu` callbacks that render
//! offscreen in `prepare` and composite in `paint`. A 3D rendering is redone only when what it
//! depends on (method, settings, camera, size) changed; otherwise the last image is composited
//! again.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use eframe::{egui, egui_wgpu};

use crate::camera::OrbitCamera;
use crate::gpu::GpuContext;
use crate::gpu::blit::{Blit, BlitSource};
use crate::gpu::raycast::{Lut, Raycaster};
use crate::gpu::slice::{SliceMethod, Slicer};
use crate::gpu::slice_view::{SliceImage, SliceViewBinding, SliceViewParams, SliceViewRenderer};
use crate::gpu::texture::VolumeTexture;
use crate::render::{BoxGeometry, RenderSettings};
use crate::skipping::MinMaxGrid;
use crate::volume::Volume;

/// The methods the 3D view can render with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method3d {
    Raycast,
    SliceView,
    SliceObject,
}

impl Method3d {
    pub const ALL: [Self; 3] = [Self::Raycast, Self::SliceView, Self::SliceObject];

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Raycast => "Ray casting",
            Self::SliceView => "View-aligned slicing",
            Self::SliceObject => "Object-aligned slicing",
        }
    }

    /// The name in preset files.
    #[must_use]
    pub fn preset_name(self) -> &'static str {
        match self {
            Self::Raycast => "raycast",
            Self::SliceView => "slice-view",
            Self::SliceObject => "slice-object",
        }
    }

    #[must_use]
    pub fn from_preset_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.preset_name() == s)
    }
}

/// Counters for the status bar, the tests and the UI benchmark.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RenderStats {
    /// 3D renderings done (a frame that changed nothing adds none).
    pub renders: u64,
    /// LUT uploads.
    pub lut_uploads: u64,
    /// Slice images drawn (a slice view redraws only when it changed).
    pub slice_renders: u64,
    /// Wall time of the last 3D rendering, GPU work included.
    pub last_ms: f64,
    pub last_size: (u32, u32),
}

/// What a 3D rendering depends on.
#[derive(Debug, Clone, PartialEq)]
pub struct Request3d {
    pub volume_id: u64,
    pub method: Method3d,
    pub settings: RenderSettings,
    pub camera: OrbitCamera,
    pub size: (u32, u32),
}

/// The open volume on the GPU.
struct Scene {
    id: u64,
    texture: VolumeTexture,
    grid: MinMaxGrid,
    range: [f64; 2],
    geometry: BoxGeometry,
    /// The LUT and the settings it was made for.
    lut: Option<(RenderSettings, Lut)>,
    /// The last 3D image and what it shows.
    image: Option<(Request3d, wgpu::Texture, BlitSource)>,
    slices: [SliceViewBinding; 3],
    /// Each slice view's last image and what it shows.
    slice_images: [Option<(SliceViewParams, SliceImage, BlitSource)>; 3],
}

/// Pipelines and the open volume; shared by the app and its paint callbacks.
pub struct Gpu {
    pub ctx: GpuContext,
    blit: Blit,
    slice_view: SliceViewRenderer,
    raycaster: Raycaster,
    slicer: Slicer,
    scene: Option<Scene>,
    pub stats: RenderStats,
}

/// The shared handle.
pub type SharedGpu = Arc<Mutex<Gpu>>;

/// Lock, recovering from a panic in another holder (the data stay usable).
pub fn lock(g: &SharedGpu) -> MutexGuard<'_, Gpu> {
    g.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Gpu {
    /// Pipelines for views drawn into `target` (the window's surface format).
    #[must_use]
    pub fn new(ctx: GpuContext, target: wgpu::TextureFormat) -> Self {
        Self {
            blit: Blit::new(&ctx, target),
            slice_view: SliceViewRenderer::new(&ctx),
            raycaster: Raycaster::new(&ctx),
            slicer: Slicer::new(&ctx),
            ctx,
            scene: None,
            stats: RenderStats::default(),
        }
    }

    /// Upload a volume as the one shared texture (replacing the last one only on success).
    pub fn set_volume(&mut self, id: u64, volume: &Volume) -> Result<(), String> {
        let texture = VolumeTexture::upload(&self.ctx, volume)?;
        let slices = std::array::from_fn(|_| self.slice_view.binding(&self.ctx, &texture));
        self.scene = Some(Scene {
            id,
            grid: MinMaxGrid::build(volume),
            range: volume.range(),
            geometry: BoxGeometry::of(volume),
            texture,
            lut: None,
            image: None,
            slices,
            slice_images: [None, None, None],
        });
        Ok(())
    }

    /// The LUT for these settings, uploaded when the classification, layers, blend or step
    /// changed.
    fn lut_for(&mut self, settings: &RenderSettings) -> Option<()> {
        let scene = self.scene.as_mut()?;
        let same = scene.lut.as_ref().is_some_and(|(s, _)| {
            s.classification == settings.classification
                && s.layers == settings.layers
                && s.blend == settings.blend
                && s.step == settings.step
        });
        if !same {
            let lut = Raycaster::lut_skipping(
                &self.ctx,
                settings,
                &scene.texture,
                scene.range,
                &scene.grid,
            );
            scene.lut = Some((settings.clone(), lut));
            self.stats.lut_uploads += 1;
        }
        Some(())
    }

    /// Render the 3D view unless its last image already shows `req`.
    pub fn render_3d(&mut self, req: &Request3d) {
        let fresh = self.scene.as_ref().is_some_and(|s| {
            s.id == req.volume_id && s.image.as_ref().is_some_and(|(r, _, _)| r == req)
        });
        if fresh || req.size.0 == 0 || req.size.1 == 0 {
            return;
        }
        if self.scene.as_ref().is_none_or(|s| s.id != req.volume_id) {
            return;
        }
        if self.lut_for(&req.settings).is_none() {
            return;
        }
        // The time of this rendering alone: earlier frames' work (egui's painting) first.
        self.ctx.wait();
        let t0 = Instant::now();
        let Some(scene) = self.scene.as_ref() else {
            return;
        };
        let Some((_, lut)) = scene.lut.as_ref() else {
            return;
        };
        let texture = self.render_texture(scene, lut, req);
        self.ctx.wait();
        let source = self.blit.source(&self.ctx, &texture, req.size);
        self.stats.renders += 1;
        self.stats.last_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.stats.last_size = req.size;
        if let Some(scene) = self.scene.as_mut() {
            scene.image = Some((req.clone(), texture, source));
        }
    }

    fn render_texture(&self, scene: &Scene, lut: &Lut, req: &Request3d) -> wgpu::Texture {
        match req.method {
            Method3d::Raycast => self.raycaster.render_to_texture(
                &self.ctx,
                &scene.texture,
                lut,
                &scene.geometry,
                scene.range,
                &req.camera,
                &req.settings,
                req.size,
            ),
            Method3d::SliceView | Method3d::SliceObject => {
                let method = if req.method == Method3d::SliceView {
                    SliceMethod::ViewAligned {
                        correct_path: false,
                    }
                } else {
                    SliceMethod::ObjectAligned {
                        correct_path: false,
                    }
                };
                self.slicer.render_to_texture(
                    &self.ctx,
                    &scene.texture,
                    lut,
                    &scene.geometry,
                    scene.range,
                    &req.camera,
                    &req.settings,
                    req.size,
                    method,
                )
            }
        }
    }

    /// Render `req` and read it back as 8-bit RGBA (opaque), for the compare tab; also the
    /// wall time in milliseconds. `None` without a volume.
    pub fn render_rgba8(&mut self, req: &Request3d) -> Option<(Vec<u8>, f64)> {
        self.lut_for(&req.settings)?;
        let scene = self.scene.as_ref()?;
        let (_, lut) = scene.lut.as_ref()?;
        let t0 = Instant::now();
        let texture = self.render_texture(scene, lut, req);
        let format = texture.format();
        let image = if format == wgpu::TextureFormat::Rgba16Float {
            crate::gpu::slice::read_rgba16f(&self.ctx, &texture, req.size)
        } else {
            crate::gpu::raycast::read_rgba32f(&self.ctx, &texture, req.size)
        };
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut rgba = image.to_rgba8();
        rgba.iter_mut().skip(3).step_by(4).for_each(|a| *a = 255);
        Some((rgba, ms))
    }

    /// Draw slice view `slot` unless its last image already shows `params` at `size`.
    pub fn render_slice(
        &mut self,
        volume_id: u64,
        slot: usize,
        params: &SliceViewParams,
        size: (u32, u32),
    ) {
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        if scene.id != volume_id || size.0 == 0 || size.1 == 0 || slot >= 3 {
            return;
        }
        let fresh = scene.slice_images[slot]
            .as_ref()
            .is_some_and(|(p, img, _)| p == params && img.size == size);
        if fresh {
            return;
        }
        let image =
            self.slice_view
                .render(&self.ctx, &scene.slices[slot], &scene.texture, params, size);
        let source = self.blit.source(&self.ctx, &image.texture, size);
        scene.slice_images[slot] = Some((*params, image, source));
        self.stats.slice_renders += 1;
    }

    /// The LUT in use (RGBA per entry over the volume's range, as uploaded), if any.
    #[must_use]
    pub fn lut_settings(&self) -> Option<&RenderSettings> {
        self.scene.as_ref()?.lut.as_ref().map(|(s, _)| s)
    }
}

/// What a view's paint callback draws.
pub enum ViewKind {
    /// The 3D view's rendering.
    View3d(Request3d),
    /// Slice view `slot` (0, 1, 2) showing `params` at `size` pixels.
    Slice {
        volume_id: u64,
        slot: usize,
        params: SliceViewParams,
        size: (u32, u32),
    },
}

/// A view's paint callback: renders offscreen in `prepare` when what it shows changed, and
/// composites the image in `paint`.
pub struct ViewCallback {
    pub gpu: SharedGpu,
    pub kind: ViewKind,
}

impl egui_wgpu::CallbackTrait for ViewCallback {
    fn prepare(
        &self,
        _device: &wgpu::Device,
        _queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        _resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let mut g = lock(&self.gpu);
        match &self.kind {
            ViewKind::View3d(request) => g.render_3d(request),
            ViewKind::Slice {
                volume_id,
                slot,
                params,
                size,
            } => g.render_slice(*volume_id, *slot, params, *size),
        }
        Vec::new()
    }

    fn paint(
        &self,
        info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        _resources: &egui_wgpu::CallbackResources,
    ) {
        let g = lock(&self.gpu);
        let Some(scene) = g.scene.as_ref() else {
            return;
        };
        let source = match &self.kind {
            ViewKind::View3d(r) if scene.id == r.volume_id => {
                scene.image.as_ref().map(|(_, _, s)| s)
            }
            ViewKind::Slice {
                volume_id, slot, ..
            } if scene.id == *volume_id => scene
                .slice_images
                .get(*slot)
                .and_then(|i| i.as_ref().map(|(_, _, s)| s)),
            _ => None,
        };
        if let Some(source) = source {
            let v = info.viewport_in_pixels();
            let size = (v.width_px.max(0) as u32, v.height_px.max(0) as u32);
            g.blit.draw(pass, source, size);
        }
    }
}
