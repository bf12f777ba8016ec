//! What a figure shows, as data: its title, legend, panels, their axes and what is drawn
//! on them, in the axes' SI units. The builders (`paper`, `crate::sweep::pareto`,
//! `crate::sweep::gains`) make these; `render` draws them; tests read them.

use super::axis::Axis;
use super::style::LineStyle;
use plotters::style::RGBColor;

/// One PNG.
#[derive(Clone, Debug)]
pub struct Figure {
    /// File stem (`<file>.png`).
    pub file: String,
    /// Title, above the legend.
    pub title: String,
    /// Width and height [px].
    pub size: (u32, u32),
    /// The legend: one strip under the title, off the data.
    pub legend: Vec<LegendEntry>,
    /// Panels per row.
    pub cols: usize,
    /// The panels, row by row.
    pub panels: Vec<Panel>,
    /// A line under the panels (what the marks mean), if any.
    pub note: Option<String>,
}

/// A legend entry: its key and text.
#[derive(Clone, Debug, PartialEq)]
pub struct LegendEntry {
    /// What it looks like.
    pub key: Key,
    /// What it is.
    pub label: String,
}

/// A legend entry's key.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Key {
    /// A line.
    Line(LineStyle),
    /// A marker.
    Marker(Marker),
    /// A filled box.
    Fill(RGBColor),
}

/// A titled panel: one chart, or a few side by side sharing the title (a time axis broken
/// at the start of Table 1's window, the colour bar of a map).
#[derive(Clone, Debug)]
pub struct Panel {
    /// Title, above the parts.
    pub title: String,
    /// The charts, left to right.
    pub parts: Vec<Part>,
}

/// One chart: its axes and what is on them.
#[derive(Clone, Debug)]
pub struct Part {
    /// Its share of the panel's width.
    pub weight: f64,
    /// A line above the chart (its time range, what it shows), if any.
    pub subtitle: Option<String>,
    /// x axis.
    pub x: Axis,
    /// y axis.
    pub y: Axis,
    /// What is drawn, in order.
    pub items: Vec<Item>,
}

/// Something drawn on a chart, in its axes' units.
#[derive(Clone, Debug)]
pub enum Item {
    /// A polyline.
    Line {
        /// The points.
        points: Vec<(f64, f64)>,
        /// Its style.
        style: LineStyle,
    },
    /// Markers.
    Markers {
        /// Where.
        points: Vec<(f64, f64)>,
        /// What.
        marker: Marker,
    },
    /// A horizontal line at `y`, over `x` (the whole axis if `None`).
    HLine {
        /// Height.
        y: f64,
        /// From, to.
        x: Option<(f64, f64)>,
        /// Style.
        style: LineStyle,
    },
    /// A vertical line at `x` over the whole y axis.
    VLine {
        /// Position.
        x: f64,
        /// Style.
        style: LineStyle,
    },
    /// A box filled with `fill` (if any; and outlined if `outline`), drawn under the grid
    /// when it spans the whole height (shading), else over it.
    Rect {
        /// From, to on x.
        x: (f64, f64),
        /// From, to on y.
        y: (f64, f64),
        /// Fill.
        fill: Option<RGBColor>,
        /// Outline colour and width [px].
        outline: Option<(RGBColor, u32)>,
    },
    /// Text at a point, shifted by `offset` [px].
    Text {
        /// The point.
        at: (f64, f64),
        /// Shift [px] (right, down).
        offset: (i32, i32),
        /// The text.
        text: String,
        /// Size [px].
        size: u32,
        /// Colour.
        colour: RGBColor,
        /// Where the point is on the text.
        anchor: Anchor,
    },
}

/// Where a text's reference point is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Anchor {
    /// Left end, middle height.
    Left,
    /// Right end, middle height.
    Right,
    /// Centre.
    Centre,
}

/// A marker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Marker {
    /// Shape.
    pub shape: Shape,
    /// Radius [px].
    pub size: u32,
    /// Colour.
    pub colour: RGBColor,
    /// Filled, or an outline.
    pub filled: bool,
}

/// A marker's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// ●
    Circle,
    /// ■
    Square,
    /// ▲
    TriangleUp,
    /// ▶
    TriangleRight,
    /// ★
    Star,
}

impl Figure {
    /// Every part of every panel.
    pub fn parts(&self) -> impl Iterator<Item = &Part> {
        self.panels.iter().flat_map(|p| p.parts.iter())
    }
}

impl Part {
    /// A part of weight 1 without subtitle or items.
    #[must_use]
    pub fn new(x: Axis, y: Axis) -> Self {
        Self {
            weight: 1.0,
            subtitle: None,
            x,
            y,
            items: Vec::new(),
        }
    }
}
