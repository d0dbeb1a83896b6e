//! Axis ranges, ticks and tick labels.
//!
//! Every axis is drawn by plotters as a linear f64 axis in *plot space*: a log axis is plotted
//! as log10 of the value. That gives every figure one chart type, puts dashes and markers in
//! pixel space on log axes too, and lets the ticks and their labels be chosen here instead of by
//! plotters' generic key-point search (which labels log axes at odd values).

/// How values map to plot space.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Scale {
    /// Identity; `integer` keeps ticks on whole numbers (iterations).
    Linear { integer: bool },
    /// log10 of the value; values ≤ 0 have no place on it.
    Log,
    /// One slot per label, at 0, 1, …
    Categories(Vec<String>),
}

/// One axis: its scale and its range in plot space.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub scale: Scale,
}

/// A labelled tick, at a position in plot space.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Tick {
    pub at: f64,
    pub label: String,
}

/// The margin added on each side of the data, as a fraction of its span.
const PAD: f64 = 0.05;
/// Pixels per labelled tick that keep labels apart (x needs more: labels are wide).
const X_TICK_PX: f64 = 95.0;
const Y_TICK_PX: f64 = 55.0;

impl Axis {
    /// A linear axis around the finite values, `None` when there are none.
    pub fn linear(values: impl IntoIterator<Item = f64>, integer: bool) -> Option<Self> {
        let (lo, hi) = finite_range(values.into_iter())?;
        let (lo, hi) = if integer && hi - lo < 1.0 {
            // A single iteration: its neighbours give the axis whole-number ticks to show.
            (lo - 1.0, hi + 1.0)
        } else {
            padded(lo, hi)
        };
        Some(Self {
            lo,
            hi,
            scale: Scale::Linear { integer },
        })
    }

    /// A linear axis that starts at 0 (or below, for negative values) and ends past the data.
    pub fn linear_from_zero(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let (lo, hi) = finite_range(values.into_iter())?;
        let (lo, hi) = (lo.min(0.0), hi.max(0.0));
        let (plo, phi) = padded(lo, hi);
        let lo = if lo < 0.0 { plo } else { 0.0 };
        let hi = if hi > 0.0 || lo == 0.0 { phi } else { 0.0 };
        Some(Self {
            lo,
            hi,
            scale: Scale::Linear { integer: false },
        })
    }

    /// A log axis around the positive finite values, `None` when there are none.
    pub fn log(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let (lo, hi) = finite_range(values.into_iter().filter(|v| *v > 0.0).map(f64::log10))?;
        let (lo, hi) = if hi - lo < 1e-9 {
            // One value, or all equal: a decade around it.
            (lo - 0.5, hi + 0.5)
        } else {
            padded(lo, hi)
        };
        Some(Self {
            lo,
            hi,
            scale: Scale::Log,
        })
    }

    /// One slot per label; at least one slot, so an empty list still gives a frame.
    pub fn categories(labels: &[String]) -> Self {
        let n = labels.len().max(1) as f64;
        Self {
            lo: -0.5,
            hi: n - 0.5,
            scale: Scale::Categories(labels.to_vec()),
        }
    }

    /// The frame of a figure without data: 0 to 1, nothing labelled.
    pub fn blank() -> Self {
        Self {
            lo: 0.0,
            hi: 1.0,
            scale: Scale::Linear { integer: false },
        }
    }

    /// The position of `v` in plot space; `None` when it cannot be drawn on this axis.
    pub fn map(&self, v: f64) -> Option<f64> {
        let t = match self.scale {
            Scale::Log if v > 0.0 => v.log10(),
            Scale::Log => return None,
            _ => v,
        };
        t.is_finite().then_some(t)
    }

    /// Where a plot-space position lies between the ends, 0 to 1.
    pub fn norm(&self, t: f64) -> f64 {
        (t - self.lo) / (self.hi - self.lo)
    }

    /// The same axis, with the top `fraction` of its length left free of data.
    pub fn with_headroom(mut self, fraction: f64) -> Self {
        let fraction = fraction.clamp(0.0, 0.6);
        self.hi = self.lo + (self.hi - self.lo) / (1.0 - fraction);
        self
    }

    /// A log axis whose lower end is moved down to a whole decade: bars standing on it then
    /// start at a round value, and the smallest bar keeps a visible height.
    pub fn with_decade_floor(mut self) -> Self {
        if self.scale == Scale::Log {
            self.lo = (self.lo - 0.15).floor();
        }
        self
    }

    /// The labelled ticks and the unlabelled minor grid positions, for an axis `pixels` long;
    /// horizontal axes get fewer labels, being wider.
    pub fn ticks(&self, pixels: f64, horizontal: bool) -> (Vec<Tick>, Vec<f64>) {
        let target = (pixels / if horizontal { X_TICK_PX } else { Y_TICK_PX }).clamp(2.0, 10.0);
        match &self.scale {
            Scale::Linear { integer } => (linear_ticks(self.lo, self.hi, target, *integer), vec![]),
            Scale::Log => log_ticks(self.lo, self.hi, target),
            Scale::Categories(labels) => (category_ticks(labels, pixels), vec![]),
        }
    }
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((f64::min(lo, v), f64::max(hi, v))),
        })
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()) || span == 0.0 {
        // All equal: a range around the value, so it sits mid-axis instead of on an edge.
        let half = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - half, hi + half);
    }
    (lo - PAD * span, hi + PAD * span)
}

/// A round step near `span / target`: 1, 2, 2.5 or 5 times a power of ten.
fn nice_step(span: f64, target: f64, integer: bool) -> f64 {
    let raw = span / target;
    let magnitude = 10f64.powf(raw.log10().floor());
    let mantissas: &[f64] = if integer {
        &[1.0, 2.0, 5.0, 10.0]
    } else {
        &[1.0, 2.0, 2.5, 5.0, 10.0]
    };
    let step = mantissas
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * magnitude);
    if integer { step.max(1.0) } else { step }
}

fn linear_ticks(lo: f64, hi: f64, target: f64, integer: bool) -> Vec<Tick> {
    let step = nice_step(hi - lo, target, integer);
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    // A range at the ends of f64 (overflowing or denormal) gives no usable step: no ticks
    // rather than a loop over billions.
    if !(step.is_finite() && step > 0.0) || last.saturating_sub(first) > 100 {
        return vec![];
    }
    let format = LinearFormat::new(lo, hi, step);
    (first..=last)
        .map(|k| {
            let at = k as f64 * step;
            Tick {
                at,
                label: format.label(at),
            }
        })
        .collect()
}

/// Decimal labels with as many decimals as the step needs; ×10ⁿ labels for very large or small
/// values, where decimals would run long.
struct LinearFormat {
    decimals: usize,
    exponent: Option<i32>,
}

impl LinearFormat {
    fn new(lo: f64, hi: f64, step: f64) -> Self {
        let largest = lo.abs().max(hi.abs());
        let exponent = (largest > 0.0 && !(1e-3..1e5).contains(&largest))
            .then(|| largest.log10().floor() as i32);
        let scaled_step = step / 10f64.powi(exponent.unwrap_or(0));
        Self {
            decimals: decimals_for(scaled_step),
            exponent,
        }
    }

    fn label(&self, v: f64) -> String {
        // Rounding can leave -0.0 or 1e-17 where 0 is meant.
        let v = if v.abs() < 1e-12 * 10f64.powi(self.exponent.unwrap_or(0)) {
            0.0
        } else {
            v
        };
        match self.exponent {
            Some(_) if v == 0.0 => "0".into(),
            None => format!("{:.*}", self.decimals, v).replace('-', "−"),
            Some(e) => {
                let mantissa = format!("{:.*}", self.decimals, v / 10f64.powi(e));
                format!("{mantissa}×10{}", superscript(e)).replace('-', "−")
            }
        }
    }
}

/// The decimals that show `step` (and so every multiple of it) exactly.
fn decimals_for(step: f64) -> usize {
    (0..=12)
        .find(|d| {
            let scaled = step * 10f64.powi(*d as i32);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.max(1.0)
        })
        .unwrap_or(12)
}

fn superscript(e: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let digits = e.unsigned_abs().to_string();
    let sign = if e < 0 { "⁻" } else { "" };
    let body: String = digits
        .bytes()
        .map(|b| DIGITS[usize::from(b - b'0')])
        .collect();
    format!("{sign}{body}")
}

/// Decades labelled 10ⁿ when the range holds three or more (or two, when 1-2-5 ticks would be
/// too many); else 1-2-5 (or 1…9) times a decade, labelled as decimals; else (a sliver of a
/// decade) plain linear ticks of the value.
fn log_ticks(lo: f64, hi: f64, target: f64) -> (Vec<Tick>, Vec<f64>) {
    let eps = 1e-9;
    let decades: Vec<i32> = ((lo - eps).ceil() as i32..=(hi + eps).floor() as i32).collect();
    let all_decades = (lo.floor() as i32)..=(hi.ceil() as i32);
    let inside = |t: f64| t >= lo - eps && t <= hi + eps;
    let multiples = |mantissas: &[f64]| -> Vec<f64> {
        all_decades
            .clone()
            .flat_map(|d| mantissas.iter().map(move |m| m * 10f64.powi(d)))
            .filter(|v| inside(v.log10()))
            .collect()
    };
    let one_two_five = multiples(&[1.0, 2.0, 5.0]);
    if decades.len() >= 3 || (decades.len() == 2 && one_two_five.len() as f64 > target + 1.0) {
        let every = (decades.len() as f64 / target).ceil().max(1.0) as i32;
        let ticks = decades
            .iter()
            .filter(|d| d.rem_euclid(every) == 0)
            .map(|d| Tick {
                at: f64::from(*d),
                label: format!("10{}", superscript(*d)),
            })
            .collect::<Vec<_>>();
        // Minor lines: 2…9 per decade when decades are few, else the unlabelled decades.
        let minor = if hi - lo <= 6.0 {
            all_decades
                .flat_map(|d| (2..=9).map(move |m| f64::from(d) + f64::from(m).log10()))
                .filter(|t| inside(*t))
                .collect()
        } else {
            decades
                .iter()
                .filter(|d| d.rem_euclid(every) != 0)
                .map(|d| f64::from(*d))
                .collect()
        };
        return (ticks, minor);
    }
    let all_nine = multiples(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    let values = if one_two_five.len() >= 3 {
        one_two_five
    } else {
        all_nine.clone()
    };
    if values.len() >= 2 {
        let ticks = values
            .iter()
            .map(|v| Tick {
                at: v.log10(),
                label: log_decimal(*v),
            })
            .collect();
        let minor = all_nine
            .iter()
            .filter(|v| !values.iter().any(|t| (t / *v - 1.0).abs() < 1e-9))
            .map(|v| v.log10())
            .collect();
        return (ticks, minor);
    }
    let (vlo, vhi) = (10f64.powf(lo), 10f64.powf(hi));
    let ticks = linear_ticks(vlo, vhi, target, false)
        .into_iter()
        .filter(|t| t.at > 0.0)
        .map(|t| Tick {
            at: t.at.log10(),
            label: t.label,
        })
        .collect();
    (ticks, vec![])
}

/// A label for m×10ⁿ on a log axis: decimals where they stay short.
fn log_decimal(v: f64) -> String {
    let e = v.log10().floor() as i32;
    if (-3..5).contains(&e) {
        format!("{:.*}", usize::try_from(-e).unwrap_or(0), v)
    } else {
        let m = (v / 10f64.powi(e)).round();
        format!("{m}×10{}", superscript(e)).replace('-', "−")
    }
}

/// Every k-th category labelled, k chosen so that the labels do not touch.
fn category_ticks(labels: &[String], pixels: f64) -> Vec<Tick> {
    if labels.is_empty() {
        return vec![];
    }
    let widest = labels
        .iter()
        .map(|l| f64::from(crate::style::text_width(crate::style::TICK_PX, l)))
        .fold(0.0, f64::max);
    let slot = pixels / labels.len() as f64;
    let every = ((widest + 10.0) / slot).ceil().max(1.0) as usize;
    labels
        .iter()
        .enumerate()
        .filter(|(i, _)| i % every == 0)
        .map(|(i, l)| Tick {
            at: i as f64,
            label: l.clone(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(ticks: &[Tick]) -> Vec<&str> {
        ticks.iter().map(|t| t.label.as_str()).collect()
    }

    #[test]
    fn log_axis_over_decades_is_labelled_with_powers_of_ten() {
        let axis = Axis::log([1e-4, 0.5, 0.0, -1.0, f64::NAN]).unwrap();
        let (ticks, minor) = axis.ticks(400.0, false);
        assert_eq!(labels(&ticks), ["10⁻⁴", "10⁻³", "10⁻²", "10⁻¹"]);
        assert!(!minor.is_empty());
    }

    #[test]
    fn log_axis_within_a_decade_uses_decimals() {
        let axis = Axis::log([0.5, 8.0]).unwrap();
        let (ticks, _) = axis.ticks(600.0, true);
        assert_eq!(labels(&ticks), ["0.5", "1", "2", "5"]);
    }

    #[test]
    fn one_value_on_a_log_axis_gets_a_decade() {
        let axis = Axis::log([3.0]).unwrap();
        assert!((axis.hi - axis.lo - 1.0).abs() < 1e-12);
        assert!(!axis.ticks(300.0, false).0.is_empty());
        assert!(Axis::log([0.0, -2.0, f64::INFINITY]).is_none());
    }

    #[test]
    fn linear_ticks_are_round_and_integer_when_asked() {
        let axis = Axis::linear([1.0, 3.0], true).unwrap();
        let (ticks, _) = axis.ticks(700.0, true);
        assert_eq!(labels(&ticks), ["1", "2", "3"]);
        let axis = Axis::linear_from_zero([0.12, 0.7]).unwrap();
        assert_eq!(axis.lo, 0.0);
        let (ticks, _) = axis.ticks(380.0, false);
        assert_eq!(labels(&ticks), ["0.0", "0.2", "0.4", "0.6"]);
    }

    #[test]
    fn one_iteration_shows_its_neighbours() {
        let axis = Axis::linear([4.0], true).unwrap();
        assert_eq!(labels(&axis.ticks(700.0, true).0), ["3", "4", "5"]);
    }

    #[test]
    fn equal_values_get_a_range() {
        let axis = Axis::linear([2.0, 2.0], false).unwrap();
        assert!(axis.lo < 2.0 && axis.hi > 2.0);
        let axis = Axis::linear_from_zero([0.0]).unwrap();
        assert!(axis.hi > 0.0);
    }

    #[test]
    fn extreme_ranges_give_few_or_no_ticks_but_no_hang() {
        for values in [[-1e308, 1e308], [5e-324, 5e-324], [0.0, 1e-320]] {
            let axis = Axis::linear(values, false).unwrap();
            assert!(axis.ticks(400.0, false).0.len() <= 12);
        }
        let axis = Axis::log([1e-320, 1e300]).unwrap();
        let (ticks, _) = axis.ticks(400.0, false);
        assert!((2..=12).contains(&ticks.len()), "{}", ticks.len());
    }

    #[test]
    fn tiny_values_use_powers_of_ten() {
        let axis = Axis::linear_from_zero([4e-5]).unwrap();
        let (ticks, _) = axis.ticks(380.0, false);
        assert!(
            ticks.iter().skip(1).all(|t| t.label.contains("×10⁻⁵")),
            "{:?}",
            labels(&ticks)
        );
    }
}
