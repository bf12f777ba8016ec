//! Draws a [`Figure`] into a PNG with plotters: the title, the legend strip under it, the
//! panels in a grid, the note under them. The axes show exactly the ticks of their
//! [`Axis`] (an [`AxisCoord`] gives plotters the key points); lines, markers and guides are
//! drawn in pixels on the plotting area, segment by segment (plotters fills a wide
//! polyline as one outline, which leaves holes where a curve doubles back), dashed along
//! their length on the screen.

use super::PlotError;
use super::axis::{Axis, Scale};
use super::spec::{Anchor, Figure, Item, Key, LegendEntry, Marker, Panel, Part, Shape};
use super::style::{self, FAMILY, LineStyle, MUTED, size};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// Writes `figure` as `<dir>/<file>.png`; returns the path.
///
/// # Errors
/// [`PlotError::Draw`] naming the file.
pub fn render(figure: &Figure, dir: &Path) -> std::result::Result<PathBuf, PlotError> {
    let path = dir.join(format!("{}.png", figure.file));
    let failed = |message: String| PlotError::Draw {
        path: path.clone(),
        message,
    };
    style::font_registered().map_err(|()| failed("the embedded font is invalid".into()))?;
    draw(figure, &path).map_err(|e| failed(e.to_string()))?;
    Ok(path)
}

fn text(px: u32) -> TextStyle<'static> {
    TextStyle::from((FAMILY, px).into_font())
}

fn draw(figure: &Figure, path: &Path) -> Result<()> {
    let root = BitMapBackend::new(path, figure.size).into_drawing_area();
    root.fill(&WHITE)?;
    // ab_glyph draws text about a quarter of its size above its anchor: keep clear of the top.
    let body = root
        .margin(14, 6, 10, 10)
        .titled(&figure.title, text(size::TITLE))?;
    let rows = legend_rows(&body, &figure.legend)?;
    let (legend, body) = body.split_vertically(rows.len() as i32 * 32 + 8);
    draw_legend(&legend, &rows)?;
    let body = match &figure.note {
        Some(note) => {
            let h = body.dim_in_pixel().1 as i32;
            let (panels, below) = body.split_vertically(h - 34);
            let (w, _) = below.dim_in_pixel();
            below.draw(&Text::new(
                note.clone(),
                (w as i32 / 2, 16),
                text(size::NOTE)
                    .color(&MUTED)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            ))?;
            panels
        }
        None => body,
    };
    let cols = figure.cols.max(1);
    let cells = body.split_evenly((figure.panels.len().div_ceil(cols).max(1), cols));
    for (panel, cell) in figure.panels.iter().zip(&cells) {
        draw_panel(cell, panel)?;
    }
    root.present()?;
    Ok(())
}

/// The legend entries in rows that fit the width, each row with its entries' widths.
fn legend_rows<'e>(
    area: &Area<'_>,
    entries: &'e [LegendEntry],
) -> Result<Vec<Vec<(&'e LegendEntry, i32)>>> {
    const KEY: i32 = 44;
    const GAP: i32 = 36;
    let width = area.dim_in_pixel().0 as i32 - 80;
    let style = text(size::LEGEND);
    let mut rows: Vec<Vec<(&LegendEntry, i32)>> = Vec::new();
    let mut used = 0;
    for e in entries {
        let w = KEY + area.estimate_text_size(&e.label, &style)?.0 as i32;
        match rows.last_mut() {
            Some(row) if used + GAP + w <= width => {
                row.push((e, w));
                used += GAP + w;
            }
            _ => {
                rows.push(vec![(e, w)]);
                used = w;
            }
        }
    }
    Ok(rows)
}

fn draw_legend(area: &Area<'_>, rows: &[Vec<(&LegendEntry, i32)>]) -> Result<()> {
    let style = text(size::LEGEND).pos(Pos::new(HPos::Left, VPos::Center));
    let width = area.dim_in_pixel().0 as i32;
    for (r, row) in rows.iter().enumerate() {
        let total: i32 = row.iter().map(|(_, w)| w).sum::<i32>() + 36 * (row.len() as i32 - 1);
        let y = 16 + 32 * r as i32;
        let mut x = ((width - total) / 2).max(0);
        for (e, w) in row {
            match e.key {
                Key::Line(l) => {
                    polyline(area, &[(x, y), (x + 36, y)], LineStyle { width: 3, ..l })?
                }
                Key::Marker(m) => marker(area, (x + 18, y), m)?,
                Key::Fill(c) => {
                    area.draw(&Rectangle::new([(x, y - 9), (x + 36, y + 9)], c.filled()))?;
                    area.draw(&Rectangle::new([(x, y - 9), (x + 36, y + 9)], style::GRID))?;
                }
            }
            area.draw(&Text::new(e.label.clone(), (x + 44, y), style.clone()))?;
            x += w + 36;
        }
    }
    Ok(())
}

fn draw_panel(cell: &Area<'_>, panel: &Panel) -> Result<()> {
    let area = if panel.title.is_empty() {
        cell.clone()
    } else {
        cell.titled(&panel.title, text(size::PANEL))?
    };
    let total: f64 = panel.parts.iter().map(|p| p.weight).sum();
    let width = f64::from(area.dim_in_pixel().0);
    let mut acc = 0.0;
    let breaks: Vec<i32> = panel
        .parts
        .iter()
        .take(panel.parts.len().saturating_sub(1))
        .map(|p| {
            acc += p.weight;
            (acc / total * width) as i32
        })
        .collect();
    let areas = area.split_by_breakpoints(breaks, Vec::<i32>::new());
    for (part, a) in panel.parts.iter().zip(&areas) {
        draw_part(a, part)?;
    }
    Ok(())
}

/// An axis as plotters sees it: its range, mapped linearly or logarithmically, with
/// exactly its ticks as the bold key points and its minor grid as the light ones.
#[derive(Clone, Debug)]
pub struct AxisCoord {
    lo: f64,
    hi: f64,
    log: bool,
    major: Vec<f64>,
    minor: Vec<f64>,
}

impl AxisCoord {
    fn of(a: &Axis) -> Self {
        Self {
            lo: a.range.0,
            hi: a.range.1,
            log: a.scale == Scale::Log,
            major: a.tick_values(),
            minor: a.minor.clone(),
        }
    }

    /// Where `v` falls between lo (0) and hi (1), clamped to the range.
    fn fraction(&self, v: f64) -> f64 {
        let v = if v.is_nan() {
            self.lo
        } else {
            v.clamp(self.lo, self.hi)
        };
        let f = if self.log {
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        if f.is_finite() { f } else { 0.0 }
    }
}

impl Ranged for AxisCoord {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let span = f64::from(limit.1 - limit.0);
        limit.0 + (self.fraction(*v) * span).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

fn draw_part(area: &Area<'_>, part: &Part) -> Result<()> {
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(10)
        .margin_right(22)
        .x_label_area_size(if part.x.ticks.is_empty() { 12 } else { 54 })
        .y_label_area_size(if part.y.label.is_empty() { 56 } else { 88 });
    if let Some(s) = &part.subtitle {
        builder.caption(s, text(size::SUBTITLE).color(&MUTED));
    }
    let mut chart = builder.build_cartesian_2d(AxisCoord::of(&part.x), AxisCoord::of(&part.y))?;
    let plot = chart.plotting_area().strip_coord_spec();
    let base = chart.plotting_area().get_base_pixel();
    let coord = chart.as_coord_spec().clone();
    let px = |p: (f64, f64)| {
        let (x, y) = coord.translate(&p);
        (x - base.0, y - base.1)
    };
    let full_height = |y: (f64, f64)| y.0 <= part.y.range.0 && y.1 >= part.y.range.1;
    for item in &part.items {
        if let Item::Rect {
            x,
            y,
            fill: Some(fill),
            ..
        } = item
            && full_height(*y)
        {
            plot.draw(&Rectangle::new(
                [px((x.0, y.0)), px((x.1, y.1))],
                fill.filled(),
            ))?;
        }
    }
    let (fx, fy) = (
        |v: &f64| part.x.label_at(*v).to_owned(),
        |v: &f64| part.y.label_at(*v).to_owned(),
    );
    chart
        .configure_mesh()
        .x_desc(&part.x.label)
        .y_desc(&part.y.label)
        .label_style(text(size::TICK))
        .axis_desc_style(text(size::AXIS))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .bold_line_style(style::GRID)
        .light_line_style(style::GRID_MINOR)
        .draw()?;
    for item in &part.items {
        match item {
            Item::Line { points, style } => {
                let pts: Vec<(i32, i32)> = points.iter().map(|&p| px(p)).collect();
                polyline(&plot, &pts, *style)?;
            }
            Item::Markers { points, marker: m } => {
                for &p in points {
                    marker(&plot, px(p), *m)?;
                }
            }
            Item::HLine { y, x, style } => {
                let (a, b) = x.unwrap_or(part.x.range);
                polyline(&plot, &[px((a, *y)), px((b, *y))], *style)?;
            }
            Item::VLine { x, style } => {
                let (a, b) = part.y.range;
                polyline(&plot, &[px((*x, a)), px((*x, b))], *style)?;
            }
            Item::Rect {
                x,
                y,
                fill,
                outline,
            } => {
                let corners = [px((x.0, y.0)), px((x.1, y.1))];
                if let Some(fill) = fill
                    && !full_height(*y)
                {
                    plot.draw(&Rectangle::new(corners, fill.filled()))?;
                }
                if let Some((c, w)) = outline {
                    plot.draw(&Rectangle::new(corners, c.stroke_width(*w)))?;
                }
            }
            Item::Text {
                at,
                offset,
                text: t,
                size: s,
                colour,
                anchor,
            } => {
                let h = match anchor {
                    Anchor::Left => HPos::Left,
                    Anchor::Right => HPos::Right,
                    Anchor::Centre => HPos::Center,
                };
                let (x, y) = px(*at);
                plot.draw(&Text::new(
                    t.clone(),
                    (x + offset.0, y + offset.1),
                    text(*s).color(colour).pos(Pos::new(h, VPos::Center)),
                ))?;
            }
        }
    }
    Ok(())
}

/// A polyline through `pts` [px] in `style`, dashed along its length.
fn polyline(area: &Area<'_>, pts: &[(i32, i32)], style: LineStyle) -> Result<()> {
    let pattern = style.dash.pattern();
    let stroke = style.colour.stroke_width(style.width);
    let segment = |a: (f64, f64), b: (f64, f64)| {
        PathElement::new(
            [
                (a.0.round() as i32, a.1.round() as i32),
                (b.0.round() as i32, b.1.round() as i32),
            ],
            stroke,
        )
    };
    // Position in the dash pattern: which entry, and how far into it [px].
    let (mut entry, mut into) = (0usize, 0.0f64);
    for w in pts.windows(2) {
        let (a, b) = (
            (f64::from(w[0].0), f64::from(w[0].1)),
            (f64::from(w[1].0), f64::from(w[1].1)),
        );
        let length = (b.0 - a.0).hypot(b.1 - a.1);
        if length == 0.0 {
            continue;
        }
        if pattern.is_empty() {
            area.draw(&segment(a, b))?;
            continue;
        }
        let at = |s: f64| {
            (
                a.0 + (b.0 - a.0) * s / length,
                a.1 + (b.1 - a.1) * s / length,
            )
        };
        let mut done = 0.0;
        while done < length {
            let step = (pattern[entry] - into).min(length - done);
            if entry % 2 == 0 {
                area.draw(&segment(at(done), at(done + step)))?;
            }
            done += step;
            into += step;
            if into >= pattern[entry] - 1e-9 {
                entry = (entry + 1) % pattern.len();
                into = 0.0;
            }
        }
    }
    Ok(())
}

/// `m` centred at `c` [px]; an outline marker is filled white first, so that it reads
/// as open over lines and other markers.
fn marker(area: &Area<'_>, c: (i32, i32), m: Marker) -> Result<()> {
    let r = m.size as i32;
    let rf = f64::from(m.size);
    let at = |dx: f64, dy: f64| (c.0 + dx.round() as i32, c.1 + dy.round() as i32);
    let outline: Vec<(i32, i32)> = match m.shape {
        Shape::Circle => {
            if m.filled {
                area.draw(&Circle::new(c, m.size, m.colour.filled()))?;
            } else {
                area.draw(&Circle::new(c, m.size, WHITE.filled()))?;
                area.draw(&Circle::new(c, m.size, m.colour.stroke_width(2)))?;
            }
            return Ok(());
        }
        Shape::Square => vec![at(-rf, -rf), at(rf, -rf), at(rf, rf), at(-rf, rf)],
        Shape::TriangleUp => vec![at(0.0, -rf * 1.15), at(rf, rf * 0.8), at(-rf, rf * 0.8)],
        Shape::TriangleRight => vec![at(rf * 1.15, 0.0), at(-rf * 0.8, rf), at(-rf * 0.8, -rf)],
        Shape::Star => (0..10)
            .map(|k| {
                let angle = std::f64::consts::PI * (f64::from(k) / 5.0 - 0.5);
                let radius = if k % 2 == 0 { rf * 1.3 } else { rf * 0.55 };
                at(radius * angle.cos(), radius * angle.sin())
            })
            .collect(),
    };
    let fill = if m.filled { m.colour } else { WHITE };
    area.draw(&Polygon::new(outline.clone(), fill.filled()))?;
    let mut closed = outline.clone();
    closed.push(outline[0]);
    if !m.filled || r > 6 {
        let edge = if m.filled { BLACK } else { m.colour };
        area.draw(&PathElement::new(closed, edge.stroke_width(2)))?;
    }
    Ok(())
}
