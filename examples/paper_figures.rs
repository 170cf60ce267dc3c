//! Figures 3 and 4 of Kruyt 2012: dispersion (Re what, linear) above damping (Im what, log-log)
//! against khat = 2Rk/pi, k along [001], all six branches labelled.
//!
//!     cargo run --release --example paper_figures      # writes output/figure3.svg, figure4.svg
//!
//! Figure 3: BCC zeta = 0.05 | FCC zeta = 0.05 | FCC zeta = 0.025, rK = rD = 1.
//! Figure 4: BCC zeta = 0.05 with rK = 0.5, rD = 1 | rK = 1, rD = 1 | rK = 1, rD = 0.5.

use grainwave::bloch::sweep::{logspace, straight_line};
use grainwave::bloch::{BlochSolver, Branch, Sweep};
use grainwave::io::plot::{Axes, Figure, Series, Style};
use grainwave::model::{ContactLaw, Lattice, Model};

const COLORS: [&str; 4] = ["#0072B2", "#D55E00", "#009E73", "#CC79A7"];

fn column(title: &str, sweep: &Sweep) -> (Axes, Axes) {
    let x: Vec<f64> = sweep.points.iter().map(|p| p.khat).collect();
    let mut re = Vec::new();
    let mut im = Vec::new();
    for (ci, (b, occ)) in [
        (Branch::LA, 0),
        (Branch::TA, 0),
        (Branch::TA, 1),
        (Branch::LO, 0),
        (Branch::TO, 0),
        (Branch::TO, 1),
    ]
    .into_iter()
    .enumerate()
    {
        let pick = |p: &grainwave::bloch::SweepPoint| {
            p.point
                .modes
                .iter()
                .filter(|m| m.branch == b)
                .nth(occ)
                .map(|m| m.root.omega)
        };
        let color = COLORS[match ci {
            0 => 0,
            1 | 2 => 1,
            3 => 2,
            _ => 3,
        }];
        // the transverse branches are doubly degenerate along [001]: draw the second dashed
        let style = if occ == 1 { Style::Dashed } else { Style::Line };
        let label = if occ == 1 {
            String::new()
        } else {
            b.name().to_string()
        };
        re.push(Series {
            label: label.clone(),
            x: x.clone(),
            y: sweep
                .points
                .iter()
                .map(|p| pick(p).map_or(f64::NAN, |w| w.re))
                .collect(),
            style,
            color: Some(color.into()),
            alpha: None,
            label_at_end: occ == 0,
        });
        im.push(Series {
            label,
            x: x.clone(),
            y: sweep
                .points
                .iter()
                .map(|p| pick(p).map_or(f64::NAN, |w| w.im))
                .collect(),
            style,
            color: Some(color.into()),
            alpha: None,
            label_at_end: occ == 0,
        });
    }
    let top = Axes {
        title: title.into(),
        xlabel: "khat = 2Rk/pi".into(),
        ylabel: "Re what".into(),
        xlim: Some((0.0, 1.0)),
        series: re,
        ..Default::default()
    };
    let bottom = Axes {
        title: String::new(),
        xlabel: "khat = 2Rk/pi".into(),
        ylabel: "Im what".into(),
        xlog: true,
        ylog: true,
        xlim: Some((0.01, 1.0)),
        series: im,
        ..Default::default()
    };
    (top, bottom)
}

fn figure(
    name: &str,
    title: &str,
    cases: &[(&str, Lattice, f64, f64, f64)],
) -> grainwave::Result<()> {
    let khats = logspace(0.01, 1.0, 400);
    let dir = [0.0, 0.0, 1.0];
    let ks = straight_line(dir, &khats);
    let mut tops = Vec::new();
    let mut bottoms = Vec::new();
    for (label, lat, zeta, rk, rd) in cases {
        let model = Model::new(
            lat.clone(),
            ContactLaw::nondimensional(*zeta, *rk, *rd)?,
            0.4,
        )?;
        let sweep = BlochSolver::new(model)?.sweep(&ks, Some(dir))?;
        let (t, b) = column(label, &sweep);
        tops.push(t);
        bottoms.push(b);
    }
    let n = tops.len();
    tops.extend(bottoms);
    let mut fig = Figure::new(title, 2, n, tops);
    fig.panel_width = 430.0;
    fig.panel_height = 330.0;
    let path = std::path::Path::new("output").join(name);
    grainwave::io::atomic::write_atomic(&path, fig.to_svg().as_bytes())?;
    println!("wrote {}", path.display());
    Ok(())
}

fn main() -> grainwave::Result<()> {
    figure(
        "figure3.svg",
        "Kruyt 2012, Figure 3: rK = 1, rD = 1, Q = 0.4, k along [001]",
        &[
            ("BCC, zeta = 0.05", Lattice::bcc(), 0.05, 1.0, 1.0),
            ("FCC, zeta = 0.05", Lattice::fcc(), 0.05, 1.0, 1.0),
            ("FCC, zeta = 0.025", Lattice::fcc(), 0.025, 1.0, 1.0),
        ],
    )?;
    figure(
        "figure4.svg",
        "Kruyt 2012, Figure 4: BCC, zeta = 0.05, Q = 0.4, k along [001]",
        &[
            ("rK = 0.5, rD = 1", Lattice::bcc(), 0.05, 0.5, 1.0),
            ("rK = 1, rD = 1", Lattice::bcc(), 0.05, 1.0, 1.0),
            ("rK = 1, rD = 0.5", Lattice::bcc(), 0.05, 1.0, 0.5),
        ],
    )?;
    Ok(())
}
