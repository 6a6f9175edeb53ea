//! wgpu's pipeline cache, where the backend has one (Vulkan), kept in a file between runs
//! so that a batch or a farm task does not compile the same pipelines again.

use std::path::{Path, PathBuf};

use crate::Renderer;

impl Renderer {
    /// Uses the pipeline cache file for this adapter in `dir` (read if it is there) for
    /// every pipeline built from now on; `save_pipeline_cache` writes it back. None: the
    /// backend keeps no cache (every backend but Vulkan), nothing is read or written.
    pub fn use_pipeline_cache(&mut self, dir: &Path) -> Option<PathBuf> {
        if !self.device.features().contains(wgpu::Features::PIPELINE_CACHE) {
            return None;
        }
        let file = dir.join(wgpu::util::pipeline_cache_key(&self.info)?);
        let data = std::fs::read(&file).ok();
        // SAFETY: the data is what `get_data` wrote for an adapter of this key (the file
        // is only ever replaced whole, by rename); wgpu checks its header and the driver
        // its own, and `fallback` starts an empty cache when either refuses it.
        let cache = unsafe {
            self.device.create_pipeline_cache(&wgpu::PipelineCacheDescriptor {
                label: Some("lacquer pipelines"),
                data: data.as_deref(),
                fallback: true,
            })
        };
        self.pipeline_cache = Some((cache, file.clone()));
        Some(file)
    }

    /// The cache every pipeline is built with (None without `use_pipeline_cache`).
    pub(crate) fn pipeline_cache(&self) -> Option<&wgpu::PipelineCache> {
        self.pipeline_cache.as_ref().map(|(c, _)| c)
    }

    /// Writes the pipeline cache to its file (under a temporary name, then renamed).
    pub fn save_pipeline_cache(&self) -> std::io::Result<()> {
        let Some((cache, file)) = &self.pipeline_cache else { return Ok(()) };
        let Some(data) = cache.get_data() else { return Ok(()) };
        if let Some(dir) = file.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let tmp = file.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
        // Registered while it exists, so that an interrupted process removes it.
        let (mut f, in_flight) = lacquer_schema::inflight::create(&tmp, |p| std::fs::File::create(p))?;
        let result = std::io::Write::write_all(&mut f, &data).and_then(|_| std::fs::rename(&tmp, file)).inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        });
        drop(in_flight);
        result
    }
}
