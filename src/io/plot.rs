//! SVG plots: panels of line and marker series on linear or logarithmic axes.
//!
//! A small, dependency-free writer: the figures grainwave draws (dispersion curves, damping on
//! log-log axes, benchmark scaling, validation clouds) need axes, ticks, labels and a legend,
//! nothing more. Non-finite points break a line; on log axes, non-positive points are skipped.

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Style {
    #[default]
    Line,
    Markers,
    LineMarkers,
    Dashed,
    /// Open circles, larger than the markers: drawn over a marker cloud, both stay visible
    /// (finite modes with their matched Bloch roots).
    Rings,
}

/// One curve or cloud.
#[derive(Debug, Clone, Default)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub style: Style,
    /// CSS colour; None picks from the palette by series index.
    pub color: Option<String>,
    /// Optional per-point marker opacity in [0, 1] (e.g. a spectral weight).
    pub alpha: Option<Vec<f64>>,
    /// Write the label beside the last finite point of the series (and in the legend).
    pub label_at_end: bool,
}

/// One panel.
#[derive(Debug, Clone, Default)]
pub struct Axes {
    pub title: String,
    pub xlabel: String,
    pub ylabel: String,
    pub xlog: bool,
    pub ylog: bool,
    pub xlim: Option<(f64, f64)>,
    pub ylim: Option<(f64, f64)>,
    pub series: Vec<Series>,
}

/// A grid of panels.
#[derive(Debug, Clone)]
pub struct Figure {
    pub title: String,
    pub rows: usize,
    pub cols: usize,
    /// Row-major, rows * cols panels.
    pub panels: Vec<Axes>,
    /// Size of one panel in pixels.
    pub panel_width: f64,
    pub panel_height: f64,
}

impl Figure {
    pub fn new(title: impl Into<String>, rows: usize, cols: usize, panels: Vec<Axes>) -> Self {
        Self {
            title: title.into(),
            rows,
            cols,
            panels,
            panel_width: 520.0,
            panel_height: 360.0,
        }
    }

    /// Renders the whole figure as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        svg::render(self)
    }
}

mod svg {
    use super::*;
    use std::fmt::Write;

    /// Okabe-Ito colours (colour-blind safe), yellow left out for contrast on white.
    pub(super) const PALETTE: [&str; 7] = [
        "#0072B2", "#D55E00", "#009E73", "#E69F00", "#CC79A7", "#56B4E9", "#000000",
    ];
    const FONT: &str = "DejaVu Sans, Helvetica, Arial, sans-serif";
    /// Height of the band holding the figure title (0 when the title is empty).
    pub(super) const TITLE_BAND: f64 = 40.0;
    const FIG_TITLE_FS: f64 = 16.0;
    const PANEL_TITLE_FS: f64 = 13.5;
    const LABEL_FS: f64 = 12.5;
    const TICK_FS: f64 = 11.0;
    const LEGEND_FS: f64 = 11.0;
    pub(super) const END_FS: f64 = 11.0;
    /// Vertical room one end label needs.
    pub(super) const END_LINE_H: f64 = 13.0;
    const LINE_W: f64 = 1.8;
    const MARKER_R: f64 = 2.6;
    /// Radius and stroke of [`Style::Rings`]: around a marker, with a gap.
    const RING_R: f64 = 4.6;
    const RING_W: f64 = 1.3;
    const TEXT_COLOR: &str = "#222222";
    const TICK_COLOR: &str = "#444444";
    const GRID_MAJOR: &str = "#e3e3e3";
    const GRID_MINOR: &str = "#f1f1f1";

    // ---------------------------------------------------------------- text helpers

    /// Compact pixel number: at most 2 decimals, no trailing zeros, no "-0".
    pub(super) fn num(v: f64) -> String {
        if !v.is_finite() {
            return "0".into();
        }
        let mut s = format!("{v:.2}");
        if s.contains('.') {
            while s.ends_with('0') {
                s.pop();
            }
            if s.ends_with('.') {
                s.pop();
            }
        }
        if s == "-0" {
            s = "0".into();
        }
        s
    }

    /// Escapes text and attribute values for XML; drops characters XML 1.0 forbids.
    pub(super) fn esc(s: &str) -> String {
        let mut out = String::with_capacity(s.len());
        for c in s.chars() {
            match c {
                '&' => out.push_str("&amp;"),
                '<' => out.push_str("&lt;"),
                '>' => out.push_str("&gt;"),
                '"' => out.push_str("&quot;"),
                '\'' => out.push_str("&apos;"),
                '\t' | '\n' | '\r' => out.push(' '),
                c if (c as u32) < 0x20 || c == '\u{fffe}' || c == '\u{ffff}' => {}
                c => out.push(c),
            }
        }
        out
    }

    /// Rough rendered width of `s` in a sans-serif font of size `fs`.
    pub(super) fn text_width(s: &str, fs: f64) -> f64 {
        let em: f64 = s
            .chars()
            .map(|c| match c {
                'i' | 'j' | 'l' | '.' | ',' | ':' | ';' | '\'' | '|' | '!' | 'I' | ' ' => 0.32,
                '(' | ')' | '[' | ']' | 'f' | 't' | 'r' | '-' => 0.4,
                'm' | 'w' | 'M' | 'W' => 0.9,
                c if c.is_ascii_uppercase() => 0.7,
                _ => 0.6,
            })
            .sum();
        em * fs
    }

    /// Negative numbers get a typographic minus.
    fn minus(s: String) -> String {
        s.replace('-', "\u{2212}")
    }

    // ---------------------------------------------------------------- scales and ticks

    /// Maps data values on one axis to pixels: `lo` lands on `p0`, `hi` on `p1`.
    #[derive(Debug, Clone, Copy)]
    pub(super) struct Scale {
        pub lo: f64,
        pub hi: f64,
        pub log: bool,
        pub p0: f64,
        pub p1: f64,
    }

    impl Scale {
        fn t(&self, v: f64) -> f64 {
            if self.log {
                v.log10()
            } else {
                v
            }
        }

        pub fn map(&self, v: f64) -> f64 {
            let (a, b) = (self.t(self.lo), self.t(self.hi));
            self.p0 + (self.t(v) - a) / (b - a) * (self.p1 - self.p0)
        }

        /// Whether `v` can be placed on this axis at all.
        pub fn accepts(&self, v: f64) -> bool {
            v.is_finite() && (!self.log || v > 0.0)
        }
    }

    /// The 1, 2, 5 x 10^n step closest to `raw`.
    pub(super) fn nice_step(raw: f64) -> f64 {
        let mag = 10f64.powf(raw.log10().floor());
        let r = raw / mag;
        let m = if r < 1.5 {
            1.0
        } else if r < 3.0 {
            2.0
        } else if r < 7.0 {
            5.0
        } else {
            10.0
        };
        m * mag
    }

    /// Nice ticks inside [lo, hi], about `target` intervals; returns the ticks and the step.
    pub(super) fn nice_ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, f64) {
        let span = hi - lo;
        if !span.is_finite() || span <= 0.0 {
            return (vec![lo], 1.0);
        }
        let step = nice_step(span / target.max(1) as f64);
        let e = (step.log10() + 1e-9).floor() as i32;
        let round = |v: f64| {
            if e < 0 && e > -300 {
                let f = 10f64.powi(-e);
                (v * f).round() / f
            } else {
                v
            }
        };
        let i0 = (lo / step - 1e-9).ceil() as i64;
        let i1 = (hi / step + 1e-9).floor() as i64;
        let ticks = (i0..=i1)
            .map(|i| {
                let v = round(i as f64 * step);
                if v.abs() < step * 1e-9 {
                    0.0
                } else {
                    v
                }
            })
            .collect();
        (ticks, step)
    }

    /// A tick label: plain text, or 10 with a superscript exponent.
    #[derive(Debug, Clone, PartialEq)]
    pub(super) enum TickText {
        Plain(String),
        Pow10(i32),
    }

    impl TickText {
        fn width(&self, fs: f64) -> f64 {
            match self {
                TickText::Plain(s) => text_width(s, fs),
                TickText::Pow10(e) => {
                    text_width("10", fs) + text_width(&e.to_string(), fs * 0.72) + 1.0
                }
            }
        }

        fn svg(&self) -> String {
            match self {
                TickText::Plain(s) => esc(s),
                TickText::Pow10(e) => format!(
                    "10<tspan baseline-shift=\"super\" font-size=\"{}\">{}</tspan>",
                    num(TICK_FS * 0.72),
                    minus(e.to_string())
                ),
            }
        }
    }

    #[derive(Debug, Clone, Default)]
    pub(super) struct AxisTicks {
        pub major: Vec<(f64, TickText)>,
        pub minor: Vec<f64>,
    }

    /// Labels for linear ticks with common decimals; scientific notation for extreme magnitudes.
    fn linear_labels(values: &[f64], step: f64) -> Vec<TickText> {
        let e = (step.log10() + 1e-9).floor() as i32;
        let max_abs = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let sci = max_abs >= 1e5 || (max_abs > 0.0 && max_abs < 1e-3);
        values
            .iter()
            .map(|&v| {
                let s = if v == 0.0 {
                    "0".to_string()
                } else if sci {
                    let ev = v.abs().log10().floor() as i32;
                    let prec = (ev - e).max(0) as usize;
                    trim_mantissa(format!("{v:.prec$e}"))
                } else {
                    let d = (-e).max(0) as usize;
                    format!("{v:.d$}")
                };
                TickText::Plain(minus(s))
            })
            .collect()
    }

    /// "2.50e-5" -> "2.5e-5".
    fn trim_mantissa(s: String) -> String {
        match s.split_once('e') {
            Some((m, ex)) if m.contains('.') => {
                let m = m.trim_end_matches('0').trim_end_matches('.');
                format!("{m}e{ex}")
            }
            _ => s,
        }
    }

    pub(super) fn linear_ticks(lo: f64, hi: f64, target: usize) -> AxisTicks {
        let (values, step) = nice_ticks(lo, hi, target);
        let labels = linear_labels(&values, step);
        AxisTicks {
            major: values.into_iter().zip(labels).collect(),
            minor: Vec::new(),
        }
    }

    /// Plain label for m * 10^d (m an integer 1..9).
    fn plain_pow(m: f64, d: i32) -> String {
        let v = m * 10f64.powi(d);
        if (-4..5).contains(&d) {
            let dec = (-d).max(0) as usize;
            format!("{v:.dec$}")
        } else {
            format!("{m}e{d}")
        }
    }

    /// Decade ticks (every k-th decade if crowded), minor ticks at 2..9 x 10^n; labels minor
    /// ticks too when fewer than two decades are in range.
    pub(super) fn log_ticks(lo: f64, hi: f64, pixels: f64, min_gap: f64) -> AxisTicks {
        let (l0, l1) = (lo.log10(), hi.log10());
        if !l0.is_finite() || !l1.is_finite() || l1 <= l0 {
            return AxisTicks::default();
        }
        let d0 = (l0 - 1e-9).ceil() as i32;
        let d1 = (l1 + 1e-9).floor() as i32;
        let px_per_dec = pixels / (l1 - l0);
        let mut k = 1i32;
        while px_per_dec * (k as f64) < min_gap && k < 1000 {
            k += 1;
        }
        let inside = |v: f64| {
            let lv = v.log10();
            lv >= l0 - 1e-9 && lv <= l1 + 1e-9
        };
        let mut ticks = AxisTicks::default();
        for d in d0..=d1 {
            let v = 10f64.powi(d);
            if d.rem_euclid(k) == 0 {
                ticks.major.push((v, TickText::Pow10(d)));
            } else {
                ticks.minor.push(v);
            }
        }
        let mut labelled_minor = Vec::new();
        if k == 1 && px_per_dec >= 25.0 {
            let few = ticks.major.len() < 2;
            let all = px_per_dec > 6.0 * min_gap;
            for d in (d0 - 1)..=d1 {
                for m in 2..=9 {
                    let v = m as f64 * 10f64.powi(d);
                    if !inside(v) {
                        continue;
                    }
                    if few && (all || m == 2 || m == 5) {
                        labelled_minor.push((v, TickText::Plain(plain_pow(m as f64, d))));
                    } else {
                        ticks.minor.push(v);
                    }
                }
            }
        }
        ticks.major.extend(labelled_minor);
        ticks
            .major
            .sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap_or(std::cmp::Ordering::Equal));
        if ticks.major.len() < 2 {
            // a narrow range: linear ticks placed on the log axis
            let lin = linear_ticks(lo, hi, 4);
            ticks.major = lin.major.into_iter().filter(|t| t.0 > 0.0).collect();
            ticks.minor.clear();
        }
        ticks
    }

    /// Axis limits: `lim` if usable, else the finite (positive, for log) data range plus a
    /// small margin.
    pub(super) fn auto_range(
        values: impl Iterator<Item = f64>,
        lim: Option<(f64, f64)>,
        log: bool,
    ) -> (f64, f64) {
        let ok = |v: f64| v.is_finite() && (!log || v > 0.0);
        if let Some((a, b)) = lim {
            if ok(a) && ok(b) && a != b {
                return (a.min(b), a.max(b));
            }
        }
        let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| ok(*v)) {
            mn = mn.min(v);
            mx = mx.max(v);
        }
        if mn > mx {
            return if log { (1.0, 10.0) } else { (0.0, 1.0) };
        }
        if log {
            let (mut a, mut b) = (mn.log10(), mx.log10());
            if b - a < 1e-9 {
                a -= 0.5;
                b += 0.5;
            } else {
                let m = 0.03 * (b - a);
                a -= m;
                b += m;
            }
            (10f64.powf(a), 10f64.powf(b))
        } else if mx - mn <= 1e-12 * mn.abs().max(mx.abs()) {
            let d = if mn == 0.0 { 1.0 } else { mn.abs() * 0.1 };
            (mn - d, mx + d)
        } else {
            let m = 0.03 * (mx - mn);
            (mn - m, mx + m)
        }
    }

    // ---------------------------------------------------------------- geometry

    #[derive(Debug, Clone, Copy, PartialEq)]
    pub(super) struct Rect {
        pub x0: f64,
        pub y0: f64,
        pub x1: f64,
        pub y1: f64,
    }

    impl Rect {
        fn grow(&self, d: f64) -> Rect {
            Rect {
                x0: self.x0 - d,
                y0: self.y0 - d,
                x1: self.x1 + d,
                y1: self.y1 + d,
            }
        }

        fn contains(&self, p: (f64, f64)) -> bool {
            p.0 >= self.x0 && p.0 <= self.x1 && p.1 >= self.y0 && p.1 <= self.y1
        }

        fn w(&self) -> f64 {
            self.x1 - self.x0
        }

        fn h(&self) -> f64 {
            self.y1 - self.y0
        }
    }

    type Pt = (f64, f64);

    /// Liang-Barsky: the part of segment a-b inside `r`, with whether each end was cut.
    fn clip_segment(a: Pt, b: Pt, r: &Rect) -> Option<(Pt, Pt, bool, bool)> {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (p, q) in [
            (-dx, a.0 - r.x0),
            (dx, r.x1 - a.0),
            (-dy, a.1 - r.y0),
            (dy, r.y1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let t = q / p;
                if p < 0.0 {
                    if t > t1 {
                        return None;
                    }
                    t0 = t0.max(t);
                } else {
                    if t < t0 {
                        return None;
                    }
                    t1 = t1.min(t);
                }
            }
        }
        let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
        Some((at(t0), at(t1), t0 > 0.0, t1 < 1.0))
    }

    /// Pixel position of point i of a series, if it can be drawn on these axes.
    fn pixel(s: &Series, i: usize, xs: &Scale, ys: &Scale) -> Option<(f64, f64)> {
        let (x, y) = (s.x[i], s.y[i]);
        if !xs.accepts(x) || !ys.accepts(y) {
            return None;
        }
        let p = (xs.map(x), ys.map(y));
        if !p.0.is_finite() || !p.1.is_finite() {
            return None;
        }
        const BIG: f64 = 1e9;
        Some((p.0.clamp(-BIG, BIG), p.1.clamp(-BIG, BIG)))
    }

    /// Polylines (pixel coordinates) of a line series: unplottable points break the line,
    /// everything is cut to `clip`.
    pub(super) fn segments(
        s: &Series,
        xs: &Scale,
        ys: &Scale,
        clip: &Rect,
    ) -> Vec<Vec<(f64, f64)>> {
        let n = s.x.len().min(s.y.len());
        let mut out = Vec::new();
        let mut cur: Vec<(f64, f64)> = Vec::new();
        let flush = |cur: &mut Vec<(f64, f64)>, out: &mut Vec<Vec<(f64, f64)>>| {
            if cur.len() >= 2 {
                out.push(std::mem::take(cur));
            } else {
                cur.clear();
            }
        };
        let mut prev: Option<(f64, f64)> = None;
        for i in 0..n {
            let Some(p) = pixel(s, i, xs, ys) else {
                flush(&mut cur, &mut out);
                prev = None;
                continue;
            };
            match prev {
                None => {
                    if clip.contains(p) {
                        cur.push(p);
                    }
                }
                Some(a) => match clip_segment(a, p, clip) {
                    None => flush(&mut cur, &mut out),
                    Some((c0, c1, cut0, cut1)) => {
                        if cut0 || cur.is_empty() {
                            flush(&mut cur, &mut out);
                            cur.push(c0);
                        }
                        cur.push(c1);
                        if cut1 {
                            flush(&mut cur, &mut out);
                        }
                    }
                },
            }
            prev = Some(p);
        }
        flush(&mut cur, &mut out);
        out
    }

    /// Markers inside `clip`: pixel position and opacity (alpha clamped to [0, 1]; points with
    /// zero or NaN opacity are left out).
    pub(super) fn markers(s: &Series, xs: &Scale, ys: &Scale, clip: &Rect) -> Vec<(f64, f64, f64)> {
        let n = s.x.len().min(s.y.len());
        (0..n)
            .filter_map(|i| {
                let p = pixel(s, i, xs, ys)?;
                if !clip.contains(p) {
                    return None;
                }
                let a = match &s.alpha {
                    Some(al) => al.get(i).copied().unwrap_or(1.0),
                    None => 1.0,
                };
                let a = if a.is_nan() { 0.0 } else { a.clamp(0.0, 1.0) };
                (a > 0.0).then_some((p.0, p.1, a))
            })
            .collect()
    }

    /// Last finite point of the series that lies inside the axis limits.
    fn last_visible(s: &Series, xs: &Scale, ys: &Scale, frame: &Rect) -> Option<(f64, f64)> {
        let n = s.x.len().min(s.y.len());
        let r = frame.grow(0.5);
        (0..n)
            .rev()
            .filter_map(|i| pixel(s, i, xs, ys))
            .find(|p| r.contains(*p))
    }

    /// Moves label centres (sorted by the caller or not) apart so that neighbours are at least
    /// `gap` apart, staying as close to their targets as possible and inside [lo, hi].
    pub(super) fn spread_labels(targets: &[f64], gap: f64, lo: f64, hi: f64) -> Vec<f64> {
        let n = targets.len();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| {
            targets[a]
                .partial_cmp(&targets[b])
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let sorted: Vec<f64> = order.iter().map(|&i| targets[i]).collect();
        // clusters of consecutive labels: (first index, count, top position)
        let place = |first: usize, count: usize| {
            let mean = sorted[first..first + count].iter().sum::<f64>() / count as f64;
            let top = mean - gap * (count - 1) as f64 / 2.0;
            let max_top = hi - gap * (count - 1) as f64;
            if max_top < lo {
                lo
            } else {
                top.clamp(lo, max_top)
            }
        };
        let mut clusters: Vec<(usize, usize, f64)> = Vec::new();
        for i in 0..n {
            clusters.push((i, 1, place(i, 1)));
            while clusters.len() >= 2 {
                let (_, c1, t1) = clusters[clusters.len() - 1];
                let (f0, c0, t0) = clusters[clusters.len() - 2];
                if t0 + gap * c0 as f64 > t1 + 1e-9 {
                    clusters.pop();
                    clusters.pop();
                    clusters.push((f0, c0 + c1, place(f0, c0 + c1)));
                } else {
                    break;
                }
            }
        }
        let mut out = vec![0.0; n];
        for (first, count, top) in clusters {
            for j in 0..count {
                out[order[first + j]] = top + gap * j as f64;
            }
        }
        out
    }

    // ---------------------------------------------------------------- panel layout

    /// Where a panel's plot area lies and how data maps onto it.
    #[derive(Debug, Clone)]
    pub(super) struct Layout {
        pub frame: Rect,
        pub xs: Scale,
        pub ys: Scale,
        pub xticks: AxisTicks,
        pub yticks: AxisTicks,
    }

    fn plottable(s: &Series, i: usize, ax: &Axes) -> bool {
        let (x, y) = (s.x[i], s.y[i]);
        x.is_finite() && y.is_finite() && (!ax.xlog || x > 0.0) && (!ax.ylog || y > 0.0)
    }

    fn data_limits(ax: &Axes) -> ((f64, f64), (f64, f64)) {
        let pts = || {
            ax.series.iter().flat_map(move |s| {
                (0..s.x.len().min(s.y.len()))
                    .filter(move |&i| plottable(s, i, ax))
                    .map(move |i| (s.x[i], s.y[i]))
            })
        };
        let (xlo, xhi) = auto_range(pts().map(|p| p.0), ax.xlim, ax.xlog);
        // y follows the points that are visible in x
        let (ylo, yhi) = auto_range(
            pts().filter(|p| p.0 >= xlo && p.0 <= xhi).map(|p| p.1),
            ax.ylim,
            ax.ylog,
        );
        ((xlo, xhi), (ylo, yhi))
    }

    fn axis_ticks(lo: f64, hi: f64, log: bool, pixels: f64, min_gap: f64) -> AxisTicks {
        if log {
            log_ticks(lo, hi, pixels, min_gap)
        } else {
            let target = (pixels / min_gap.max(1.0)).round().clamp(2.0, 9.0) as usize;
            linear_ticks(lo, hi, target)
        }
    }

    /// Plot area of a panel at (x0, y0) of size w x h; `right_extra` is room reserved right
    /// of the plot (end labels, outside legend).
    pub(super) fn layout(ax: &Axes, panel: Rect, right_extra: f64) -> Layout {
        let ((xlo, xhi), (ylo, yhi)) = data_limits(ax);
        let top = panel.y0
            + if ax.title.trim().is_empty() {
                14.0
            } else {
                34.0
            };
        let bottom = panel.y1
            - if ax.xlabel.trim().is_empty() {
                30.0
            } else {
                50.0
            };
        let bottom = bottom.max(top + 20.0);
        let ys = Scale {
            lo: ylo,
            hi: yhi,
            log: ax.ylog,
            p0: bottom,
            p1: top,
        };
        let yticks = axis_ticks(ylo, yhi, ax.ylog, bottom - top, 46.0);
        let ytw = yticks
            .major
            .iter()
            .map(|t| t.1.width(TICK_FS))
            .fold(0.0f64, f64::max);
        let left = panel.x0
            + 10.0
            + if ax.ylabel.trim().is_empty() {
                0.0
            } else {
                LABEL_FS + 6.0
            }
            + ytw
            + 9.0;
        let right = (panel.x1 - right_extra.max(18.0)).max(left + 20.0);
        let xs = Scale {
            lo: xlo,
            hi: xhi,
            log: ax.xlog,
            p0: left,
            p1: right,
        };
        let xticks = axis_ticks(xlo, xhi, ax.xlog, right - left, 75.0);
        Layout {
            frame: Rect {
                x0: left,
                y0: top,
                x1: right,
                y1: bottom,
            },
            xs,
            ys,
            xticks,
            yticks,
        }
    }

    // ---------------------------------------------------------------- drawing

    fn color(s: &Series, i: usize) -> String {
        match &s.color {
            Some(c) if !c.trim().is_empty() => esc(c),
            _ => PALETTE[i % PALETTE.len()].to_string(),
        }
    }

    fn has_line(s: &Series) -> bool {
        matches!(s.style, Style::Line | Style::Dashed | Style::LineMarkers)
    }

    fn has_markers(s: &Series) -> bool {
        matches!(s.style, Style::Markers | Style::LineMarkers | Style::Rings)
    }

    fn points_attr(pts: &[(f64, f64)]) -> String {
        let mut s = String::with_capacity(pts.len() * 14);
        let mut last = String::new();
        for p in pts {
            let item = format!("{},{}", num(p.0), num(p.1));
            if item == last {
                continue;
            }
            if !s.is_empty() {
                s.push(' ');
            }
            s.push_str(&item);
            last = item;
        }
        s
    }

    /// Drawn geometry of one panel, used for the legend placement as well.
    struct Drawn {
        lines: Vec<Vec<Vec<(f64, f64)>>>,
        marks: Vec<Vec<(f64, f64, f64)>>,
    }

    fn draw_data(ax: &Axes, lay: &Layout) -> Drawn {
        let clip_lines = lay.frame.grow(LINE_W * 2.0);
        let clip_marks = lay.frame.grow(MARKER_R);
        let mut d = Drawn {
            lines: Vec::new(),
            marks: Vec::new(),
        };
        for s in &ax.series {
            d.lines.push(if has_line(s) {
                segments(s, &lay.xs, &lay.ys, &clip_lines)
            } else {
                Vec::new()
            });
            d.marks.push(if has_markers(s) {
                markers(s, &lay.xs, &lay.ys, &clip_marks)
            } else {
                Vec::new()
            });
        }
        d
    }

    /// Points along the drawn data (and the end labels) that a legend would hide.
    fn samples(d: &Drawn, extra: &[Rect]) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        for lines in &d.lines {
            for pl in lines {
                for w in pl.windows(2) {
                    let (a, b) = (w[0], w[1]);
                    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
                    let n = ((len / 4.0).ceil() as usize).clamp(1, 400);
                    for k in 0..n {
                        let t = k as f64 / n as f64;
                        out.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
                    }
                }
                if let Some(p) = pl.last() {
                    out.push(*p);
                }
            }
        }
        for m in &d.marks {
            out.extend(m.iter().map(|p| (p.0, p.1)));
        }
        for r in extra {
            for k in 0..=4 {
                let t = k as f64 / 4.0;
                for _ in 0..3 {
                    out.push((r.x0 + t * r.w(), (r.y0 + r.y1) / 2.0));
                }
            }
        }
        out
    }

    struct EndLabel {
        text: String,
        color: String,
        anchor: (f64, f64),
        /// Left end of the text and its vertical centre.
        x: f64,
        y: f64,
    }

    fn end_labels(ax: &Axes, lay: &Layout) -> Vec<EndLabel> {
        let mut labels: Vec<EndLabel> = ax
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| s.label_at_end && !s.label.trim().is_empty())
            .filter_map(|(i, s)| {
                let p = last_visible(s, &lay.xs, &lay.ys, &lay.frame)?;
                Some(EndLabel {
                    text: s.label.clone(),
                    color: color(s, i),
                    anchor: p,
                    x: p.0 + 5.0,
                    y: p.1,
                })
            })
            .collect();
        let targets: Vec<f64> = labels.iter().map(|l| l.anchor.1).collect();
        let half = END_LINE_H / 2.0;
        let ys = spread_labels(
            &targets,
            END_LINE_H,
            lay.frame.y0 + half - 4.0,
            lay.frame.y1 - half + 4.0,
        );
        for (l, y) in labels.iter_mut().zip(ys) {
            l.y = y;
            // a label that would cross the right edge of the frame goes just outside it
            let w = text_width(&l.text, END_FS);
            if l.x < lay.frame.x1 && l.x + w > lay.frame.x1 - 2.0 {
                l.x = l.x.max(lay.frame.x1 + 4.0);
            }
        }
        labels
    }

    fn end_label_rect(l: &EndLabel) -> Rect {
        let x = l.x;
        Rect {
            x0: x,
            y0: l.y - END_LINE_H / 2.0,
            x1: x + text_width(&l.text, END_FS),
            y1: l.y + END_LINE_H / 2.0,
        }
    }

    const LEG_PAD: f64 = 7.0;
    const LEG_ROW: f64 = 16.0;
    const LEG_SWATCH: f64 = 24.0;

    fn legend_size(entries: &[(usize, &Series)]) -> (f64, f64) {
        let tw = entries
            .iter()
            .map(|(_, s)| text_width(&s.label, LEGEND_FS))
            .fold(0.0f64, f64::max);
        (
            2.0 * LEG_PAD + LEG_SWATCH + 6.0 + tw,
            2.0 * LEG_PAD + LEG_ROW * entries.len() as f64 - (LEG_ROW - LEGEND_FS) + 2.0,
        )
    }

    fn write_panel(out: &mut String, ax: &Axes, idx: usize, panel: Rect) {
        let entries: Vec<(usize, &Series)> = ax
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.label.trim().is_empty())
            .collect();
        let end_w = ax
            .series
            .iter()
            .filter(|s| s.label_at_end && !s.label.trim().is_empty())
            .map(|s| text_width(&s.label, END_FS))
            .fold(0.0f64, f64::max);
        let base_right = if end_w > 0.0 { end_w + 14.0 } else { 18.0 };

        let mut lay = layout(ax, panel, base_right);
        let mut drawn = draw_data(ax, &lay);
        let mut ends = end_labels(ax, &lay);
        let (lw, lh) = legend_size(&entries);

        // legend placement: the inside corner hiding the fewest drawn points, else outside right
        let mut legend_at = None;
        if !entries.is_empty() {
            let extra: Vec<Rect> = ends.iter().map(end_label_rect).collect();
            let pts = samples(&drawn, &extra);
            let f = lay.frame;
            let inset = 8.0;
            let corners = [
                (f.x0 + inset, f.y0 + inset),
                (f.x1 - inset - lw, f.y0 + inset),
                (f.x1 - inset - lw, f.y1 - inset - lh),
                (f.x0 + inset, f.y1 - inset - lh),
            ];
            let fits = lw + 2.0 * inset <= f.w() && lh + 2.0 * inset <= f.h();
            let best = corners
                .iter()
                .map(|&(x, y)| {
                    let r = Rect {
                        x0: x,
                        y0: y,
                        x1: x + lw,
                        y1: y + lh,
                    }
                    .grow(3.0);
                    (pts.iter().filter(|p| r.contains(**p)).count(), (x, y))
                })
                .min_by_key(|c| c.0);
            let outside_ok =
                panel.w() - (base_right + lw + 10.0) - (f.x0 - panel.x0) > 0.55 * panel.w();
            match best {
                Some((hidden, pos)) if fits && (hidden <= 8 || !outside_ok) => {
                    legend_at = Some(pos)
                }
                _ if outside_ok => {
                    lay = layout(ax, panel, base_right + lw + 10.0);
                    drawn = draw_data(ax, &lay);
                    ends = end_labels(ax, &lay);
                    legend_at = Some((panel.x1 - lw - 6.0, lay.frame.y0));
                }
                Some((_, pos)) => legend_at = Some(pos),
                None => {}
            }
        }

        let f = lay.frame;
        let _ = writeln!(out, "<g id=\"panel-{idx}\">");
        let _ = writeln!(
            out,
            "<defs><clipPath id=\"gw-clip-{idx}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath><clipPath id=\"gw-pclip-{idx}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath></defs>",
            num(f.x0), num(f.y0), num(f.w()), num(f.h()),
            num(panel.x0), num(panel.y0), num(panel.w()), num(panel.h())
        );

        // grid
        let xpix = |v: f64| lay.xs.map(v);
        let ypix = |v: f64| lay.ys.map(v);
        let mut grid_minor = String::new();
        let mut grid_major = String::new();
        for v in &lay.xticks.minor {
            let x = xpix(*v);
            let _ = write!(grid_minor, "M{} {}V{}", num(x), num(f.y0), num(f.y1));
        }
        for v in &lay.yticks.minor {
            let y = ypix(*v);
            let _ = write!(grid_minor, "M{} {}H{}", num(f.x0), num(y), num(f.x1));
        }
        for (v, _) in &lay.xticks.major {
            let x = xpix(*v);
            let _ = write!(grid_major, "M{} {}V{}", num(x), num(f.y0), num(f.y1));
        }
        for (v, _) in &lay.yticks.major {
            let y = ypix(*v);
            let _ = write!(grid_major, "M{} {}H{}", num(f.x0), num(y), num(f.x1));
        }
        if !grid_minor.is_empty() {
            let _ = writeln!(
                out,
                "<path d=\"{grid_minor}\" stroke=\"{GRID_MINOR}\" stroke-width=\"0.8\" fill=\"none\"/>"
            );
        }
        if !grid_major.is_empty() {
            let _ = writeln!(
                out,
                "<path d=\"{grid_major}\" stroke=\"{GRID_MAJOR}\" stroke-width=\"1\" fill=\"none\"/>"
            );
        }

        // data
        let _ = writeln!(out, "<g clip-path=\"url(#gw-clip-{idx})\">");
        for (i, s) in ax.series.iter().enumerate() {
            let c = color(s, i);
            let lines = &drawn.lines[i];
            if !lines.is_empty() {
                let dash = if s.style == Style::Dashed {
                    " stroke-dasharray=\"6 4\""
                } else {
                    ""
                };
                let _ = writeln!(
                    out,
                    "<g fill=\"none\" stroke=\"{c}\" stroke-width=\"{}\" stroke-linejoin=\"round\" stroke-linecap=\"round\"{dash}>",
                    num(LINE_W)
                );
                for pl in lines {
                    let _ = writeln!(out, "<polyline points=\"{}\"/>", points_attr(pl));
                }
                out.push_str("</g>\n");
            }
            let marks = &drawn.marks[i];
            if !marks.is_empty() && s.style == Style::Rings {
                let _ = writeln!(
                    out,
                    "<g fill=\"none\" stroke=\"{c}\" stroke-width=\"{}\">",
                    num(RING_W)
                );
                for &(x, y, a) in marks {
                    let _ = writeln!(
                        out,
                        "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" stroke-opacity=\"{}\"/>",
                        num(x),
                        num(y),
                        num(RING_R),
                        num(a.clamp(0.01, 1.0))
                    );
                }
                out.push_str("</g>\n");
            } else if !marks.is_empty() {
                let _ = writeln!(out, "<g fill=\"{c}\" stroke=\"none\">");
                for &(x, y, a) in marks {
                    if a < 1.0 {
                        let _ = writeln!(
                            out,
                            "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill-opacity=\"{}\"/>",
                            num(x),
                            num(y),
                            num(MARKER_R),
                            num(a.max(0.01))
                        );
                    } else {
                        let _ = writeln!(
                            out,
                            "<circle cx=\"{}\" cy=\"{}\" r=\"{}\"/>",
                            num(x),
                            num(y),
                            num(MARKER_R)
                        );
                    }
                }
                out.push_str("</g>\n");
            }
        }
        out.push_str("</g>\n");

        // frame and ticks
        let _ = writeln!(
            out,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"{TICK_COLOR}\" stroke-width=\"1\"/>",
            num(f.x0), num(f.y0), num(f.w()), num(f.h())
        );
        let mut tick_path = String::new();
        for v in &lay.xticks.minor {
            let _ = write!(tick_path, "M{} {}v3", num(xpix(*v)), num(f.y1));
        }
        for v in &lay.yticks.minor {
            let _ = write!(tick_path, "M{} {}h-3", num(f.x0), num(ypix(*v)));
        }
        for (v, _) in &lay.xticks.major {
            let _ = write!(tick_path, "M{} {}v5", num(xpix(*v)), num(f.y1));
        }
        for (v, _) in &lay.yticks.major {
            let _ = write!(tick_path, "M{} {}h-5", num(f.x0), num(ypix(*v)));
        }
        if !tick_path.is_empty() {
            let _ = writeln!(
                out,
                "<path d=\"{tick_path}\" stroke=\"{TICK_COLOR}\" stroke-width=\"1\" fill=\"none\"/>"
            );
        }

        // tick labels: x labels thinned if they would touch
        let _ = writeln!(
            out,
            "<g font-size=\"{}\" fill=\"{TEXT_COLOR}\">",
            num(TICK_FS)
        );
        let xt = &lay.xticks.major;
        let mut every = 1;
        while every < xt.len().max(1) {
            let crowded = xt
                .iter()
                .step_by(every)
                .collect::<Vec<_>>()
                .windows(2)
                .any(|w| {
                    let gap = (xpix(w[1].0) - xpix(w[0].0)).abs();
                    gap < (w[0].1.width(TICK_FS) + w[1].1.width(TICK_FS)) / 2.0 + 8.0
                });
            if !crowded {
                break;
            }
            every += 1;
        }
        for (v, t) in xt.iter().step_by(every) {
            let _ = writeln!(
                out,
                "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
                num(xpix(*v)),
                num(f.y1 + 7.0 + TICK_FS),
                t.svg()
            );
        }
        for (v, t) in &lay.yticks.major {
            let _ = writeln!(
                out,
                "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>",
                num(f.x0 - 8.0),
                num(ypix(*v) + 0.36 * TICK_FS),
                t.svg()
            );
        }
        out.push_str("</g>\n");

        // axis labels and panel title
        if !ax.xlabel.trim().is_empty() {
            let _ = writeln!(
                out,
                "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"{}\" fill=\"{TEXT_COLOR}\">{}</text>",
                num((f.x0 + f.x1) / 2.0),
                num(f.y1 + 16.0 + TICK_FS + LABEL_FS),
                num(LABEL_FS),
                esc(&ax.xlabel)
            );
        }
        if !ax.ylabel.trim().is_empty() {
            let x = panel.x0 + 10.0 + LABEL_FS * 0.8;
            let y = (f.y0 + f.y1) / 2.0;
            let _ = writeln!(
                out,
                "<text x=\"{x}\" y=\"{y}\" transform=\"rotate(-90 {x} {y})\" text-anchor=\"middle\" font-size=\"{}\" fill=\"{TEXT_COLOR}\">{}</text>",
                num(LABEL_FS),
                esc(&ax.ylabel),
                x = num(x),
                y = num(y)
            );
        }
        if !ax.title.trim().is_empty() {
            let _ = writeln!(
                out,
                "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"{}\" font-weight=\"bold\" fill=\"{TEXT_COLOR}\">{}</text>",
                num((f.x0 + f.x1) / 2.0),
                num(panel.y0 + 22.0),
                num(PANEL_TITLE_FS),
                esc(&ax.title)
            );
        }

        // end labels, with a faint leader where a label had to move
        if !ends.is_empty() {
            let _ = writeln!(
                out,
                "<g clip-path=\"url(#gw-pclip-{idx})\" font-size=\"{}\">",
                num(END_FS)
            );
            for l in &ends {
                let x = l.x;
                if (l.y - l.anchor.1).abs() > END_LINE_H * 0.45 || x - l.anchor.0 > 8.0 {
                    let _ = writeln!(
                        out,
                        "<path d=\"M{} {}L{} {}\" stroke=\"{}\" stroke-width=\"0.7\" stroke-opacity=\"0.6\" fill=\"none\"/>",
                        num(l.anchor.0 + 1.5),
                        num(l.anchor.1),
                        num(x - 1.0),
                        num(l.y),
                        l.color
                    );
                }
                let _ = writeln!(
                    out,
                    "<text x=\"{}\" y=\"{}\" fill=\"{}\">{}</text>",
                    num(x + 1.0),
                    num(l.y + 0.36 * END_FS),
                    l.color,
                    esc(&l.text)
                );
            }
            out.push_str("</g>\n");
        }

        // legend
        if let Some((lx, ly)) = legend_at {
            let _ = writeln!(
                out,
                "<g font-size=\"{}\" fill=\"{TEXT_COLOR}\">",
                num(LEGEND_FS)
            );
            let _ = writeln!(
                out,
                "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" rx=\"3\" fill=\"#ffffff\" fill-opacity=\"0.88\" stroke=\"#c8c8c8\" stroke-width=\"0.8\"/>",
                num(lx), num(ly), num(lw), num(lh)
            );
            for (row, (i, s)) in entries.iter().enumerate() {
                let c = color(s, *i);
                let cy = ly + LEG_PAD + 1.0 + LEGEND_FS / 2.0 + row as f64 * LEG_ROW;
                let sx = lx + LEG_PAD;
                if has_line(s) {
                    let dash = if s.style == Style::Dashed {
                        " stroke-dasharray=\"6 4\""
                    } else {
                        ""
                    };
                    let _ = writeln!(
                        out,
                        "<path d=\"M{} {}h{}\" stroke=\"{c}\" stroke-width=\"{}\" stroke-linecap=\"round\"{dash}/>",
                        num(sx),
                        num(cy),
                        num(LEG_SWATCH),
                        num(LINE_W)
                    );
                }
                if has_markers(s) {
                    let n = if s.style == Style::Markers { 3 } else { 1 };
                    for k in 0..n {
                        let mx = if n == 1 {
                            sx + LEG_SWATCH / 2.0
                        } else {
                            sx + LEG_SWATCH * (k as f64 + 0.5) / 3.0
                        };
                        let _ = if s.style == Style::Rings {
                            writeln!(
                                out,
                                "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"{}\"/>",
                                num(mx),
                                num(cy),
                                num(RING_R),
                                num(RING_W)
                            )
                        } else {
                            writeln!(
                                out,
                                "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"{c}\"/>",
                                num(mx),
                                num(cy),
                                num(MARKER_R + 0.4)
                            )
                        };
                    }
                }
                let _ = writeln!(
                    out,
                    "<text x=\"{}\" y=\"{}\">{}</text>",
                    num(sx + LEG_SWATCH + 6.0),
                    num(cy + 0.36 * LEGEND_FS),
                    esc(&s.label)
                );
            }
            out.push_str("</g>\n");
        }
        out.push_str("</g>\n");
    }

    pub fn render(fig: &Figure) -> String {
        let rows = fig.rows.max(1);
        let cols = fig.cols.max(1);
        let pw = if fig.panel_width.is_finite() && fig.panel_width > 0.0 {
            fig.panel_width
        } else {
            520.0
        };
        let ph = if fig.panel_height.is_finite() && fig.panel_height > 0.0 {
            fig.panel_height
        } else {
            360.0
        };
        let band = if fig.title.trim().is_empty() {
            0.0
        } else {
            TITLE_BAND
        };
        let w = pw * cols as f64;
        let h = band + ph * rows as f64;
        let mut out = String::new();
        out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\" standalone=\"no\"?>\n");
        let _ = writeln!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">",
            w = num(w),
            h = num(h)
        );
        let _ = writeln!(
            out,
            "<rect x=\"0\" y=\"0\" width=\"{}\" height=\"{}\" fill=\"#ffffff\"/>",
            num(w),
            num(h)
        );
        let _ = writeln!(
            out,
            "<g font-family=\"{FONT}\" font-size=\"{}\">",
            num(TICK_FS)
        );
        if band > 0.0 {
            let _ = writeln!(
                out,
                "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"{}\" font-weight=\"bold\" fill=\"{TEXT_COLOR}\">{}</text>",
                num(w / 2.0),
                num(band / 2.0 + FIG_TITLE_FS * 0.36 + 2.0),
                num(FIG_TITLE_FS),
                esc(&fig.title)
            );
        }
        for idx in 0..rows * cols {
            let Some(ax) = fig.panels.get(idx) else {
                break;
            };
            let (r, c) = (idx / cols, idx % cols);
            let panel = Rect {
                x0: c as f64 * pw,
                y0: band + r as f64 * ph,
                x1: (c + 1) as f64 * pw,
                y1: band + (r + 1) as f64 * ph,
            };
            write_panel(&mut out, ax, idx, panel);
        }
        out.push_str("</g>\n</svg>\n");
        out
    }
}

#[cfg(test)]
mod tests {
    use super::svg::*;
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
    }

    fn assert_ticks(got: &[f64], want: &[f64]) {
        assert_eq!(got.len(), want.len(), "ticks {got:?} != {want:?}");
        for (g, w) in got.iter().zip(want) {
            assert!(close(*g, *w), "ticks {got:?} != {want:?}");
        }
    }

    /// Well-formed XML (balanced, matching tags; valid attributes and entities), root <svg>
    /// with the SVG namespace; returns the root's width and height.
    fn check_xml(svg: &str) -> (f64, f64) {
        use quick_xml::events::Event;
        let mut reader = quick_xml::Reader::from_str(svg);
        let mut depth = 0i64;
        let mut root: Option<(f64, f64)> = None;
        loop {
            match reader.read_event() {
                Ok(Event::Start(e)) => {
                    if depth == 0 {
                        assert_eq!(e.name().as_ref(), b"svg");
                        let mut w = None;
                        let mut h = None;
                        let mut ns = false;
                        for a in e.attributes() {
                            let a = a.expect("attribute");
                            let v = a.unescape_value().unwrap().to_string();
                            match a.key.as_ref() {
                                b"width" => w = v.parse().ok(),
                                b"height" => h = v.parse().ok(),
                                b"xmlns" => ns = v == "http://www.w3.org/2000/svg",
                                _ => {}
                            }
                        }
                        assert!(ns, "root lacks the SVG namespace");
                        root = Some((w.unwrap(), h.unwrap()));
                    }
                    for a in e.attributes() {
                        a.expect("attribute").unescape_value().expect("entities");
                    }
                    depth += 1;
                }
                Ok(Event::Empty(e)) => {
                    assert!(depth > 0, "element outside the root");
                    for a in e.attributes() {
                        a.expect("attribute").unescape_value().expect("entities");
                    }
                }
                Ok(Event::End(_)) => {
                    depth -= 1;
                    assert!(depth >= 0);
                }
                Ok(Event::Text(t)) => {
                    t.unescape().expect("text entities");
                }
                Ok(Event::Eof) => break,
                Ok(_) => {}
                Err(e) => panic!("malformed XML at {}: {e}", reader.buffer_position()),
            }
        }
        assert_eq!(depth, 0, "unbalanced tags");
        root.expect("no root element")
    }

    fn attr(tag: &str, name: &str) -> f64 {
        let key = format!(" {name}=\"");
        let start = tag.find(&key).unwrap() + key.len();
        let end = start + tag[start..].find('"').unwrap();
        tag[start..end].parse().unwrap()
    }

    fn tags<'a>(svg: &'a str, name: &str) -> Vec<&'a str> {
        let open = format!("<{name} ");
        svg.match_indices(&open)
            .map(|(i, _)| &svg[i..i + svg[i..].find('>').unwrap()])
            .collect()
    }

    fn line(x: Vec<f64>, y: Vec<f64>) -> Series {
        Series {
            x,
            y,
            ..Default::default()
        }
    }

    #[test]
    fn linear_scale_maps_known_points() {
        let xs = Scale {
            lo: 0.0,
            hi: 10.0,
            log: false,
            p0: 100.0,
            p1: 300.0,
        };
        assert!(close(xs.map(0.0), 100.0));
        assert!(close(xs.map(5.0), 200.0));
        assert!(close(xs.map(10.0), 300.0));
        assert!(close(xs.map(12.5), 350.0));
        // y axis: lo at the bottom pixel
        let ys = Scale {
            lo: -1.0,
            hi: 1.0,
            log: false,
            p0: 400.0,
            p1: 40.0,
        };
        assert!(close(ys.map(-1.0), 400.0));
        assert!(close(ys.map(0.0), 220.0));
        assert!(close(ys.map(0.5), 130.0));
    }

    #[test]
    fn log_scale_maps_known_points() {
        let s = Scale {
            lo: 1e-3,
            hi: 1e1,
            log: true,
            p0: 0.0,
            p1: 400.0,
        };
        assert!(close(s.map(1e-3), 0.0));
        assert!(close(s.map(1e-1), 200.0));
        assert!(close(s.map(1.0), 300.0));
        assert!(close(s.map(10f64.sqrt()), 350.0));
        assert!(!s.accepts(0.0) && !s.accepts(-1.0) && s.accepts(1e-300));
    }

    #[test]
    fn rendered_points_land_on_mapped_pixels() {
        // with xlim/ylim given, a marker at the centre of the limits sits mid-frame and
        // the frame corners are the limits
        let ax = Axes {
            xlim: Some((0.0, 4.0)),
            ylim: Some((10.0, 20.0)),
            series: vec![Series {
                x: vec![2.0, 0.0, 4.0],
                y: vec![15.0, 10.0, 20.0],
                style: Style::Markers,
                ..Default::default()
            }],
            ..Default::default()
        };
        let fig = Figure::new("", 1, 1, vec![ax.clone()]);
        let svg = fig.to_svg();
        let panel = Rect {
            x0: 0.0,
            y0: 0.0,
            x1: fig.panel_width,
            y1: fig.panel_height,
        };
        let lay = layout(&ax, panel, 18.0);
        let f = lay.frame;
        let circles = tags(&svg, "circle");
        assert_eq!(circles.len(), 3);
        let r = 0.006; // 2-decimal pixel output
        assert!((attr(circles[0], "cx") - (f.x0 + f.x1) / 2.0).abs() < r);
        assert!((attr(circles[0], "cy") - (f.y0 + f.y1) / 2.0).abs() < r);
        assert!((attr(circles[1], "cx") - f.x0).abs() < r);
        assert!((attr(circles[1], "cy") - f.y1).abs() < r);
        assert!((attr(circles[2], "cx") - f.x1).abs() < r);
        assert!((attr(circles[2], "cy") - f.y0).abs() < r);

        // log-log: 1e-2 of [1e-4, 1] is mid-frame in both directions
        let ax = Axes {
            xlog: true,
            ylog: true,
            xlim: Some((1e-4, 1.0)),
            ylim: Some((1e-4, 1.0)),
            series: vec![Series {
                x: vec![1e-2, 1e-3],
                y: vec![1e-2, 1e-1],
                style: Style::Markers,
                ..Default::default()
            }],
            ..Default::default()
        };
        let svg = Figure::new("", 1, 1, vec![ax.clone()]).to_svg();
        let f = layout(&ax, panel, 18.0).frame;
        let c = tags(&svg, "circle");
        assert!((attr(c[0], "cx") - (f.x0 + f.x1) / 2.0).abs() < r);
        assert!((attr(c[0], "cy") - (f.y0 + f.y1) / 2.0).abs() < r);
        assert!((attr(c[1], "cx") - (f.x0 + 0.25 * (f.x1 - f.x0))).abs() < r);
        assert!((attr(c[1], "cy") - (f.y1 - 0.75 * (f.y1 - f.y0))).abs() < r);
    }

    #[test]
    fn nice_ticks_for_common_ranges() {
        let (t, step) = nice_ticks(0.0, 1.0, 5);
        assert!(close(step, 0.2));
        assert_ticks(&t, &[0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        // exact decimals, not accumulated 0.6000000000000001
        assert_eq!(t[3], 0.6);

        let (t, step) = nice_ticks(0.013, 0.87, 5);
        assert!(close(step, 0.2));
        assert_ticks(&t, &[0.2, 0.4, 0.6, 0.8]);
        let (t, _) = nice_ticks(0.013, 0.87, 8);
        assert_ticks(&t, &[0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]);

        let (t, _) = nice_ticks(-3.7, 12.2, 5);
        assert_ticks(&t, &[0.0, 5.0, 10.0]);
        let (t, _) = nice_ticks(-3.7, 12.2, 8);
        assert_ticks(&t, &[-2.0, 0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0]);
        let (t, _) = nice_ticks(1200.0, 9800.0, 4);
        assert_ticks(&t, &[2000.0, 4000.0, 6000.0, 8000.0]);
        let (t, _) = nice_ticks(2.1e-6, 2.9e-6, 4);
        assert_ticks(&t, &[2.2e-6, 2.4e-6, 2.6e-6, 2.8e-6]);

        // the steps are always 1, 2 or 5 x 10^n
        for &(lo, hi) in &[(0.0, 3.3), (-7.0, 1e4), (0.5, 0.51), (1e8, 3e9)] {
            for target in 3..9 {
                let (t, step) = nice_ticks(lo, hi, target);
                let m = step / 10f64.powf(step.log10().floor());
                assert!([1.0, 2.0, 5.0, 10.0].iter().any(|n| close(m, *n)), "{step}");
                assert!(t.len() >= 2 && t.len() <= 2 * target + 1, "{lo} {hi} {t:?}");
                assert!(t
                    .iter()
                    .all(|v| *v >= lo - 1e-9 * hi.abs() && *v <= hi * (1.0 + 1e-9)));
            }
        }
    }

    #[test]
    fn linear_tick_labels() {
        let lab = |lo, hi, n| -> Vec<String> {
            linear_ticks(lo, hi, n)
                .major
                .into_iter()
                .map(|t| match t.1 {
                    TickText::Plain(s) => s,
                    TickText::Pow10(e) => format!("10^{e}"),
                })
                .collect()
        };
        assert_eq!(lab(0.0, 1.0, 5), ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        assert_eq!(lab(-2.0, 2.0, 4), ["\u{2212}2", "\u{2212}1", "0", "1", "2"]);
        assert_eq!(lab(0.0, 3e6, 3), ["0", "1e6", "2e6", "3e6"]);
        assert_eq!(
            lab(2.1e-6, 2.9e-6, 4),
            [
                "2.2e\u{2212}6",
                "2.4e\u{2212}6",
                "2.6e\u{2212}6",
                "2.8e\u{2212}6"
            ]
        );
    }

    #[test]
    fn log_ticks_are_decades_with_minor_ticks() {
        let t = log_ticks(1e-3, 2.0, 400.0, 40.0);
        let major: Vec<f64> = t.major.iter().map(|m| m.0).collect();
        assert_ticks(&major, &[1e-3, 1e-2, 1e-1, 1.0]);
        let exps: Vec<TickText> = t.major.iter().map(|m| m.1.clone()).collect();
        assert_eq!(exps, [-3, -2, -1, 0].map(TickText::Pow10).to_vec());
        // minor ticks 2..9 x 10^n inside the range: 8 per full decade plus 2 in [1, 2]
        assert_eq!(t.minor.len(), 3 * 8 + 1);
        assert!(t.minor.iter().any(|v| close(*v, 2e-3)));
        assert!(t.minor.iter().any(|v| close(*v, 9e-1)));
        assert!(t.minor.iter().any(|v| close(*v, 2.0)));
        assert!(t.minor.iter().all(|v| *v >= 1e-3 && *v <= 2.0 + 1e-12));

        // many decades in few pixels: every other decade labelled
        let t = log_ticks(1e-8, 1.0, 200.0, 40.0);
        let major: Vec<f64> = t.major.iter().map(|m| m.0).collect();
        assert_ticks(&major, &[1e-8, 1e-6, 1e-4, 1e-2, 1.0]);

        // less than a decade: labelled intermediate ticks
        let t = log_ticks(2.0, 8.0, 300.0, 40.0);
        assert!(t.major.len() >= 2);
        assert!(t.major.iter().all(|m| m.0 >= 2.0 && m.0 <= 8.0));
    }

    #[test]
    fn auto_range_uses_finite_data_with_margin() {
        let v = [0.0, f64::NAN, 10.0, f64::INFINITY, 5.0];
        let (lo, hi) = auto_range(v.iter().copied(), None, false);
        assert!(close(lo, -0.3) && close(hi, 10.3));
        let (lo, hi) = auto_range(v.iter().copied(), Some((2.0, 1.0)), false);
        assert_eq!((lo, hi), (1.0, 2.0));
        // log: non-positive values ignored; limits 3% of the decades beyond the data
        let v = [-1.0, 0.0, 1e-2, 1e2];
        let (lo, hi) = auto_range(v.iter().copied(), None, true);
        assert!(close(lo.log10(), -2.12) && close(hi.log10(), 2.12));
        // an unusable log limit falls back to the data
        let (lo, _) = auto_range(v.iter().copied(), Some((0.0, 1.0)), true);
        assert!(lo > 0.0);
        // no data at all
        assert_eq!(auto_range(std::iter::empty(), None, false), (0.0, 1.0));
        assert_eq!(auto_range(std::iter::empty(), None, true), (1.0, 10.0));
        // a single value gets a window around it
        let (lo, hi) = auto_range([3.0].into_iter(), None, false);
        assert!(lo < 3.0 && hi > 3.0);
    }

    #[test]
    fn nan_breaks_a_line_into_two_polylines() {
        let s = line(
            vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
            vec![0.0, 1.0, 2.0, f64::NAN, 4.0, 5.0],
        );
        let xs = Scale {
            lo: 0.0,
            hi: 5.0,
            log: false,
            p0: 0.0,
            p1: 500.0,
        };
        let ys = Scale {
            lo: 0.0,
            hi: 5.0,
            log: false,
            p0: 500.0,
            p1: 0.0,
        };
        let clip = Rect {
            x0: -1.0,
            y0: -1.0,
            x1: 501.0,
            y1: 501.0,
        };
        let segs = segments(&s, &xs, &ys, &clip);
        assert_eq!(segs.len(), 2);
        assert_eq!(segs[0], vec![(0.0, 500.0), (100.0, 400.0), (200.0, 300.0)]);
        assert_eq!(segs[1], vec![(400.0, 100.0), (500.0, 0.0)]);

        // in the document too; an infinite x breaks it once more
        let mut s2 = s.clone();
        s2.x[1] = f64::INFINITY;
        let svg = Figure::new(
            "",
            1,
            1,
            vec![Axes {
                series: vec![s],
                ..Default::default()
            }],
        )
        .to_svg();
        assert_eq!(svg.matches("<polyline").count(), 2);
        let svg = Figure::new(
            "",
            1,
            1,
            vec![Axes {
                series: vec![s2],
                ..Default::default()
            }],
        )
        .to_svg();
        // [0] alone draws nothing, [2], [4, 5]: one polyline left
        assert_eq!(svg.matches("<polyline").count(), 1);
    }

    #[test]
    fn lines_are_cut_at_the_limits() {
        // a line leaving the window and coming back becomes two clipped pieces
        let s = line(vec![0.0, 1.0, 2.0, 3.0], vec![0.5, 3.0, 3.0, 0.5]);
        let xs = Scale {
            lo: 0.0,
            hi: 3.0,
            log: false,
            p0: 0.0,
            p1: 300.0,
        };
        let ys = Scale {
            lo: 0.0,
            hi: 1.0,
            log: false,
            p0: 100.0,
            p1: 0.0,
        };
        let clip = Rect {
            x0: 0.0,
            y0: 0.0,
            x1: 300.0,
            y1: 100.0,
        };
        let segs = segments(&s, &xs, &ys, &clip);
        assert_eq!(segs.len(), 2);
        assert!(close(segs[0][1].0, 20.0) && close(segs[0][1].1, 0.0));
        assert!(close(segs[1][0].0, 280.0) && close(segs[1][0].1, 0.0));
        for p in segs.iter().flatten() {
            assert!(p.0 >= 0.0 && p.0 <= 300.0 && p.1 >= 0.0 && p.1 <= 100.0);
        }
        // and the panel's plot group is clipped
        let svg = Figure::new(
            "",
            1,
            1,
            vec![Axes {
                series: vec![s],
                ylim: Some((0.0, 1.0)),
                ..Default::default()
            }],
        )
        .to_svg();
        assert!(svg.contains("<clipPath id=\"gw-clip-0\">"));
        assert!(svg.contains("clip-path=\"url(#gw-clip-0)\""));
    }

    #[test]
    fn rings_are_open_circles_larger_than_markers_at_the_same_points() {
        let pts = vec![1.0, 2.0, 3.0];
        let dots = Series {
            label: "dots".into(),
            x: pts.clone(),
            y: pts.clone(),
            style: Style::Markers,
            ..Default::default()
        };
        let rings = Series {
            label: "rings".into(),
            style: Style::Rings,
            ..dots.clone()
        };
        let ax = Axes {
            series: vec![dots, rings],
            ..Default::default()
        };
        let svg = Figure::new("", 1, 1, vec![ax]).to_svg();
        let c = tags(&svg, "circle");
        // 3 dots + 3 rings, legend: 3 dots + 1 ring
        assert_eq!(c.len(), 10);
        let open: Vec<&&str> = c.iter().filter(|t| t.contains("fill=\"none\"")).collect();
        assert_eq!(open.len(), 1, "legend ring");
        assert!(svg.contains("<g fill=\"none\" stroke="));
        let (r_dot, r_ring) = (attr(c[0], "r"), attr(c[3], "r"));
        assert!(r_ring > r_dot + 1.0, "{r_dot} {r_ring}");
        for k in 0..3 {
            assert_eq!(attr(c[k], "cx"), attr(c[k + 3], "cx"));
            assert_eq!(attr(c[k], "cy"), attr(c[k + 3], "cy"));
        }
    }

    #[test]
    fn non_positive_points_are_dropped_on_log_axes() {
        let s = Series {
            x: vec![1.0, 2.0, 3.0, 4.0, 5.0],
            y: vec![1.0, -1.0, 0.0, 2.0, 3.0],
            style: Style::Markers,
            ..Default::default()
        };
        let ax = Axes {
            ylog: true,
            series: vec![s.clone()],
            ..Default::default()
        };
        let svg = Figure::new("", 1, 1, vec![ax]).to_svg();
        assert_eq!(tags(&svg, "circle").len(), 3);
        // as a line: [1] alone, then [4, 5]
        let xs = Scale {
            lo: 1.0,
            hi: 5.0,
            log: false,
            p0: 0.0,
            p1: 100.0,
        };
        let ys = Scale {
            lo: 1.0,
            hi: 3.0,
            log: true,
            p0: 100.0,
            p1: 0.0,
        };
        let clip = Rect {
            x0: -1.0,
            y0: -1.0,
            x1: 101.0,
            y1: 101.0,
        };
        let segs = segments(&line(s.x.clone(), s.y.clone()), &xs, &ys, &clip);
        assert_eq!(segs.len(), 1);
        assert_eq!(segs[0].len(), 2);
        assert!(close(segs[0][0].0, 75.0));
        // and the automatic limits ignore them
        let ax = Axes {
            ylog: true,
            xlog: true,
            series: vec![line(vec![-1.0, 1.0, 100.0], vec![5.0, 1.0, 100.0])],
            ..Default::default()
        };
        let lay = layout(
            &ax,
            Rect {
                x0: 0.0,
                y0: 0.0,
                x1: 520.0,
                y1: 360.0,
            },
            18.0,
        );
        assert!(lay.xs.lo > 0.0 && lay.ys.lo > 0.0);
        assert!(close(lay.xs.lo.log10(), -0.06));
    }

    #[test]
    fn marker_alpha_is_clamped() {
        let s = Series {
            x: vec![1.0, 2.0, 3.0, 4.0, 5.0],
            y: vec![1.0, 2.0, 3.0, 4.0, 5.0],
            style: Style::Markers,
            alpha: Some(vec![-0.5, 0.25, 2.0, f64::NAN]),
            ..Default::default()
        };
        let xs = Scale {
            lo: 0.0,
            hi: 6.0,
            log: false,
            p0: 0.0,
            p1: 600.0,
        };
        let ys = Scale {
            lo: 0.0,
            hi: 6.0,
            log: false,
            p0: 600.0,
            p1: 0.0,
        };
        let clip = Rect {
            x0: 0.0,
            y0: 0.0,
            x1: 600.0,
            y1: 600.0,
        };
        let m = markers(&s, &xs, &ys, &clip);
        // alpha <= 0 and NaN are invisible; a missing alpha is opaque
        let a: Vec<f64> = m.iter().map(|p| p.2).collect();
        assert_eq!(a, [0.25, 1.0, 1.0]);
        let svg = Figure::new(
            "",
            1,
            1,
            vec![Axes {
                series: vec![s],
                ..Default::default()
            }],
        )
        .to_svg();
        let circles = tags(&svg, "circle");
        // 3 data markers + 3 legend dots are absent (no label): 3 circles
        assert_eq!(circles.len(), 3);
        assert!(svg.contains("fill-opacity=\"0.25\""));
    }

    #[test]
    fn end_labels_are_spread_apart() {
        let y = spread_labels(&[100.0, 101.0, 300.0], 13.0, 0.0, 1000.0);
        assert!((y[1] - y[0]).abs() >= 13.0 - 1e-9);
        assert!(close((y[0] + y[1]) / 2.0, 100.5));
        assert!(close(y[2], 300.0));
        // unsorted input, clamped to the bottom
        let y = spread_labels(&[995.0, 50.0, 990.0], 13.0, 0.0, 1000.0);
        assert!(close(y[1], 50.0));
        assert!(y[0] <= 1000.0 && y[2] <= 1000.0 && (y[0] - y[2]).abs() >= 13.0 - 1e-9);
        assert!(y[0] > y[2]);
        // cascading clusters
        let y = spread_labels(&[10.0, 10.0, 10.0, 22.0], 10.0, 0.0, 100.0);
        let mut s = y.clone();
        s.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert!(s.windows(2).all(|w| w[1] - w[0] >= 10.0 - 1e-9), "{y:?}");

        // in a figure: two series ending at the same point get separate labels
        let mk = |label: &str| Series {
            label: label.into(),
            x: vec![0.0, 1.0],
            y: vec![0.0, 1.0],
            label_at_end: true,
            ..Default::default()
        };
        let svg = Figure::new(
            "",
            1,
            1,
            vec![Axes {
                series: vec![mk("A"), mk("B")],
                ..Default::default()
            }],
        )
        .to_svg();
        let ya: Vec<f64> = tags(&svg, "text")
            .into_iter()
            .filter(|t| t.contains("fill=\"#0072B2\"") || t.contains("fill=\"#D55E00\""))
            .map(|t| attr(t, "y"))
            .collect();
        assert_eq!(ya.len(), 2);
        assert!((ya[0] - ya[1]).abs() >= END_LINE_H - 0.01);
    }

    #[test]
    fn end_labels_near_the_right_edge_go_outside_the_frame() {
        let ax = Axes {
            series: vec![Series {
                label: "LA".into(),
                x: vec![0.0, 1.0],
                y: vec![0.0, 1.0],
                label_at_end: true,
                ..Default::default()
            }],
            ..Default::default()
        };
        let svg = Figure::new("", 1, 1, vec![ax]).to_svg();
        let frame = tags(&svg, "rect")
            .into_iter()
            .find(|t| t.contains("fill=\"none\""))
            .unwrap();
        let right = attr(frame, "x") + attr(frame, "width");
        let label = tags(&svg, "text")
            .into_iter()
            .find(|t| t.contains(&format!("fill=\"{}\"", PALETTE[0])))
            .unwrap();
        assert!(attr(label, "x") > right);
        assert!(attr(label, "x") + 2.0 * 11.0 < 520.0);
    }

    #[test]
    fn legend_avoids_the_data() {
        // a rising diagonal: the legend goes into the empty top-left or bottom-right corner
        let ax = Axes {
            series: vec![Series {
                label: "diagonal".into(),
                x: vec![0.0, 1.0],
                y: vec![0.0, 1.0],
                ..Default::default()
            }],
            ..Default::default()
        };
        let panel = Rect {
            x0: 0.0,
            y0: 0.0,
            x1: 520.0,
            y1: 360.0,
        };
        let lay = layout(&ax, panel, 18.0);
        let svg = Figure::new("", 1, 1, vec![ax]).to_svg();
        let leg = tags(&svg, "rect")
            .into_iter()
            .find(|t| t.contains("fill-opacity"))
            .unwrap();
        let (x, y) = (attr(leg, "x"), attr(leg, "y"));
        let (w, h) = (attr(leg, "width"), attr(leg, "height"));
        let (a, b) = (
            (lay.xs.map(0.0), lay.ys.map(0.0)),
            (lay.xs.map(1.0), lay.ys.map(1.0)),
        );
        let side =
            |px: f64, py: f64| ((b.0 - a.0) * (py - a.1) - (b.1 - a.1) * (px - a.0)).signum();
        let s: Vec<f64> = [(x, y), (x + w, y), (x, y + h), (x + w, y + h)]
            .iter()
            .map(|p| side(p.0, p.1))
            .collect();
        assert!(s.iter().all(|v| *v == s[0]), "legend crosses the line");
        assert!(
            x > lay.frame.x0 && x + w < lay.frame.x1,
            "legend inside the frame"
        );
    }

    #[test]
    fn text_is_escaped() {
        assert_eq!(esc("a<b & c>\"d\""), "a&lt;b &amp; c&gt;&quot;d&quot;");
        assert_eq!(esc("it's\u{1}"), "it&apos;s");
        let ax = Axes {
            title: "<T&>".into(),
            xlabel: "x < 1".into(),
            ylabel: "\"y\"".into(),
            series: vec![Series {
                label: "a&b".into(),
                x: vec![0.0, 1.0],
                y: vec![0.0, 1.0],
                color: Some("red\"/><x".into()),
                label_at_end: true,
                ..Default::default()
            }],
            ..Default::default()
        };
        let svg = Figure::new("R&D <test>", 1, 1, vec![ax]).to_svg();
        assert!(svg.contains("R&amp;D &lt;test&gt;"));
        assert!(!svg.contains("<test>") && !svg.contains("<T&>") && !svg.contains("<x"));
        assert!(svg.contains("&lt;T&amp;&gt;") && svg.contains("&quot;y&quot;"));
        check_xml(&svg);
    }

    #[test]
    fn output_is_well_formed_svg_of_the_right_size() {
        let x: Vec<f64> = (0..50).map(|i| i as f64 / 10.0).collect();
        let styles = [
            Style::Line,
            Style::Dashed,
            Style::Markers,
            Style::LineMarkers,
        ];
        let panels: Vec<Axes> = (0..6)
            .map(|p| Axes {
                title: format!("panel {p}"),
                xlabel: "x".into(),
                ylabel: "y".into(),
                xlog: p % 2 == 1,
                ylog: p >= 3,
                series: styles
                    .iter()
                    .enumerate()
                    .map(|(i, st)| Series {
                        label: format!("s{i}"),
                        x: x.clone(),
                        y: x.iter().map(|v| (v + 0.1).powi(i as i32) - 0.5).collect(),
                        style: *st,
                        alpha: (i == 2).then(|| x.iter().map(|v| v / 5.0).collect()),
                        label_at_end: i % 2 == 0,
                        ..Default::default()
                    })
                    .collect(),
                ..Default::default()
            })
            .collect();
        let fig = Figure::new("figure & title", 2, 3, panels);
        let svg = fig.to_svg();
        let (w, h) = check_xml(&svg);
        assert_eq!(w, 3.0 * 520.0);
        assert_eq!(h, TITLE_BAND + 2.0 * 360.0);
        assert!(svg.starts_with("<?xml"));
        assert!(svg.contains("version=\"1.1\""));
        for i in 0..6 {
            assert!(svg.contains(&format!("id=\"gw-clip-{i}\"")));
        }
        // log axes carry superscript decade labels
        assert!(svg.contains("baseline-shift=\"super\""));
        // compact numbers: no coordinate with more than 2 decimals
        for t in tags(&svg, "circle") {
            for a in ["cx", "cy"] {
                let key = format!(" {a}=\"");
                let s = &t[t.find(&key).unwrap() + key.len()..];
                let v = &s[..s.find('"').unwrap()];
                assert!(v.split('.').nth(1).is_none_or(|d| d.len() <= 2), "{v}");
            }
        }

        // degenerate figures still make valid documents
        let empty = Figure::new("", 2, 2, vec![Axes::default()]).to_svg();
        assert_eq!(check_xml(&empty), (1040.0, 720.0));
        let mut tiny = fig.clone();
        tiny.panel_width = 90.0;
        tiny.panel_height = 60.0;
        assert_eq!(check_xml(&tiny.to_svg()), (270.0, TITLE_BAND + 120.0));
        let none = Figure::new("t", 0, 0, vec![]).to_svg();
        check_xml(&none);
        let nan = Figure::new(
            "",
            1,
            1,
            vec![Axes {
                xlog: true,
                ylog: true,
                series: vec![line(vec![f64::NAN, -1.0], vec![0.0, f64::INFINITY])],
                ..Default::default()
            }],
        )
        .to_svg();
        check_xml(&nan);
    }

    #[test]
    fn legend_lists_labelled_series() {
        let ax = Axes {
            series: vec![
                Series {
                    label: "first".into(),
                    x: vec![0.0, 1.0],
                    y: vec![0.0, 1.0],
                    ..Default::default()
                },
                Series {
                    label: "".into(),
                    x: vec![0.0, 1.0],
                    y: vec![1.0, 0.0],
                    ..Default::default()
                },
                Series {
                    label: "third".into(),
                    x: vec![0.0, 1.0],
                    y: vec![0.5, 0.5],
                    style: Style::Dashed,
                    ..Default::default()
                },
            ],
            ..Default::default()
        };
        let svg = Figure::new("", 1, 1, vec![ax]).to_svg();
        assert!(svg.contains(">first</text>") && svg.contains(">third</text>"));
        assert_eq!(svg.matches("stroke-dasharray").count(), 2); // the series and its swatch
                                                                // palette by series index
        assert!(svg.contains(&format!("stroke=\"{}\"", PALETTE[0])));
        assert!(svg.contains(&format!("stroke=\"{}\"", PALETTE[2])));
    }

    #[test]
    fn compact_numbers() {
        assert_eq!(num(1.234567), "1.23");
        assert_eq!(num(2.0), "2");
        assert_eq!(num(2.5), "2.5");
        assert_eq!(num(-0.001), "0");
        assert_eq!(num(f64::NAN), "0");
        assert_eq!(num(-12.345), "-12.35");
    }
}
