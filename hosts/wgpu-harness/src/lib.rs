//! A minimal wgpu compute harness shared by the tests and the example: one device, one
//! compute pipeline, read-only storage inputs at bindings 0..n, one read-write output at n.
//!
//! This crate lives in the `hosts/` workspace, apart from the root one, so that only it compiles
//! wgpu and naga. Its tests compare patina-wgsl's WGSL BSDF on a Vulkan device with
//! patina-core on the CPU (`tests/gpu_matches_cpu.rs`) and validate the WGSL with naga
//! (`tests/naga_validate.rs`); `examples/gpu_spheres.rs` renders with it.

#![warn(missing_docs)]

use std::sync::mpsc;

/// A device and queue on the first Vulkan adapter.
pub struct Gpu {
    /// The logical device, with the adapter's own limits.
    pub device: wgpu::Device,
    /// The device's queue.
    pub queue: wgpu::Queue,
    /// The adapter's name, type and backend.
    pub info: wgpu::AdapterInfo,
}

/// The GPU, or `None` (with a notice on stderr) when there is no Vulkan adapter. With
/// `PATINA_REQUIRE_GPU=1` (as CI sets) a missing adapter is a hard failure instead.
pub fn gpu(what: &str) -> Option<Gpu> {
    let require = std::env::var("PATINA_REQUIRE_GPU").is_ok_and(|v| v == "1");
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = wgpu::Backends::VULKAN;
    let instance = wgpu::Instance::new(desc);
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
    }));
    let adapter = match adapter {
        Ok(a) => a,
        Err(e) => {
            if require {
                panic!(
                    "{what}: no Vulkan adapter ({e}) and PATINA_REQUIRE_GPU=1; install Mesa's \
                     lavapipe (apt-get install mesa-vulkan-drivers libvulkan1)"
                );
            }
            // Straight to stderr: the test harness captures eprintln!, and a skip must show.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "NOTICE {what}: skipped, no Vulkan adapter ({e}); set PATINA_REQUIRE_GPU=1 to \
                 make this an error"
            );
            return None;
        }
    };
    let info = adapter.get_info();
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("patina-wgsl"),
        required_limits: adapter.limits(),
        ..Default::default()
    }))
    .unwrap_or_else(|e| panic!("{what}: device request failed on {}: {e}", info.name));
    Some(Gpu {
        device,
        queue,
        info,
    })
}

impl Gpu {
    /// Compiles `source`, panicking with the compiler's message on an error.
    pub fn pipeline(&self, source: &str, entry: &str) -> wgpu::ComputePipeline {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("patina"),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            });
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            });
        if let Some(e) = pollster::block_on(scope.pop()) {
            panic!("shader or pipeline error: {e}");
        }
        pipeline
    }

    /// Runs `pipeline` over `groups` workgroups (x, y) with `inputs` bound at 0..n (read-only
    /// storage) and an output buffer of `out_size` bytes at n; returns the output bytes.
    pub fn run(
        &self,
        pipeline: &wgpu::ComputePipeline,
        inputs: &[&[u8]],
        out_size: u64,
        groups: (u32, u32),
    ) -> Vec<u8> {
        use wgpu::util::DeviceExt;
        let buffers: Vec<wgpu::Buffer> = inputs
            .iter()
            .map(|bytes| {
                // Zero-length storage bindings are invalid; pad to one element.
                let data: &[u8] = if bytes.is_empty() { &[0; 16] } else { bytes };
                self.device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: None,
                        contents: data,
                        usage: wgpu::BufferUsages::STORAGE,
                    })
            })
            .collect();
        let out = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("out"),
            size: out_size,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("staging"),
            size: out_size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        entries.push(wgpu::BindGroupEntry {
            binding: inputs.len() as u32,
            resource: out.as_entire_binding(),
        });
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(groups.0, groups.1, 1);
        }
        enc.copy_buffer_to_buffer(&out, 0, &staging, 0, out_size);
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .expect("GPU poll failed");
        rx.recv()
            .expect("map callback dropped")
            .expect("mapping the output buffer failed");
        let bytes = slice.get_mapped_range().to_vec();
        staging.unmap();
        bytes
    }
}

/// Little-endian f32s of a byte slice.
pub fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}
