//! The example app (`docs/bevy.md`): a player character on the mannequin, steered with the
//! keyboard (W/S speed, A/D turn, 1-7 style) or a gamepad, and a crowd of 24 on CesiumMan,
//! with a follow camera and a line of DFN timing.
//!
//! `cargo run --release` in `examples/bevy` (the shared rigs from `DFN_ASSETS_DIR`, default
//! `../shared/assets`; without them the crowd also wears the mannequin). `--screenshot FILE`
//! saves a screenshot after 4 s and exits.

use bevy::asset::io::AssetSourceBuilder;
use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, save_to_disk};
use dfn_bevy::dfn_plugin::{DfnCharacter, DfnPlugin, DfnStats, DfnSteering};
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Component)]
struct Player;

#[derive(Component)]
struct Hud;

/// A crowd member walking the corners of a square (world `[x, z]`), one after the other.
#[derive(Component)]
struct Wander {
    corners: [[f32; 2]; 4],
    next: usize,
}

#[derive(Resource)]
struct Shot(Option<PathBuf>, f32);

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut shot = None;
    while let Some(a) = args.next() {
        if a == "--screenshot" {
            shot = args.next().map(PathBuf::from);
        }
    }
    let mut app = App::new();
    // Two asset sources: the repository (the mannequin) and the shared test rigs.
    app.register_asset_source(
        "rigs",
        AssetSourceBuilder::platform_default(&rigs_dir().display().to_string(), None),
    );
    app.add_plugins(DefaultPlugins.set(AssetPlugin {
        file_path: repo().display().to_string(),
        ..default()
    }))
    .add_plugins(DfnPlugin)
    .insert_resource(Shot(shot, 0.0))
    .add_systems(Startup, setup)
    .add_systems(Update, (steer, wander, follow, hud, screenshot))
    .run();
}

/// The shared test rigs (`DFN_ASSETS_DIR`, default `../shared/assets`), their `gltf/` folder.
fn rigs_dir() -> PathBuf {
    std::env::var_os("DFN_ASSETS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("../shared/assets"))
        .join("gltf")
}

fn setup(
    mut commands: Commands,
    assets: Res<AssetServer>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let model = Arc::new(
        dfn::Model::load(repo().join("assets/models/dfn-control.dfn")).expect("the bundled model"),
    );
    let mannequin = "assets/mannequin.glb".to_string();
    let crowd_rig = if rigs_dir().join("CesiumMan/CesiumMan.glb").is_file() {
        "rigs://CesiumMan/CesiumMan.glb".to_string()
    } else {
        mannequin.clone()
    };
    let scene = |path: &str| {
        bevy::world_serialization::WorldAssetRoot(
            assets.load(bevy::gltf::GltfAssetLabel::Scene(0).from_asset(path.to_string())),
        )
    };
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::default().mesh().size(200.0, 200.0))),
        MeshMaterial3d(materials.add(Color::srgb(0.35, 0.4, 0.35))),
    ));
    commands.spawn((
        DirectionalLight {
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::from_xyz(4.0, 8.0, 3.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    let walk = model.style_index("walk");
    commands.spawn((
        Player,
        DfnCharacter {
            model: model.clone(),
            seed_state: None,
            rng_seed: 1,
            control: dfn::Control {
                style: walk,
                ..dfn::Control::NONE
            },
        },
        scene(&mannequin),
        Transform::default(),
    ));
    let styles = model.control().map_or(0, |c| c.styles.len());
    for i in 0..24 {
        let (x, z) = ((i % 6) as f32 * 2.5 - 6.0, (i / 6) as f32 * 2.5 + 4.0);
        // Every fourth one walks a 4 m square; the others move freely in one style each.
        let wanders = i % 4 == 0 && walk.is_some();
        let mut e = commands.spawn((
            DfnCharacter {
                model: model.clone(),
                seed_state: None,
                rng_seed: 100 + i as u64,
                control: dfn::Control {
                    style: if wanders {
                        walk
                    } else {
                        (styles > 0).then_some(i % styles)
                    },
                    ..dfn::Control::NONE
                },
            },
            scene(&crowd_rig),
            Transform::from_xyz(x, 0.0, z),
        ));
        if wanders {
            e.insert(Wander {
                corners: [[x, z + 4.0], [x + 4.0, z + 4.0], [x + 4.0, z], [x, z]],
                next: 0,
            });
        }
    }
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(0.0, 2.5, -5.0).looking_at(Vec3::new(0.0, 1.0, 0.0), Vec3::Y),
    ));
    commands.spawn((
        Hud,
        Text::new(""),
        TextFont {
            font_size: FontSize::Px(16.0),
            ..default()
        },
        Node {
            position_type: PositionType::Absolute,
            top: Val::Px(8.0),
            left: Val::Px(8.0),
            ..default()
        },
    ));
}

/// W/S: speed up and down (0-1.6 m/s), A/D: turn, 1-7: style; a gamepad's left stick too.
fn steer(
    keys: Res<ButtonInput<KeyCode>>,
    pads: Query<&Gamepad>,
    mut player: Query<&mut DfnCharacter, With<Player>>,
    mut speed: Local<f32>,
) {
    let Ok(mut c) = player.single_mut() else {
        return;
    };
    let mut turn = 0.0;
    if keys.pressed(KeyCode::KeyW) {
        *speed = (*speed + 0.02).min(1.6);
    }
    if keys.pressed(KeyCode::KeyS) {
        *speed = (*speed - 0.02).max(0.0);
    }
    if keys.pressed(KeyCode::KeyA) {
        turn += 1.0;
    }
    if keys.pressed(KeyCode::KeyD) {
        turn -= 1.0;
    }
    for pad in &pads {
        let stick = pad.left_stick();
        if stick.length() > 0.2 {
            *speed = stick.y.max(0.0) * 1.6;
            turn = -stick.x;
        }
    }
    let keys_1_7 = [
        KeyCode::Digit1,
        KeyCode::Digit2,
        KeyCode::Digit3,
        KeyCode::Digit4,
        KeyCode::Digit5,
        KeyCode::Digit6,
        KeyCode::Digit7,
    ];
    let styles = c.model.control().map_or(0, |k| k.styles.len());
    let mut control = c.control;
    for (i, k) in keys_1_7.iter().enumerate() {
        if i < styles && keys.just_pressed(*k) {
            control.style = Some(i);
        }
    }
    control.velocity = (*speed > 0.05).then_some([0.0, *speed]);
    control.turn = (turn != 0.0).then_some(turn);
    if control != c.control {
        c.control = control;
    }
}

/// Steer each wanderer to its next corner once it is within 0.7 m of the current one.
fn wander(
    mut walkers: Query<(&Transform, &mut Wander, Option<&mut DfnSteering>, Entity)>,
    mut commands: Commands,
) {
    for (t, mut w, steering, e) in &mut walkers {
        let [x, z] = w.corners[w.next];
        if Vec2::new(t.translation.x - x, t.translation.z - z).length() < 0.7 {
            w.next = (w.next + 1) % w.corners.len();
        }
        let want = DfnSteering(dfn::Steering::Toward {
            target: w.corners[w.next],
            speed: 1.1,
        });
        match steering {
            Some(mut s) if *s != want => *s = want,
            Some(_) => {}
            None => {
                commands.entity(e).insert(want);
            }
        }
    }
}

fn follow(
    player: Query<&Transform, (With<Player>, Without<Camera3d>)>,
    mut cam: Query<&mut Transform, With<Camera3d>>,
) {
    let (Ok(p), Ok(mut c)) = (player.single(), cam.single_mut()) else {
        return;
    };
    // The character faces its local +Z (Bevy's `back`): the camera sits 5 m behind it.
    let behind = p.translation - p.back().as_vec3() * 5.0 + Vec3::Y * 2.5;
    c.translation = c.translation.lerp(behind, 0.05);
    c.look_at(p.translation + Vec3::Y, Vec3::Y);
}

fn hud(stats: Res<DfnStats>, mut text: Query<&mut Text, With<Hud>>) {
    if let Ok(mut t) = text.single_mut() {
        t.0 = format!(
            "DFN {:.2} ms this frame, {} ticks (total {}) | W/S speed, A/D turn, 1-7 style",
            stats.frame_seconds * 1e3,
            stats.ticks,
            stats.total_ticks
        );
    }
}

fn screenshot(
    mut commands: Commands,
    time: Res<Time>,
    mut shot: ResMut<Shot>,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(path) = shot.0.clone() else {
        return;
    };
    shot.1 += time.delta_secs();
    if shot.1 > 4.0 && shot.1 - time.delta_secs() <= 4.0 {
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(path));
    }
    if shot.1 > 5.0 {
        exit.write(AppExit::Success);
    }
}
