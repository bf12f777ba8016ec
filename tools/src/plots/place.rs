//! Labels placed clear of markers: candidate positions tried in order, each taken only
//! if its text box lies inside the chart and overlaps no marker or earlier label.

use super::axis::Axis;
use super::spec::{Anchor, Item};

/// Where labels go on a log-log chart: its plotting area in approximate pixels (the
/// caller's estimate of the renderer's layout), the markers and the labels placed so far
/// as boxes to keep clear of.
pub struct Placer<'a> {
    x: &'a Axis,
    y: &'a Axis,
    /// Width and height of the plotting area [px].
    plot: (f64, f64),
    /// (left, top, right, bottom) [px].
    taken: Vec<(f64, f64, f64, f64)>,
}

impl<'a> Placer<'a> {
    /// On the axes `x`, `y` (both log) over a plotting area of `plot` [px], with every
    /// marker of `items` taken.
    #[must_use]
    pub fn new(x: &'a Axis, y: &'a Axis, plot: (f64, f64), items: &[Item]) -> Self {
        let mut p = Self {
            x,
            y,
            plot,
            taken: Vec::new(),
        };
        for item in items {
            if let Item::Markers { points, marker } = item {
                for &at in points {
                    p.obstacle(at, f64::from(marker.size) + 2.0);
                }
            }
        }
        p
    }

    fn px(&self, (vx, vy): (f64, f64)) -> (f64, f64) {
        let frac = |v: f64, (lo, hi): (f64, f64)| (v / lo).ln() / (hi / lo).ln();
        (
            frac(vx, self.x.range) * self.plot.0,
            (1.0 - frac(vy, self.y.range)) * self.plot.1,
        )
    }

    /// Takes a square of half-side `r` [px] around `at`.
    pub fn obstacle(&mut self, at: (f64, f64), r: f64) {
        let (cx, cy) = self.px(at);
        self.taken.push((cx - r, cy - r, cx + r, cy + r));
    }

    /// The first of `candidates` (offset [px], anchor) whose text box lies inside the plot
    /// and clear of everything taken; takes it.
    pub fn place(
        &mut self,
        at: (f64, f64),
        text: &str,
        size: u32,
        candidates: &[((i32, i32), Anchor)],
    ) -> Option<((i32, i32), Anchor)> {
        let (cx, cy) = self.px(at);
        let (w, h) = (
            text.chars().count() as f64 * f64::from(size) * 0.56,
            f64::from(size) * 1.2,
        );
        for &(offset, anchor) in candidates {
            let (x0, y0) = (cx + f64::from(offset.0), cy + f64::from(offset.1));
            let left = match anchor {
                Anchor::Left => x0,
                Anchor::Right => x0 - w,
                Anchor::Centre => x0 - w / 2.0,
            };
            let b = (left, y0 - h / 2.0, left + w, y0 + h / 2.0);
            let inside = b.0 >= 0.0 && b.2 <= self.plot.0 && b.1 >= 0.0 && b.3 <= self.plot.1;
            let clear = self
                .taken
                .iter()
                .all(|t| b.2 < t.0 || b.0 > t.2 || b.3 < t.1 || b.1 > t.3);
            if inside && clear {
                self.taken.push(b);
                return Some((offset, anchor));
            }
        }
        None
    }
}
