//! Writes `output/plot_demo.svg`: linear lines with end labels above, log-log lines plus a
//! marker cloud with per-point opacity below.
//!
//! `cargo run --release --example plot_demo`

use grainwave::io::plot::{Axes, Figure, Series, Style};

fn main() -> std::io::Result<()> {
    let n = 200;
    let k: Vec<f64> = (0..=n).map(|i| i as f64 / n as f64).collect();
    let pi = std::f64::consts::PI;

    // top: acoustic and optical-like branches on [0, 1], one with a gap of NaN
    let acoustic = |c: f64| -> Vec<f64> { k.iter().map(|&x| c * (pi * x / 2.0).sin()).collect() };
    let optical = |c: f64, d: f64| -> Vec<f64> {
        k.iter()
            .map(|&x| (c * c - d * (pi * x / 2.0).sin().powi(2)).sqrt())
            .collect()
    };
    let mut to2 = optical(2.6, 1.2);
    for v in to2.iter_mut().skip(90).take(20) {
        *v = f64::NAN;
    }
    let line = |label: &str, y: Vec<f64>, style: Style| Series {
        label: label.into(),
        x: k.clone(),
        y,
        style,
        label_at_end: true,
        ..Default::default()
    };
    let top = Axes {
        title: "dispersion".into(),
        xlabel: "khat = 2Rk/pi".into(),
        ylabel: "Re what".into(),
        series: vec![
            line("LA", acoustic(1.9), Style::Line),
            line("TA1", acoustic(1.15), Style::Line),
            line("TA2", acoustic(1.1), Style::Dashed),
            line("LO", optical(3.1, 2.0), Style::Line),
            line("TO1", optical(2.6, 1.0), Style::Line),
            line("TO2", to2, Style::Dashed),
        ],
        ..Default::default()
    };

    // bottom: damping power laws on log-log axes plus a weighted cloud
    let kl: Vec<f64> = (0..=120)
        .map(|i| 10f64.powf(-2.5 + 2.5 * i as f64 / 120.0))
        .collect();
    let power = |label: &str, a: f64, p: f64, style: Style| Series {
        label: label.into(),
        x: kl.clone(),
        y: kl.iter().map(|&x| a * x.powf(p)).collect(),
        style,
        label_at_end: true,
        ..Default::default()
    };
    let mut cx = Vec::new();
    let mut cy = Vec::new();
    let mut ca = Vec::new();
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..400 {
        let lx = -2.5 + 2.5 * rnd();
        let x = 10f64.powf(lx);
        let y = 0.05 * x.powf(1.5) * 10f64.powf(0.4 * (rnd() - 0.5));
        cx.push(x);
        cy.push(y);
        ca.push(1.4 * rnd() - 0.2); // deliberately outside [0, 1] at times: clamped
    }
    cx.push(-1.0); // dropped on a log axis
    cy.push(0.1);
    ca.push(1.0);
    let bottom = Axes {
        title: "damping".into(),
        xlabel: "khat".into(),
        ylabel: "Im what".into(),
        xlog: true,
        ylog: true,
        series: vec![
            power("LA ~ k^2", 0.02, 2.0, Style::Line),
            power("TA ~ k^2", 0.008, 2.0, Style::Dashed),
            power("LO ~ const", 0.05, 0.0, Style::Line),
            Series {
                label: "finite lattice (weight)".into(),
                x: cx,
                y: cy,
                style: Style::Markers,
                alpha: Some(ca),
                ..Default::default()
            },
        ],
        ..Default::default()
    };
    let fig = Figure::new(
        "SC lattice: zeta = 0.1, rK = 1, rD = 0.5, Q = 1 & <demo>",
        2,
        1,
        vec![top, bottom],
    );
    std::fs::create_dir_all("output")?;
    std::fs::write("output/plot_demo.svg", fig.to_svg())?;
    println!("wrote output/plot_demo.svg");
    Ok(())
}
