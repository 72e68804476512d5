//! The DFN Bevy plugin example (`docs/bevy.md`): the plugin module, [`dfn_plugin`], which a
//! game copies, and the example app in `src/main.rs`.

pub mod dfn_plugin;
