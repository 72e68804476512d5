//! The DFN Bevy plugin example (`docs/bevy.md`): the plugin module, [`dfn_plugin`], which a
//! game copies, the example app in `src/main.rs`, and a headless app for tests and
//! measurement ([`headless`]).

pub mod dfn_plugin;
pub mod headless;
