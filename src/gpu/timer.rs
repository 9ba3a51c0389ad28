//! GPU time of a piece of work, from timestamp queries, where the device has them
//! (`TIMESTAMP_QUERY` and `TIMESTAMP_QUERY_INSIDE_ENCODERS`): a timestamp before and after
//! what is submitted between [`GpuTimer::start`] and [`GpuTimer::stop_ms`], read back once the
//! queue is idle. Without the features there is no timer, and callers time the wall clock
//! around a wait instead.

use super::{GpuContext, TIMESTAMP_FEATURES};

/// Two timestamps and the buffers that bring them back.
pub struct GpuTimer {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
    /// Nanoseconds a tick.
    period: f64,
}

impl GpuTimer {
    /// A timer, when the device has the features.
    #[must_use]
    pub fn new(ctx: &GpuContext) -> Option<Self> {
        if !ctx.device.features().contains(TIMESTAMP_FEATURES) {
            return None;
        }
        let set = ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("timer"),
            ty: wgpu::QueryType::Timestamp,
            count: 2,
        });
        let buffer = |label, usage| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: 16,
                usage,
                mapped_at_creation: false,
            })
        };
        Some(Self {
            set,
            resolve: buffer(
                "timer resolve",
                wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            ),
            read: buffer(
                "timer read",
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            period: f64::from(ctx.queue.get_timestamp_period()),
        })
    }

    /// The first timestamp, after everything submitted so far.
    pub fn start(&self, ctx: &GpuContext) {
        let mut e = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("timer start"),
            });
        e.write_timestamp(&self.set, 0);
        ctx.queue.submit([e.finish()]);
    }

    /// The second timestamp; waits for the queue and returns the milliseconds between the two
    /// (`None` when the device gives none: a reset or wrapped counter).
    pub fn stop_ms(&self, ctx: &GpuContext) -> Option<f64> {
        let mut e = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("timer stop"),
            });
        e.write_timestamp(&self.set, 1);
        e.resolve_query_set(&self.set, 0..2, &self.resolve, 0);
        e.copy_buffer_to_buffer(&self.resolve, 0, &self.read, 0, 16);
        ctx.queue.submit([e.finish()]);
        let slice = self.read.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        ctx.wait();
        rx.recv().ok()?.ok()?;
        let ticks = slice.get_mapped_range().ok().map(|bytes| {
            [0, 8].map(|o| u64::from_le_bytes(bytes[o..o + 8].try_into().expect("eight bytes")))
        });
        self.read.unmap();
        let [a, b] = ticks?;
        (b > a).then(|| (b - a) as f64 * self.period * 1e-6)
    }
}
