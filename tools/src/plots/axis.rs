//! Axes a reader can read: the range and scale, the labelled ticks, the minor grid, and
//! the label with its unit. Values stay in SI units; a linear axis, or a log axis spanning
//! less than [`WIDE_DECADES`], shows them with an SI prefix chosen so that its labels are
//! plain numbers ("0.2", "50"), never exponent forms; a wider log axis labels its decades
//! "10⁻³".

/// Linear or logarithmic (base 10).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    /// Linear.
    Linear,
    /// Base-10 logarithmic.
    Log,
}

/// A labelled tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Tick {
    /// Where, in the axis's SI unit.
    pub value: f64,
    /// Its label, in the axis's display unit.
    pub label: String,
}

/// One axis of a chart.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// The quantity and its display unit, e.g. "p_d − p_c [mm]".
    pub label: String,
    /// The shown range [lo, hi], SI unit (lo > 0 on a log axis).
    pub range: (f64, f64),
    /// Linear or log.
    pub scale: Scale,
    /// The labelled ticks, inside the range, increasing.
    pub ticks: Vec<Tick>,
    /// Unlabelled grid positions, inside the range.
    pub minor: Vec<f64>,
}

/// A log axis spanning this many decades or more labels its decades ("10⁻³").
pub const WIDE_DECADES: f64 = 2.5;

/// The SI prefix for a largest magnitude `max_abs`: the factor to the display unit and
/// the prefix, the smallest step of 10³ (up to nano) that makes `max_abs` at least 1.
#[must_use]
pub fn si_prefix(max_abs: f64) -> (f64, &'static str) {
    const PREFIXES: [(f64, &str); 4] = [(1.0, ""), (1e3, "m"), (1e6, "µ"), (1e9, "n")];
    if !(max_abs.is_finite() && max_abs > 0.0) {
        return PREFIXES[0];
    }
    PREFIXES
        .into_iter()
        .find(|(f, _)| max_abs * f >= 1.0)
        .unwrap_or(PREFIXES[3])
}

/// A tick step of 1, 2, 2.5 or 5 × 10ᵏ giving about `target` intervals over `span`.
#[must_use]
pub fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span.abs() / target.max(1) as f64;
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let magnitude = 10f64.powf(raw.log10().floor());
    let m = raw / magnitude;
    let nice = [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .find(|&n| m <= n * (1.0 + 1e-9))
        .unwrap_or(10.0);
    nice * magnitude
}

/// `v` as a plain number with the decimals that `step` needs, a true minus sign and no
/// negative zero.
#[must_use]
pub fn plain(v: f64, step: f64) -> String {
    let decimals = if step > 0.0 && step.is_finite() {
        // Enough for the step's own digits: 0.25 needs 2, 0.5 needs 1, 20 needs 0.
        (0..=9)
            .find(|&d| {
                let scaled = step * 10f64.powi(d);
                (scaled - scaled.round()).abs() < 1e-6 * scaled.max(1.0)
            })
            .unwrap_or(9) as usize
    } else {
        3
    };
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        return "0".into();
    }
    match s.strip_prefix('-') {
        Some(rest) => format!("−{rest}"),
        None => s,
    }
}

/// "10" with `k` as a superscript: 10⁻³, 10⁰, 10².
#[must_use]
pub fn decade(k: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("10");
    if k < 0 {
        s.push('⁻');
    }
    for c in k.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

impl Axis {
    /// A linear axis over [lo, hi] (SI) for `quantity` in `unit`, about six labelled
    /// ticks; with `prefix_for` a magnitude, shown in the SI-prefixed unit that makes it
    /// at least 1 (m → mm, µm; pass the largest of the panels that should share a unit),
    /// else in `unit` itself.
    #[must_use]
    pub fn linear(quantity: &str, unit: &str, range: (f64, f64), prefix_for: Option<f64>) -> Self {
        Self::linear_with(quantity, unit, range, prefix_for, 6)
    }

    /// [`Axis::linear`] with about `intervals` tick intervals.
    #[must_use]
    pub fn linear_with(
        quantity: &str,
        unit: &str,
        (lo, hi): (f64, f64),
        prefix_for: Option<f64>,
        intervals: usize,
    ) -> Self {
        let (lo, hi) = ordered(lo, hi);
        let (factor, p) = prefix_for.map_or((1.0, ""), si_prefix);
        let (ticks, minor) = linear_ticks(lo * factor, hi * factor, intervals);
        Self {
            label: label(quantity, p, unit),
            range: (lo, hi),
            scale: Scale::Linear,
            ticks: unscale(ticks, factor),
            minor: minor.into_iter().map(|v| v / factor).collect(),
        }
    }

    /// A log axis over [lo, hi] (SI, lo > 0; a non-positive lo becomes hi × 10⁻⁹).
    /// [`WIDE_DECADES`] or more: decades labelled 10ᵏ in `unit` (every second one beyond
    /// eight), 2…9 × 10ᵏ as the minor grid. Narrower: shown in the SI-prefixed unit of
    /// `hi`, labelled at 1, 2, 5 × 10ᵏ, or at 1…9 × 10ᵏ, or at linear steps, whichever
    /// first gives three labels or more.
    #[must_use]
    pub fn log(quantity: &str, unit: &str, (lo, hi): (f64, f64)) -> Self {
        let (lo, hi) = ordered(lo, hi);
        let hi = if hi > 0.0 && hi.is_finite() { hi } else { 1.0 };
        let lo = if lo > 0.0 {
            lo.min(hi / 1.01)
        } else {
            hi * 1e-9
        };
        let decades = (hi / lo).log10();
        let (factor, p) = if decades >= WIDE_DECADES {
            (1.0, "")
        } else {
            si_prefix(hi)
        };
        let (a, b) = (lo * factor, hi * factor);
        let (ticks, minor) = if decades >= WIDE_DECADES {
            decade_ticks(a, b)
        } else {
            narrow_log_ticks(a, b)
        };
        Self {
            label: label(quantity, p, unit),
            range: (lo, hi),
            scale: Scale::Log,
            ticks: unscale(ticks, factor),
            minor: minor.into_iter().map(|v| v / factor).collect(),
        }
    }

    /// The label of the tick at `v` (one of [`Axis::ticks`]), else empty.
    #[must_use]
    pub fn label_at(&self, v: f64) -> &str {
        self.ticks
            .iter()
            .find(|t| (t.value - v).abs() <= 1e-9 * t.value.abs().max(f64::MIN_POSITIVE))
            .map_or("", |t| t.label.as_str())
    }

    /// The tick positions.
    #[must_use]
    pub fn tick_values(&self) -> Vec<f64> {
        self.ticks.iter().map(|t| t.value).collect()
    }

    /// Whether `v` lies inside the range.
    #[must_use]
    pub fn contains(&self, v: f64) -> bool {
        v >= self.range.0 && v <= self.range.1
    }
}

fn ordered(lo: f64, hi: f64) -> (f64, f64) {
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    match (lo.is_finite(), hi.is_finite()) {
        (true, true) if hi > lo => (lo, hi),
        (true, true) => (
            lo - 0.5 * lo.abs().max(1e-12),
            hi + 0.5 * hi.abs().max(1e-12),
        ),
        _ => (0.0, 1.0),
    }
}

fn label(quantity: &str, prefix: &str, unit: &str) -> String {
    match unit {
        "" => quantity.to_owned(),
        _ => format!("{quantity} [{prefix}{unit}]"),
    }
}

fn unscale(ticks: Vec<Tick>, factor: f64) -> Vec<Tick> {
    ticks
        .into_iter()
        .map(|t| Tick {
            value: t.value / factor,
            label: t.label,
        })
        .collect()
}

/// Multiples of a nice step inside [a, b], labelled plainly; the minor grid between them.
fn linear_ticks(a: f64, b: f64, target: usize) -> (Vec<Tick>, Vec<f64>) {
    let step = nice_step(b - a, target);
    let first = (a / step - 1e-9).ceil() as i64;
    let last = (b / step + 1e-9).floor() as i64;
    let ticks = (first..=last)
        .map(|k| {
            let value = k as f64 * step;
            Tick {
                value,
                label: plain(value, step),
            }
        })
        .collect();
    let mantissa = step / 10f64.powf(step.log10().floor());
    let sub = if (mantissa - 2.0).abs() < 1e-9 {
        4.0
    } else {
        5.0
    };
    let minor_step = step / sub;
    let minor = ((a / minor_step).ceil() as i64..=(b / minor_step).floor() as i64)
        .map(|k| k as f64 * minor_step)
        .filter(|v| ((v / step) - (v / step).round()).abs() > 1e-6)
        .collect();
    (ticks, minor)
}

/// Decades inside [a, b] labelled 10ᵏ (every second one past eight of them).
fn decade_ticks(a: f64, b: f64) -> (Vec<Tick>, Vec<f64>) {
    let (k0, k1) = (
        (a.log10() - 1e-9).ceil() as i32,
        (b.log10() + 1e-9).floor() as i32,
    );
    let every = if k1 - k0 >= 8 { 2 } else { 1 };
    let ticks = (k0..=k1)
        .filter(|k| (k - k0) % every == 0)
        .map(|k| Tick {
            value: 10f64.powi(k),
            label: decade(k),
        })
        .collect();
    let minor = (k0 - 1..=k1)
        .flat_map(|k| (2..=9).map(move |m| f64::from(m) * 10f64.powi(k)))
        .filter(|v| *v >= a && *v <= b)
        .collect();
    (ticks, minor)
}

/// m × 10ᵏ inside [a, b] for the mantissas `ms`.
fn mantissa_ticks(a: f64, b: f64, ms: &[f64]) -> Vec<f64> {
    let (k0, k1) = (a.log10().floor() as i32 - 1, b.log10().ceil() as i32);
    (k0..=k1)
        .flat_map(|k| ms.iter().map(move |m| m * 10f64.powi(k)))
        .filter(|v| *v >= a * (1.0 - 1e-9) && *v <= b * (1.0 + 1e-9))
        .collect()
}

/// A log axis under [`WIDE_DECADES`]: 1-2-5, then 1…9, then linear steps.
fn narrow_log_ticks(a: f64, b: f64) -> (Vec<Tick>, Vec<f64>) {
    let all: Vec<f64> = (1..=9).map(f64::from).collect();
    let with_labels = |values: Vec<f64>| -> Vec<Tick> {
        values
            .into_iter()
            .map(|v| Tick {
                value: v,
                label: plain(v, 10f64.powf(v.log10().floor())),
            })
            .collect()
    };
    let major = mantissa_ticks(a, b, &[1.0, 2.0, 5.0]);
    if major.len() >= 3 {
        let minor = mantissa_ticks(a, b, &all)
            .into_iter()
            .filter(|v| !major.iter().any(|m| (m - v).abs() < 1e-9 * v))
            .collect();
        return (with_labels(major), minor);
    }
    let major = mantissa_ticks(a, b, &all);
    if major.len() >= 3 {
        return (with_labels(major), Vec::new());
    }
    linear_ticks(a, b, 7)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(a: &Axis) -> Vec<&str> {
        a.ticks.iter().map(|t| t.label.as_str()).collect()
    }

    #[test]
    fn a_linear_axis_of_millimetres_has_plain_labels() {
        let a = Axis::linear("p_d − p_c", "m", (-0.06, 0.13), Some(0.13));
        assert_eq!(a.label, "p_d − p_c [mm]");
        assert_eq!(labels(&a), ["−50", "0", "50", "100"]);
        assert!((a.ticks[3].value - 0.1).abs() < 1e-15);
        let a = Axis::linear("p_d − p_c", "m", (-2.1e-4, 1.6e-4), Some(2.1e-4));
        assert_eq!(a.label, "p_d − p_c [µm]");
        assert_eq!(labels(&a), ["−200", "−100", "0", "100"]);
        let a = Axis::linear("τ", "N·m", (-0.04, 0.1), None);
        assert_eq!(a.label, "τ [N·m]");
        assert_eq!(
            labels(&a),
            ["−0.025", "0", "0.025", "0.050", "0.075", "0.100"]
        );
    }

    #[test]
    fn a_wide_log_axis_labels_its_decades() {
        let a = Axis::log("‖p_d − p_c‖", "m", (6e-6, 0.3));
        assert_eq!(a.label, "‖p_d − p_c‖ [m]");
        assert_eq!(labels(&a), ["10⁻⁵", "10⁻⁴", "10⁻³", "10⁻²", "10⁻¹"]);
        assert!(a.minor.contains(&2e-5) && a.minor.contains(&0.2));
        assert!(a.minor.iter().all(|v| a.contains(*v)));
        let a = Axis::log("x", "", (1e-9, 1.0));
        assert_eq!(labels(&a)[..2], ["10⁻⁹", "10⁻⁷"]);
    }

    #[test]
    fn a_narrow_log_axis_has_several_plain_labels() {
        // 1.5 decades of radians: milliradians at 1, 2, 5 × 10ᵏ.
        let a = Axis::log("RMSE", "rad", (1.2e-3, 0.06));
        assert_eq!(a.label, "RMSE [mrad]");
        assert_eq!(labels(&a), ["2", "5", "10", "20", "50"]);
        // Less than a decade of torque: 1…9 × 10ᵏ, then linear steps.
        let a = Axis::log("|τ|", "N·m", (35.0, 95.0));
        assert_eq!(labels(&a), ["40", "50", "60", "70", "80", "90"]);
        let a = Axis::log("|τ|", "N·m", (41.0, 55.0));
        assert_eq!(labels(&a), ["42", "44", "46", "48", "50", "52", "54"]);
        for a in [a, Axis::log("e", "m", (3e-4, 2e-3))] {
            assert!(a.ticks.len() >= 3, "{a:?}");
            assert!(a.ticks.iter().all(|t| !t.label.contains('e')), "{a:?}");
        }
    }

    #[test]
    fn prefixes_numbers_and_decades() {
        assert_eq!(si_prefix(0.3), (1e3, "m"));
        assert_eq!(si_prefix(2.0), (1.0, ""));
        assert_eq!(si_prefix(0.0), (1.0, ""));
        assert_eq!(plain(-0.0000001, 0.5), "0");
        assert_eq!(plain(-2.5, 0.5), "−2.5");
        assert_eq!(plain(20.0, 20.0), "20");
        assert_eq!(decade(-3), "10⁻³");
        assert_eq!(decade(12), "10¹²");
        assert!((nice_step(0.19, 6) - 0.05).abs() < 1e-15);
        assert_eq!(nice_step(14.0, 7), 2.0);
    }
}
