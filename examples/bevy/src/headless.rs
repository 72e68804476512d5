//! An app without a window or GPU that runs the plugin on glTF rigs: what the tests and the
//! cost measurement (`src/bin/cost.rs`) use. Not part of the plugin a game copies.

use crate::dfn_plugin::DfnPlugin;
use bevy::app::ScheduleRunnerPlugin;
use bevy::asset::AssetPlugin;
use bevy::gltf::GltfPlugin;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy::world_serialization::WorldSerializationPlugin;
use std::time::Duration;

/// `MinimalPlugins`, assets from `assets` (a directory), the glTF scene plugins and
/// [`DfnPlugin`], each update advancing time by `frame` seconds.
pub fn app(assets: &str, frame: f64) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins.set(ScheduleRunnerPlugin::run_once()),
        AssetPlugin {
            file_path: assets.to_string(),
            ..default()
        },
        bevy::transform::TransformPlugin,
        bevy::image::ImagePlugin::default(),
        bevy::mesh::MeshPlugin,
        bevy::animation::AnimationPlugin,
        WorldSerializationPlugin,
        GltfPlugin::default(),
        DfnPlugin,
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        frame,
    )));
    app.finish();
    app.cleanup();
    app
}

/// The repository's root (the bundled model and `assets/mannequin.glb` are below it).
pub fn repo() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}
