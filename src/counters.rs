//! Work counters: what an update made the device do, read from pipeline-statistics queries
//! around each of its passes, so that cost can be read apart from one device's speed (a
//! software rasterizer's timings swing by half between machines; its counts do not).
//!
//! Give [`crate::UpdateOptions::counters`] (or [`crate::CubeUpdateOptions::counters`]) a
//! [`WorkCounters`]; each pass the update records takes the next query, where the device has
//! pipeline-statistics queries. After the encoder is submitted, [`WorkCounters::read`] sums
//! them. An engine's own passes can take queries from the same counters with
//! [`WorkCounters::begin_render`] / [`WorkCounters::begin_compute`]. A counted update on the
//! exact record path also counts its setup's own work on any device
//! ([`crate::ShadowMaps::read_exact_work`]).

use std::cell::Cell;

/// The statistics each query keeps, in the order the device writes them (wgpu writes the
/// enabled ones in bit order).
const TYPES: wgpu::PipelineStatisticsTypes = wgpu::PipelineStatisticsTypes::VERTEX_SHADER_INVOCATIONS
    .union(wgpu::PipelineStatisticsTypes::CLIPPER_INVOCATIONS)
    .union(wgpu::PipelineStatisticsTypes::CLIPPER_PRIMITIVES_OUT)
    .union(wgpu::PipelineStatisticsTypes::FRAGMENT_SHADER_INVOCATIONS)
    .union(wgpu::PipelineStatisticsTypes::COMPUTE_SHADER_INVOCATIONS);
/// Values per query.
const VALUES: u64 = 5;

/// Summed pipeline statistics of the passes that took a query.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PipelineCounts {
    /// Vertex shader invocations (a vertex cache may shade a shared vertex once).
    pub vertex_invocations: u64,
    /// Primitives that reached the clipper.
    pub clipper_invocations: u64,
    /// Primitives the clipper passed on to the rasterizer.
    pub clipper_primitives: u64,
    /// Fragment shader invocations (discarded ones included; a pipeline without a fragment
    /// stage has none).
    pub fragment_invocations: u64,
    /// Compute shader invocations (threads).
    pub compute_invocations: u64,
    /// Passes counted.
    pub passes: u32,
}

/// Why [`WorkCounters::read`] has no counts.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CountersError {
    /// More passes asked for a query than the counters hold: make them with a larger capacity.
    #[error("{asked} passes asked for a pipeline-statistics query; the counters hold {capacity}")]
    Overflow {
        /// Passes that asked.
        asked: u32,
        /// Queries the counters hold.
        capacity: u32,
    },
    /// The read-back failed (the device was lost, or the buffer could not be mapped).
    #[error("reading the pipeline statistics back failed: {0}")]
    Readback(String),
}

/// A set of pipeline-statistics queries that an update's passes take one by one (none where the
/// device lacks them); see the module docs.
pub struct WorkCounters {
    /// The queries and their resolve and read-back buffers, where the device has them.
    queries: Option<Queries>,
    capacity: u32,
    /// Queries handed out since the last [`Self::reset`] (more than `capacity` counts the
    /// passes that found none).
    used: Cell<u32>,
}

struct Queries {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    readback: wgpu::Buffer,
}

impl WorkCounters {
    /// The features a device needs for pipeline statistics.
    pub const FEATURES: wgpu::Features = wgpu::Features::PIPELINE_STATISTICS_QUERY;

    /// Counters for up to `capacity` passes; without [`Self::FEATURES`] (WebGPU, GL and some
    /// Metal devices) they count no pipeline statistics, and [`Self::read`] says so.
    pub fn new(device: &wgpu::Device, capacity: u32) -> Self {
        let capacity = capacity.max(1);
        let queries = device
            .features()
            .contains(Self::FEATURES)
            .then(|| Self::queries(device, capacity));
        Self {
            queries,
            capacity,
            used: Cell::new(0),
        }
    }

    /// Whether the device counts pipeline statistics.
    pub fn has_pipeline_statistics(&self) -> bool {
        self.queries.is_some()
    }

    fn queries(device: &wgpu::Device, capacity: u32) -> Queries {
        let set = device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("dpsm work counters"),
            ty: wgpu::QueryType::PipelineStatistics(TYPES),
            count: capacity,
        });
        let bytes = capacity as u64 * VALUES * 8;
        let buffer = |label, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes,
                usage,
                mapped_at_creation: false,
            })
        };
        Queries {
            set,
            resolve: buffer(
                "dpsm work counters resolve",
                wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            ),
            readback: buffer(
                "dpsm work counters readback",
                wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            ),
        }
    }

    /// Forgets the queries handed out, before the next update that counts.
    pub fn reset(&self) {
        self.used.set(0);
    }

    /// The query set and its next query, if the device has queries and one is left (the
    /// hand-out is counted either way).
    fn next(&self) -> Option<(&wgpu::QuerySet, u32)> {
        let i = self.used.get();
        self.used.set(i.saturating_add(1));
        let q = self.queries.as_ref()?;
        (i < self.capacity).then_some((&q.set, i))
    }

    /// Starts counting `pass` with the next query; end it with
    /// [`wgpu::RenderPass::end_pipeline_statistics_query`] before the pass ends (the crate's
    /// own passes do both).
    pub fn begin_render(&self, pass: &mut wgpu::RenderPass<'_>) -> bool {
        match self.next() {
            Some((set, i)) => {
                pass.begin_pipeline_statistics_query(set, i);
                true
            }
            None => false,
        }
    }

    /// As [`Self::begin_render`], for a compute pass.
    pub fn begin_compute(&self, pass: &mut wgpu::ComputePass<'_>) -> bool {
        match self.next() {
            Some((set, i)) => {
                pass.begin_pipeline_statistics_query(set, i);
                true
            }
            None => false,
        }
    }

    /// Records the copy of the queries handed out into the read-back buffer; call it on the
    /// last encoder of the counted work, after its passes.
    pub fn resolve(&self, encoder: &mut wgpu::CommandEncoder) {
        let n = self.used.get().min(self.capacity);
        let Some(q) = self.queries.as_ref().filter(|_| n > 0) else {
            return;
        };
        encoder.resolve_query_set(&q.set, 0..n, &q.resolve, 0);
        encoder.copy_buffer_to_buffer(&q.resolve, 0, &q.readback, 0, n as u64 * VALUES * 8);
    }

    /// The sums over the queries handed out, once the encoder that [`Self::resolve`]d them has
    /// been submitted (this waits for the device); `None` where the device has no pipeline
    /// statistics.
    ///
    /// # Errors
    /// [`CountersError::Overflow`] when more passes asked than the counters hold;
    /// [`CountersError::Readback`] when the buffer cannot be mapped.
    pub fn read(&self, device: &wgpu::Device) -> Result<Option<PipelineCounts>, CountersError> {
        let Some(q) = self.queries.as_ref() else {
            return Ok(None);
        };
        let asked = self.used.get();
        if asked > self.capacity {
            return Err(CountersError::Overflow {
                asked,
                capacity: self.capacity,
            });
        }
        let mut counts = PipelineCounts {
            passes: asked,
            ..Default::default()
        };
        if asked == 0 {
            return Ok(Some(counts));
        }
        let bytes = asked as u64 * VALUES * 8;
        let slice = q.readback.slice(..bytes);
        map_for_reading(device, &slice).map_err(CountersError::Readback)?;
        let summed = slice.get_mapped_range().map(|data| {
            let values: &[u64] = bytemuck::cast_slice(&data);
            for q in values.chunks_exact(VALUES as usize) {
                counts.vertex_invocations += q[0];
                counts.clipper_invocations += q[1];
                counts.clipper_primitives += q[2];
                counts.fragment_invocations += q[3];
                counts.compute_invocations += q[4];
            }
        });
        q.readback.unmap();
        summed.map_err(|e| CountersError::Readback(e.to_string()))?;
        Ok(Some(counts))
    }
}

impl std::fmt::Debug for WorkCounters {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorkCounters")
            .field("pipeline_statistics", &self.queries.is_some())
            .field("capacity", &self.capacity)
            .field("used", &self.used.get())
            .finish_non_exhaustive()
    }
}

/// Maps `slice` for reading and waits for the device until it is mapped (the read-backs of the
/// work counters).
///
/// # Errors
/// The message of a failed poll or map.
pub(crate) fn map_for_reading(device: &wgpu::Device, slice: &wgpu::BufferSlice<'_>) -> Result<(), String> {
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .map_err(|e| e.to_string())?;
    rx.recv().map_err(|e| e.to_string())?.map_err(|e| e.to_string())
}

/// How an update is observed: its timestamps (first pass begin, last pass end) and its
/// counters, where given.
pub(crate) type Instrument<'a> = (
    Option<wgpu::RenderPassTimestampWrites<'a>>,
    Option<&'a WorkCounters>,
);

/// A render pass that ends its query, if it took one, as it ends.
pub(crate) struct CountedRender<'e> {
    pass: wgpu::RenderPass<'e>,
    begun: bool,
}

/// `pass`, counted by the next query of `counters` where given.
pub(crate) fn render<'e>(
    mut pass: wgpu::RenderPass<'e>,
    counters: Option<&WorkCounters>,
) -> CountedRender<'e> {
    let begun = counters.is_some_and(|c| c.begin_render(&mut pass));
    CountedRender { pass, begun }
}

impl Drop for CountedRender<'_> {
    fn drop(&mut self) {
        if self.begun {
            self.pass.end_pipeline_statistics_query();
        }
    }
}

impl<'e> std::ops::Deref for CountedRender<'e> {
    type Target = wgpu::RenderPass<'e>;
    fn deref(&self) -> &Self::Target {
        &self.pass
    }
}

impl std::ops::DerefMut for CountedRender<'_> {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.pass
    }
}

/// A compute pass that ends its query, if it took one, as it ends.
pub(crate) struct CountedCompute<'e> {
    pass: wgpu::ComputePass<'e>,
    begun: bool,
}

/// `pass`, counted by the next query of `counters` where given.
pub(crate) fn compute<'e>(
    mut pass: wgpu::ComputePass<'e>,
    counters: Option<&WorkCounters>,
) -> CountedCompute<'e> {
    let begun = counters.is_some_and(|c| c.begin_compute(&mut pass));
    CountedCompute { pass, begun }
}

impl Drop for CountedCompute<'_> {
    fn drop(&mut self) {
        if self.begun {
            self.pass.end_pipeline_statistics_query();
        }
    }
}

impl<'e> std::ops::Deref for CountedCompute<'e> {
    type Target = wgpu::ComputePass<'e>;
    fn deref(&self) -> &Self::Target {
        &self.pass
    }
}

impl std::ops::DerefMut for CountedCompute<'_> {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.pass
    }
}
