//! The look every figure shares: the embedded font, text sizes, the series colours and
//! dash patterns, grid colours.

use plotters::style::{FontStyle, RGBColor, register_font};
use std::sync::OnceLock;

/// DejaVu Sans, see `assets/DejaVuSans-LICENSE.txt`.
const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
/// The family name the font is registered under.
pub const FAMILY: &str = "sans-serif";

/// Text sizes [px].
pub mod size {
    /// The figure's title.
    pub const TITLE: u32 = 30;
    /// A panel's title.
    pub const PANEL: u32 = 22;
    /// A panel part's subtitle.
    pub const SUBTITLE: u32 = 17;
    /// An axis label.
    pub const AXIS: u32 = 19;
    /// Tick labels.
    pub const TICK: u32 = 17;
    /// Legend entries.
    pub const LEGEND: u32 = 19;
    /// The note under the panels, annotations.
    pub const NOTE: u32 = 16;
}

/// Paul Tol's high-contrast scheme (dark blue, red, yellow: three distinct greys when
/// printed in greyscale, safe for colour-vision deficiencies), then black and grey.
pub const SERIES: [RGBColor; 5] = [
    RGBColor(0, 68, 136),
    RGBColor(187, 85, 102),
    RGBColor(221, 170, 51),
    RGBColor(0, 0, 0),
    RGBColor(119, 119, 119),
];

/// A line's dash pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dash {
    /// Unbroken.
    Solid,
    /// Long dashes.
    Dashed,
    /// Short dots.
    Dotted,
    /// Dash, dot.
    DashDot,
}

impl Dash {
    /// On, off, on, off… lengths [px]; empty for a solid line.
    #[must_use]
    pub fn pattern(self) -> &'static [f64] {
        match self {
            Self::Solid => &[],
            Self::Dashed => &[14.0, 7.0],
            Self::Dotted => &[3.0, 5.0],
            Self::DashDot => &[12.0, 5.0, 3.0, 5.0],
        }
    }
}

/// Series `i`'s dash: solid, dashed, solid (the light one), dash-dot, dotted.
pub const DASHES: [Dash; 5] = [
    Dash::Solid,
    Dash::Dashed,
    Dash::Solid,
    Dash::DashDot,
    Dash::Dotted,
];

/// A line's colour, width [px] and dash.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineStyle {
    /// Colour.
    pub colour: RGBColor,
    /// Width [px].
    pub width: u32,
    /// Dash pattern.
    pub dash: Dash,
}

impl LineStyle {
    /// Series `i` of a figure.
    #[must_use]
    pub fn series(i: usize) -> Self {
        Self {
            colour: SERIES[i % SERIES.len()],
            width: 2,
            dash: DASHES[i % DASHES.len()],
        }
    }

    /// A thin guide line (limits, thresholds) in `colour`.
    #[must_use]
    pub fn guide(colour: RGBColor, dash: Dash) -> Self {
        Self {
            colour,
            width: 2,
            dash,
        }
    }
}

/// The major grid.
pub const GRID: RGBColor = RGBColor(200, 200, 200);
/// The minor grid.
pub const GRID_MINOR: RGBColor = RGBColor(235, 235, 235);
/// Secondary text (subtitles, notes).
pub const MUTED: RGBColor = RGBColor(90, 90, 90);
/// The shading of the start-up transient, outside Table 1's window.
pub const SHADE: RGBColor = RGBColor(238, 238, 238);

/// Registers the embedded font with plotters, once per process.
///
/// # Errors
/// If the embedded font cannot be read.
pub(crate) fn font_registered() -> Result<(), ()> {
    static REGISTERED: OnceLock<Result<(), ()>> = OnceLock::new();
    *REGISTERED.get_or_init(|| register_font(FAMILY, FontStyle::Normal, FONT).map_err(|_| ()))
}
