//! The GPU side of the workstation: one [`VolumeScene`] (the volume texture shared by the 3D
//! view, the three slice views and the compare tab), the slice-view and blit pipelines, and the
//! `egui_wgpu` callbacks that render offscreen in `prepare` and composite in `paint`. A 3D
//! rendering is redone only when what it depends on (the request) changed; otherwise the last
//! image is composited again.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use eframe::{egui, egui_wgpu};

use crate::gpu::GpuContext;
use crate::gpu::blit::{Blit, BlitSource};
use crate::gpu::image::GpuImage;
use crate::gpu::scene::{RenderRequest, VolumeScene};
use crate::gpu::slice_view::{SliceImage, SliceViewBinding, SliceViewParams, SliceViewRenderer};
use crate::volume::Volume;

/// Counters for the status bar, the tests and the UI benchmark.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RenderStats {
    /// 3D renderings done (a frame that changed nothing adds none).
    pub renders: u64,
    /// Classification table uploads.
    pub lut_uploads: u64,
    /// Slice images drawn (a slice view redraws only when it changed).
    pub slice_renders: u64,
    /// Wall time of the last 3D rendering, GPU work included.
    pub last_ms: f64,
    pub last_size: (u32, u32),
}

/// What a 3D rendering depends on: the volume and the renderer's request.
#[derive(Debug, Clone, PartialEq)]
pub struct Request3d {
    pub volume_id: u64,
    pub render: RenderRequest,
}

/// The open volume on the GPU.
struct Scene {
    id: u64,
    volume: VolumeScene,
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
    scene: Option<Scene>,
    pub stats: RenderStats,
}

/// The shared handle.
pub type SharedGpu = Arc<Mutex<Gpu>>;

/// The rendering counters of the shared state, zero without a GPU.
#[must_use]
pub fn stats(gpu: Option<&SharedGpu>) -> RenderStats {
    gpu.map(|g| lock(g).stats).unwrap_or_default()
}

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
            ctx,
            scene: None,
            stats: RenderStats::default(),
        }
    }

    /// Upload a volume as the one shared texture (replacing the last one only on success).
    pub fn set_volume(&mut self, id: u64, volume: &Volume) -> Result<(), String> {
        let volume = VolumeScene::new(&self.ctx, volume)?;
        let slices = std::array::from_fn(|_| self.slice_view.binding(&self.ctx, &volume.texture));
        self.scene = Some(Scene {
            id,
            volume,
            image: None,
            slices,
            slice_images: [None, None, None],
        });
        Ok(())
    }

    /// Render the 3D view unless its last image already shows `req`.
    pub fn render_3d(&mut self, req: &Request3d) {
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        let fresh = scene.image.as_ref().is_some_and(|(r, _, _)| r == req);
        if fresh || scene.id != req.volume_id || req.render.size.0 == 0 || req.render.size.1 == 0 {
            return;
        }
        // The time of this rendering alone: earlier frames' work (egui's painting) first.
        self.ctx.wait();
        let t0 = Instant::now();
        let Ok((texture, size)) = scene.volume.render(&req.render) else {
            return;
        };
        self.ctx.wait();
        let source = self.blit.source(&self.ctx, &texture, size);
        self.stats.renders += 1;
        self.stats.lut_uploads = scene.volume.stats.class_uploads;
        self.stats.last_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.stats.last_size = size;
        scene.image = Some((req.clone(), texture, source));
    }

    /// Render `req` and read it back as 8-bit RGBA (opaque), for the compare tab; also the
    /// wall time in milliseconds. `None` without a volume.
    pub fn render_rgba8(&mut self, req: &RenderRequest) -> Option<(Vec<u8>, f64)> {
        let scene = self.scene.as_mut()?;
        let t0 = Instant::now();
        let (texture, size) = scene.volume.render(req).ok()?;
        let image = GpuImage::read(&self.ctx, &texture, size);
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
        let image = self.slice_view.render(
            &self.ctx,
            &scene.slices[slot],
            &scene.volume.texture,
            params,
            size,
        );
        let source = self.blit.source(&self.ctx, &image.texture, size);
        scene.slice_images[slot] = Some((*params, image, source));
        self.stats.slice_renders += 1;
    }

    /// The classification of the table in use, if any.
    #[must_use]
    pub fn classification(&self) -> Option<&crate::transfer::Classification> {
        let scene = self.scene.as_ref()?;
        Some(&scene.volume.class_table()?.key.classification)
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
