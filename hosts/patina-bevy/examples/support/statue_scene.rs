//! The camera and the sun of `examples/scenes/statue.toml` in Bevy's terms: shared by the statue
//! example and the statue test (`#[path]`-included).

use bevy::light::CascadeShadowConfigBuilder;
use bevy::prelude::*;

/// The camera: eye, target and vertical field of view.
pub const EYE: Vec3 = Vec3::new(1.6, 1.35, 4.2);
pub const TARGET: Vec3 = Vec3::new(0.0, 0.92, 0.0);
pub const VFOV_DEGREES: f32 = 30.0;
/// The sun: the direction its light travels, and its irradiance (W/m², linear RGB).
pub const SUN_DIRECTION: Vec3 = Vec3::new(-0.5, -0.7, -0.5);
pub const SUN_IRRADIANCE: [f32; 3] = [3.2, 3.0, 2.7];

/// Spawns the sun, its irradiance times `scale`, with one shadow cascade over the statue.
///
/// Bevy's directional light is colour × illuminance: the largest channel is the illuminance,
/// the colour the ratios. At an exposure of 1 (EV100 = -log2 1.2) Bevy's radiance is then in
/// the reference tracer's units.
pub fn spawn_sun(world: &mut World, scale: f32) {
    let [r, g, b] = SUN_IRRADIANCE.map(|c| c * scale);
    world.spawn((
        DirectionalLight {
            illuminance: r,
            color: Color::linear_rgb(1.0, g / r, b / r),
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::default().looking_to(SUN_DIRECTION.normalize(), Vec3::Y),
        CascadeShadowConfigBuilder {
            num_cascades: 1,
            minimum_distance: 2.5,
            maximum_distance: 6.5,
            first_cascade_far_bound: 6.5,
            overlap_proportion: 0.0,
        }
        .build(),
    ));
}
