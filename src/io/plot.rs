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

    pub fn render(fig: &Figure) -> String {
        // minimal placeholder renderer: replaced by the full implementation
        let w = fig.panel_width * fig.cols as f64;
        let h = fig.panel_height * fig.rows as f64;
        format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\"><text x=\"10\" y=\"20\">{}</text></svg>\n", fig.title)
    }
}
