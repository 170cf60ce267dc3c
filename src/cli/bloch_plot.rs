//! The paper's layout for Bloch sweeps: Re what against khat (linear) above Im what against
//! khat (log-log), one labelled curve per branch.

use grainwave::bloch::{BlochSolver, Branch, Sweep};
use grainwave::io::plot::{Axes, Figure, Series, Style};
use grainwave::model::units::khat_from_rk;

const COLORS: [&str; 6] = [
    "#1f77b4", "#d62728", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b",
];

/// The abscissa: khat signed along the line for a straight sweep through Gamma (Gamma at 0,
/// the far side positive; the log-log damping panel then shows the positive side), otherwise
/// the distance along the sweep.
fn abscissa(sweep: &Sweep) -> Vec<f64> {
    let ks: Vec<[f64; 3]> = sweep.points.iter().map(|p| p.point.k).collect();
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (Some(&first), Some(&last)) = (ks.first(), ks.last()) else {
        return Vec::new();
    };
    let d = [last[0] - first[0], last[1] - first[1], last[2] - first[2]];
    let nd = dot(d, d).sqrt();
    let collinear = nd > 0.0
        && ks.iter().all(|&k| {
            let c = [
                k[1] * d[2] - k[2] * d[1],
                k[2] * d[0] - k[0] * d[2],
                k[0] * d[1] - k[1] * d[0],
            ];
            dot(c, c).sqrt() <= 1e-9 * dot(k, k).sqrt() * nd
        });
    let crosses = ks.iter().any(|&k| dot(k, d) < 0.0) && ks.iter().any(|&k| dot(k, d) > 0.0);
    if collinear && crosses {
        ks.iter()
            .map(|&k| khat_from_rk(dot(k, k).sqrt()).copysign(dot(k, d)))
            .collect()
    } else {
        sweep.points.iter().map(|p| p.khat).collect()
    }
}

/// One series per (branch, occurrence): LA, TA, TA, LO, TO, TO.
pub fn figure(sweep: &Sweep, solver: &BlochSolver, ticks: &[(usize, String)]) -> Figure {
    let x = abscissa(sweep);
    let mut re_series = Vec::new();
    let mut im_series = Vec::new();
    let slots = [
        (Branch::LA, 0),
        (Branch::TA, 0),
        (Branch::TA, 1),
        (Branch::LO, 0),
        (Branch::TO, 0),
        (Branch::TO, 1),
    ];
    for (si, (b, occ)) in slots.iter().enumerate() {
        let pick = |p: &grainwave::bloch::SweepPoint| {
            p.point
                .modes
                .iter()
                .filter(|m| m.branch == *b)
                .nth(*occ)
                .map(|m| m.root.omega)
        };
        let re: Vec<f64> = sweep
            .points
            .iter()
            .map(|p| pick(p).map_or(f64::NAN, |w| w.re))
            .collect();
        let im: Vec<f64> = sweep
            .points
            .iter()
            .map(|p| pick(p).map_or(f64::NAN, |w| w.im))
            .collect();
        let label = if b.multiplicity() == 2 {
            format!("{}{}", b.name(), occ + 1)
        } else {
            b.name().to_string()
        };
        let style = if *occ == 1 {
            Style::Dashed
        } else {
            Style::Line
        };
        re_series.push(Series {
            label: label.clone(),
            x: x.clone(),
            y: re,
            style,
            color: Some(COLORS[si].into()),
            alpha: None,
            label_at_end: true,
        });
        im_series.push(Series {
            label,
            x: x.clone(),
            y: im,
            style,
            color: Some(COLORS[si].into()),
            alpha: None,
            label_at_end: true,
        });
    }
    // labels are followed per straight segment of a path: break the curves at the inner
    // corners instead of drawing a vertical jump where two segments label differently
    let corners: Vec<usize> = ticks
        .iter()
        .map(|t| t.0)
        .filter(|&i| i > 0 && i + 1 < x.len())
        .collect();
    if !corners.is_empty() {
        for s in re_series.iter_mut().chain(im_series.iter_mut()) {
            let (mut nx, mut ny) = (Vec::new(), Vec::new());
            for i in 0..s.x.len() {
                nx.push(s.x[i]);
                ny.push(s.y[i]);
                if corners.contains(&i) {
                    nx.push(s.x[i]);
                    ny.push(f64::NAN);
                }
            }
            s.x = nx;
            s.y = ny;
        }
    }
    let law = solver.model.law;
    let title = format!(
        "{} lattice: zeta = {}, rK = {}, rD = {}, Q = {}",
        solver.model.lattice.kind().to_string().to_uppercase(),
        law.zeta(),
        law.rk(),
        law.rd(),
        solver.model.q
    );
    let xlabel = if ticks.is_empty() {
        "khat = 2Rk/pi".to_string()
    } else {
        let names: Vec<&str> = ticks.iter().map(|t| t.1.as_str()).collect();
        format!("path {} (khat distance)", names.join("-"))
    };
    let positive_x = x.iter().all(|v| *v > 0.0);
    let top = Axes {
        title: "dispersion".into(),
        xlabel: xlabel.clone(),
        ylabel: "Re what = Re w sqrt(m/kn)".into(),
        series: re_series,
        ..Default::default()
    };
    let bottom = Axes {
        title: "damping".into(),
        xlabel,
        ylabel: "Im what = Im w sqrt(m/kn)".into(),
        xlog: positive_x && ticks.is_empty(),
        ylog: true,
        series: im_series,
        ..Default::default()
    };
    Figure::new(title, 2, 1, vec![top, bottom])
}

#[cfg(test)]
mod tests {
    use super::abscissa;
    use grainwave::bloch::sweep::straight_line;
    use grainwave::bloch::BlochSolver;
    use grainwave::model::{ContactLaw, Lattice, Model};

    fn sweep(dir: [f64; 3], khats: &[f64]) -> grainwave::bloch::Sweep {
        let m = Model::new(
            Lattice::fcc(),
            ContactLaw::nondimensional(0.05, 1.0, 0.5).unwrap(),
            0.4,
        )
        .unwrap();
        let s = BlochSolver::new(m).unwrap();
        s.sweep(&straight_line(dir, khats), Some(dir)).unwrap()
    }

    #[test]
    fn a_line_through_gamma_gets_a_signed_khat_axis() {
        let khats = [-1.0, -0.5, 0.0, 0.25, 1.0];
        let x = abscissa(&sweep([0.3, -0.5, 0.8], &khats));
        for (a, b) in x.iter().zip(khats) {
            assert!((a - b).abs() <= 1e-15, "{x:?}");
        }
        // from Gamma outward it is the distance along the sweep, i.e. khat itself
        let out = sweep([1.0, 0.0, 0.0], &[0.1, 0.5, 0.9]);
        let x = abscissa(&out);
        for (a, p) in x.iter().zip(&out.points) {
            assert_eq!(*a, p.khat);
        }
        assert!((x[2] - 0.9).abs() <= 1e-15);
    }
}
