//! Tiny PNG plotting for evaluation figures: line charts (axes, ticks, bands, legend by
//! colour), scatter plots, stick-figure filmstrips and top views of ground trajectories.
//!
//! Everything is drawn into an RGB [`Canvas`] with integer pixel operations and written with
//! the `png` crate. Text uses a built-in 5x7 bitmap font, so no font crate is needed. One
//! module per part: the canvas and colours, the font, charts, filmstrips, top views.

mod canvas;
mod chart;
mod filmstrip;
mod font;
mod topview;

pub use canvas::{BLACK, Canvas, GREY, GRID, PALETTE, Rgb, WHITE, palette};
pub use chart::{Band, Chart, Mark, Series, nice_step, tick_label};
pub use filmstrip::{FilmRow, LEFT, MIDDLE, RIGHT, StickSkeleton, View, filmstrip};
pub use font::text_width;
pub use topview::{Track, top_view};
