//! A Bevy app that renders into an image without a window, and reads it back: shared by the
//! statue example and the comparison tests (`#[path]`-included).

use std::sync::{Arc, Mutex};

use bevy::app::PluginsState;
use bevy::asset::RenderAssetUsages;
use bevy::prelude::*;
use bevy::render::gpu_readback::{Readback, ReadbackComplete};
use bevy::render::render_resource::{TextureFormat, TextureUsages};
use bevy::render::settings::{Backends, WgpuSettings};
use bevy::render::RenderPlugin;
use bevy::window::ExitCondition;
use patina_bevy::PatinaPlugin;

/// True when a Vulkan adapter exists; otherwise a notice (or, with `PATINA_REQUIRE_GPU=1`, a
/// panic). Bevy's renderer would panic on its own without one; asking wgpu first lets a test
/// skip on a machine without Vulkan.
pub fn vulkan_available(what: &str) -> bool {
    let require = std::env::var("PATINA_REQUIRE_GPU").is_ok_and(|v| v == "1");
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = wgpu::Backends::VULKAN;
    let instance = wgpu::Instance::new(desc);
    match bevy::tasks::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default())) {
        Ok(_) => true,
        Err(e) if require => panic!(
            "{what}: no Vulkan adapter ({e}) and PATINA_REQUIRE_GPU=1; install Mesa's lavapipe \
             (apt-get install mesa-vulkan-drivers libvulkan1)"
        ),
        Err(e) => {
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "NOTICE {what}: skipped, no Vulkan adapter ({e}); set PATINA_REQUIRE_GPU=1 to \
                 make this an error"
            );
            false
        }
    }
}

/// Bevy's default plugins without a window, with [`PatinaPlugin`], finished and ready for a
/// scene; on Vulkan alone if `vulkan_only` (the tests, which ask for an adapter first), else on
/// the backends Bevy picks. Pipelines compile when first needed, on this thread: the first
/// frame that shows a mesh is complete, and lavapipe has no compile threads to crash at exit.
pub fn headless_app(vulkan_only: bool) -> App {
    let mut app = App::new();
    app.add_plugins((
        DefaultPlugins
            .set(WindowPlugin {
                primary_window: None,
                exit_condition: ExitCondition::DontExit,
                close_when_requested: false,
                ..default()
            })
            .set(RenderPlugin {
                render_creation: WgpuSettings {
                    backends: vulkan_only
                        .then_some(Backends::VULKAN)
                        .or(WgpuSettings::default().backends),
                    ..default()
                }
                .into(),
                synchronous_pipeline_compilation: true,
                ..default()
            }),
        PatinaPlugin,
    ));
    // The renderer is created asynchronously; the app can only be finished once it exists.
    while app.plugins_state() == PluginsState::Adding {
        bevy::tasks::tick_global_task_pools_on_main_thread();
    }
    app.finish();
    app.cleanup();
    app
}

/// A `width × height` render target of `format` that can be read back. Its rows need no
/// padding when they are a multiple of 256 bytes (readback's row alignment).
pub fn render_target(
    world: &mut World,
    width: u32,
    height: u32,
    format: TextureFormat,
) -> Handle<Image> {
    let mut target = Image::new_target_texture(width, height, format, None);
    target.texture_descriptor.usage |= TextureUsages::COPY_SRC;
    target.asset_usage = RenderAssetUsages::RENDER_WORLD;
    world.resource_mut::<Assets<Image>>().add(target)
}

/// Reads `target` back after every update: returns the bytes of the first frame for which
/// `done(previous, latest)` holds, or `None` after `max_frames` updates.
pub fn render_until(
    app: &mut App,
    target: Handle<Image>,
    max_frames: usize,
    done: impl Fn(&[Vec<u8>]) -> bool,
) -> Option<Vec<u8>> {
    let frames: Arc<Mutex<Vec<Vec<u8>>>> = Arc::default();
    let sink = frames.clone();
    app.world_mut()
        .spawn(Readback::texture(target))
        .observe(move |ev: On<ReadbackComplete>| sink.lock().unwrap().push(ev.data.clone()));
    for _ in 0..max_frames {
        app.update();
        let frames = frames.lock().unwrap();
        if done(&frames) {
            return frames.last().cloned();
        }
    }
    None
}

/// `Rgba32Float` readback bytes as texels, rows top first.
pub fn float_texels(bytes: &[u8], width: u32, height: u32) -> Vec<[f32; 4]> {
    assert_eq!(bytes.len(), (width * height * 16) as usize, "readback size");
    bytes
        .chunks_exact(16)
        .map(|t| {
            core::array::from_fn(|c| f32::from_le_bytes(t[4 * c..4 * c + 4].try_into().unwrap()))
        })
        .collect()
}
