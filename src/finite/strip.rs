//! Windows high up the strip: every root with Re w in [a, b], however heavily damped.
//!
//! A window's own search is a disk about its centre c on the real axis, widened as far up
//! as the in-window roots it meets. A root with Re w in the window but a large Im w sits
//! behind every root nearer c, and the disk either never reaches it or must hold thousands
//! of roots to: FCC 6x6x5 periodic at zeta 0.719, rK 1, rD 0, Q 0.298, window 0.777:0.808
//! has its 8 roots at Im w = 2.11 behind 1,027 nearer ones, and returned none of them.
//!
//! On a periodic block the unit cell gives the whole spectrum beforehand (the Bloch roots
//! at the block's allowed wave vectors), so the search knows where the window's roots are:
//! * the window's own search is capped at the height where its disk would hold more than
//!   [`MAIN_CAP`] roots ([`main_height`]);
//! * every predicted in-window root beyond it is reached by a disk of its own ([`plan`]):
//!   an nev-mode solve of the QEP about a complex target just below the root, whose nev is
//!   the number of roots the spectrum puts within the disk (at most [`DISK_CAP`] where the
//!   gaps allow), so that each disk is proved complete by its own guard;
//! * the disks' in-window roots are merged without duplicates ([`Region::holds`]).
//!
//! The prediction decides where to look; what is returned is the finite block's own roots
//! and vectors, each disk complete about its target, and a count that falls short of the
//! prediction is reported.
//!
//! Without a spectrum (free or mixed boundaries), `search_adaptive` climbs the strip with
//! radius-mode disks of about [`ADAPTIVE_NEV`] roots each, sized by the density the last one
//! met, until their union ([`Cover`]) spans it up to the highest Im w a root in the window
//! can have (`height_bound`).

use super::eigs::{
    in_window, largest_cluster, solve_qep, window_half_width, window_reach, FiniteMode,
    ModeOptions, ModeSolution, ZERO_ROOT_TOL,
};
use super::Matrices;
use crate::error::{Error, Result};
use num_complex::Complex64 as C64;

/// The most roots a window's own disk may hold before its height is capped: the usual
/// windows near the real axis hold far fewer (FCC 8^3 at zeta 0.05, window 0.95:1.0: 17).
/// At 400, FCC 4x5x4 at zeta 1, rK 2.53, rD 0.5, Q 0.449, window 1.055:1.296 (`--general`)
/// left its disk of 175 wanted roots unconverged after 300 restarts (82 s, an error); at 100
/// the disk and three shifts up the strip return all 46 roots in 2.7 s.
pub const MAIN_CAP: usize = 100;

/// The most roots a disk of the strip search takes to reach several of the window's roots
/// with one factorisation. More cost more than the factorisations they save: FCC 6x6x5 at
/// zeta 0.719 (the example above) took 63 s for one disk of 90 roots, whose packs of close
/// clusters stalled the iteration, against 0.x s for the 8-fold cluster alone.
pub const DISK_CAP: usize = 24;

/// Relative gap between consecutive distances at which a disk's rim may lie: far above the
/// spread of a computed cluster, so the rim cuts none.
const RIM_GAP: f64 = 1e-6;

/// Relative band about a region's rim inside which a root counts as that region's only if
/// the region returned it (see [`Region::holds`]).
const RIM_BAND: f64 = 1e-7;

/// Roots each disk of the strip search takes where no spectrum is known.
pub const ADAPTIVE_NEV: usize = 24;

/// The most disks a strip search without a spectrum tries before it says where it stopped.
pub const MAX_DISKS: usize = 64;

/// The heights of the strip covered so far: a disk of radius r about the window's centre
/// line at height y, holding every root within r, covers the strip's full width over
/// [y - h, y + h] with h^2 = r^2 - half^2.
#[derive(Debug, Clone)]
pub struct Cover {
    spans: Vec<(f64, f64)>,
    half: f64,
}

impl Cover {
    /// The window's own disk (radius `covered` about its centre on the real axis), for a
    /// strip of half-width `half`.
    pub fn new(covered: f64, half: f64) -> Self {
        let mut c = Self {
            spans: Vec::new(),
            half,
        };
        c.add(0.0, covered);
        c
    }

    pub fn add(&mut self, y: f64, r: f64) {
        if r > self.half {
            let h = ((r - self.half) * (r + self.half)).sqrt();
            self.spans.push((y - h, y + h));
        }
    }

    /// The height up to which the strip is covered without a gap from the real axis.
    pub fn top(&self) -> f64 {
        let mut spans = self.spans.clone();
        spans.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut top = 0.0f64;
        for (lo, hi) in spans {
            if lo > top {
                break;
            }
            top = top.max(hi);
        }
        top
    }
}

/// One shift of the strip search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disk {
    /// Complex target what (just below its lowest predicted root).
    pub target: C64,
    /// Roots the spectrum puts within the disk: the nev of its solve.
    pub nev: usize,
    /// Of them, those with Re w in the window.
    pub in_window: usize,
    /// The largest cluster among them (zeros left out): sizes the solve's block.
    pub cluster: usize,
}

/// Where the window's own search should stop climbing (`ModeOptions::window_height`), from
/// the block's spectrum: None if its disk holds at most [`MAIN_CAP`] roots when it reaches
/// every in-window root, else the highest in-window Im w at which it still holds that few
/// (0 where none does: the disk then only spans the window's width).
pub fn main_height(spec: &[C64], a: f64, b: f64, rel: f64) -> Option<f64> {
    let c = C64::new(0.5 * (a + b), 0.0);
    let mut heights: Vec<f64> = spec
        .iter()
        .filter(|w| in_window(**w, a, b, rel))
        .map(|w| w.im.abs())
        .collect();
    heights.sort_by(f64::total_cmp);
    let holds = |h: f64| {
        let r = window_reach(a, b, rel, h) * (1.0 + 1e-9);
        spec.iter().filter(|w| (**w - c).norm() <= r).count()
    };
    let top = *heights.last()?;
    if holds(top) <= MAIN_CAP {
        return None;
    }
    let mut h = 0.0;
    for &y in &heights {
        if holds(y) > MAIN_CAP {
            break;
        }
        h = y;
    }
    Some(h)
}

/// Disks that reach every in-window root of `spec` outside the radius `covered` about the
/// window's centre, lowest first. Each is centred just below its lowest root and takes as
/// many of the nearest roots as [`DISK_CAP`] allows with its rim in a gap of the spectrum.
pub fn plan(spec: &[C64], a: f64, b: f64, o: &ModeOptions, covered: f64) -> Vec<Disk> {
    let rel = o.cluster_tol;
    let c = C64::new(0.5 * (a + b), 0.0);
    let mut todo: Vec<C64> = spec
        .iter()
        .copied()
        .filter(|w| in_window(*w, a, b, rel) && (*w - c).norm() > covered * (1.0 + RIM_BAND))
        .collect();
    todo.sort_by(|x, y| x.im.total_cmp(&y.im).then(x.re.total_cmp(&y.re)));
    let mut disks = Vec::new();
    while let Some(&p) = todo.first() {
        // below the root by a little: near enough that its cluster converges first, far
        // enough that Q(s) is not singular
        let delta = 1e-4 * p.norm().max(1e-3);
        let target = p - C64::new(0.0, delta);
        // distances from the target, each marked if it is a root still to be reached
        let mut d: Vec<(f64, bool)> = spec
            .iter()
            .map(|w| {
                let todo_root = in_window(*w, a, b, rel) && (*w - c).norm() > covered;
                ((*w - target).norm(), todo_root)
            })
            .collect();
        d.sort_by(|x, y| x.0.total_cmp(&y.0));
        // p's own cluster lies within about delta
        let own = d.iter().take_while(|x| x.0 <= 2.0 * delta).count().max(1);
        let gap = |k: usize| k + 1 >= d.len() || d[k + 1].0 > d[k].0 * (1.0 + RIM_GAP) + 1e-300;
        // the rim in a gap after p's cluster; widened to take more roots still to be reached
        // (one factorisation for several of them) as long as the disk holds at most
        // DISK_CAP roots and ends on one of them (roots beyond those are of no use to it)
        let first = (own - 1..d.len()).find(|&k| gap(k)).unwrap_or(d.len() - 1);
        let k = (first..DISK_CAP.min(d.len()))
            .rev()
            .find(|&k| gap(k) && d[k].1)
            .unwrap_or(first);
        let d: Vec<f64> = d.into_iter().map(|x| x.0).collect();
        let radius = if k + 1 < d.len() {
            0.5 * (d[k] + d[k + 1])
        } else {
            d[k] * (1.0 + RIM_GAP)
        };
        let inside: Vec<C64> = spec
            .iter()
            .copied()
            .filter(|w| (*w - target).norm() <= radius)
            .collect();
        let nonzero: Vec<C64> = inside
            .iter()
            .copied()
            .filter(|w| w.norm() > ZERO_ROOT_TOL)
            .collect();
        disks.push(Disk {
            target,
            nev: k + 1,
            in_window: inside.iter().filter(|w| in_window(**w, a, b, rel)).count(),
            cluster: largest_cluster(&nonzero, o),
        });
        todo.retain(|w| (*w - target).norm() > radius);
    }
    disks
}

/// A part of the strip already searched: every root within `radius` of `centre` was
/// found, and `found` are the in-window roots it returned.
#[derive(Debug, Clone)]
pub struct Region {
    pub centre: C64,
    pub radius: f64,
    pub found: Vec<C64>,
}

impl Region {
    /// Whether root w was already returned by this region: well inside it, or on its rim
    /// and matched by a returned root (a root on the rim may have been found by either
    /// search, never by both).
    pub fn holds(&self, w: C64, cluster_tol: f64) -> bool {
        let d = (w - self.centre).norm();
        d < self.radius * (1.0 - RIM_BAND)
            || (d <= self.radius * (1.0 + RIM_BAND)
                && self
                    .found
                    .iter()
                    .any(|y| (w - y).norm() <= 10.0 * cluster_tol * w.norm().max(y.norm())))
    }
}

/// The highest Im w a root with Re w in [a, b] can have, at most `gershgorin` (see
/// `solve_modes`), tightened where possible:
/// * an underdamped root's vector has Rayleigh quotients m, d, k with Im w = d / 2m and
///   (Re w)^2 + (Im w)^2 = k / m;
/// * D <= c K ([`Matrices::damping_over_stiffness`]) then gives 2 Im w <= c |w|^2, which no
///   Im w between (1 -+ sqrt(1 - c^2 alpha^2)) / c satisfies for |Re w| <= alpha (the
///   window's largest |Re w|): light damping keeps every root in the window near the axis
///   (FCC at zeta 0.05, rD 0.5, c = 0.1, window 0.95:1.0: Im w <= 0.0501);
/// * Lanczos bounds d / m by the top of M^-1/2 D M^-1/2, and k / m by that of K.
///
/// A window that holds Re w = 0 also holds overdamped roots, Im w <= d_max.
pub(crate) fn height_bound(mat: &Matrices, a: f64, b: f64, gershgorin: f64) -> f64 {
    let hi = a.abs().max(b.abs());
    let alpha_min = if a <= 0.0 && b >= 0.0 {
        0.0
    } else {
        a.abs().min(b.abs())
    };
    let c = mat.damping_over_stiffness();
    if c == Some(0.0) {
        // no damping: every root is real
        return 0.0;
    }
    if alpha_min == 0.0 {
        return gershgorin.min(mat.top_eigenvalue(&mat.d));
    }
    let d_top = mat.top_eigenvalue(&mat.d);
    let k_top = mat.top_eigenvalue(&mat.k);
    let mut bound = gershgorin
        .min(0.5 * d_top)
        .min(((k_top - alpha_min * alpha_min).max(0.0)).sqrt());
    if let Some(c) = c.filter(|&c| c * hi < 1.0) {
        let s = ((1.0 - c * hi) * (1.0 + c * hi)).sqrt();
        // (1 - s) / c without cancellation
        let (low, high) = (c * hi * hi / (1.0 + s), (1.0 + s) / c);
        if high > bound {
            bound = bound.min(low);
        }
    }
    bound
}

/// Restarts a disk of the adaptive strip search may take before the search stops there.
const STRIP_RESTARTS: usize = 60;

/// What a disk of the strip search asks for.
#[derive(Debug, Clone, Copy)]
enum DiskWant {
    /// The n nearest roots (a spectrum says how many the disk holds).
    Nearest(usize),
    /// Every root within the radius.
    Within(f64),
}

/// A strip search's merged answer (see the module notes): the window's own solution, then each
/// disk's in-window roots that no earlier region returned.
struct StripMerge {
    sol: ModeSolution,
    regions: Vec<Region>,
    next_cluster: usize,
    start: usize,
    window: (f64, f64),
}

impl StripMerge {
    /// `main` found every root within `covered` of the window's centre.
    fn new(main: ModeSolution, covered: f64, window: (f64, f64)) -> Self {
        let c = C64::new(0.5 * (window.0 + window.1), 0.0);
        Self {
            regions: vec![Region {
                centre: c,
                radius: covered,
                found: main.modes.iter().map(|m| m.omega).collect(),
            }],
            next_cluster: main.modes.iter().map(|m| m.cluster + 1).max().unwrap_or(0),
            start: main.modes.len(),
            sol: main,
            window,
        }
    }

    fn note(&mut self, m: String, log: &mut dyn FnMut(&str)) {
        log(&m);
        self.sol.messages.push(m);
    }

    /// The roots nearest `target` (whole clusters, the guard proving the disk), by the QEP
    /// path; merges their in-window ones. Returns the disk's radius (every root within it was
    /// found), how many in-window roots it returned, and how many roots in all.
    fn disk(
        &mut self,
        mat: &Matrices,
        o: &ModeOptions,
        target: C64,
        want: DiskWant,
        cluster: Option<usize>,
        log: &mut dyn FnMut(&str),
    ) -> Result<(f64, usize, usize)> {
        let (a, b) = self.window;
        let (nev, disk_radius) = match want {
            DiskWant::Nearest(n) => (n.min(2 * mat.n), None),
            DiskWant::Within(r) => (1, Some(r)),
        };
        let dopts = ModeOptions {
            target: target.re,
            target_im: target.im,
            nev,
            disk_radius,
            window: None,
            window_height: None,
            general: true,
            spectrum: None,
            expected_cluster: cluster.filter(|_| o.block.is_none()),
            ..o.clone()
        };
        let s = solve_qep(mat, &dopts, log).map_err(|e| match e {
            Error::Numerical(m) => Error::Numerical(format!(
                "strip search at what = {:.6}{:+.6}j: {m}",
                target.re, target.im
            )),
            e => e,
        })?;
        let all = s.modes.len();
        let radius = s
            .modes
            .iter()
            .map(|m| (m.omega - target).norm())
            .fold(0.0, f64::max)
            .max(disk_radius.unwrap_or(0.0));
        let found: Vec<FiniteMode> = s
            .modes
            .into_iter()
            .filter(|m| in_window(m.omega, a, b, o.cluster_tol))
            .collect();
        let count = found.len();
        let region = Region {
            centre: target,
            radius,
            found: found.iter().map(|m| m.omega).collect(),
        };
        let mut ids: Vec<(usize, usize)> = Vec::new();
        for mut m in found {
            if self.regions.iter().any(|r| r.holds(m.omega, o.cluster_tol)) {
                continue;
            }
            let id = match ids.iter().find(|e| e.0 == m.cluster) {
                Some(e) => e.1,
                None => {
                    ids.push((m.cluster, self.next_cluster));
                    self.next_cluster += 1;
                    self.next_cluster - 1
                }
            };
            m.cluster = id;
            self.sol.modes.push(m);
        }
        self.regions.push(region);
        let sol = &mut self.sol;
        let t = &mut sol.timings;
        t.factorization += s.timings.factorization;
        t.iteration += s.timings.iteration;
        t.operator += s.timings.operator;
        t.orthogonalization += s.timings.orthogonalization;
        t.postprocess += s.timings.postprocess;
        sol.applications += s.applications;
        sol.block_applications += s.block_applications;
        sol.restarts += s.restarts;
        sol.block = sol.block.max(s.block);
        sol.max_dim = sol.max_dim.max(s.max_dim);
        sol.messages.extend(s.messages);
        Ok((radius, count, all))
    }

    /// The merged modes, sorted by distance from the window's centre.
    fn finish(mut self, log: &mut dyn FnMut(&str)) -> ModeSolution {
        let m = format!(
            "strip search: {} more roots in the window",
            self.sol.modes.len() - self.start
        );
        self.note(m, log);
        let c = C64::new(0.5 * (self.window.0 + self.window.1), 0.0);
        self.sol
            .modes
            .sort_by(|x, y| (x.omega - c).norm().total_cmp(&(y.omega - c).norm()));
        self.sol
    }
}

/// The strip search where the block's spectrum is known: one disk per group of predicted
/// in-window roots beyond the window's own disk (radius `covered`).
pub(crate) fn search_planned(
    mat: &Matrices,
    o: &ModeOptions,
    main: ModeSolution,
    covered: f64,
    disks: &[Disk],
    log: &mut dyn FnMut(&str),
) -> Result<ModeSolution> {
    let (a, b) = o.window.expect("a window");
    let mut merge = StripMerge::new(main, covered, (a, b));
    merge.note(
        format!(
            "strip search: {} roots of the window lie beyond its searched disk (radius \
             {covered:.4e} about what = {}), up to Im w = {:.4e}; {} more shifts up the strip \
             reach them",
            disks.iter().map(|d| d.in_window).sum::<usize>(),
            0.5 * (a + b),
            disks.iter().map(|d| d.target.im).fold(0.0, f64::max),
            disks.len()
        ),
        log,
    );
    for (i, d) in disks.iter().enumerate() {
        log(&format!(
            "strip search {}/{}: the {} roots nearest what = {:.6}{:+.6}j",
            i + 1,
            disks.len(),
            d.nev,
            d.target.re,
            d.target.im
        ));
        let (_, found, _) = merge.disk(
            mat,
            o,
            d.target,
            DiskWant::Nearest(d.nev),
            Some(d.cluster),
            log,
        )?;
        if found != d.in_window {
            merge.note(
                format!(
                    "strip search at what = {:.6}{:+.6}j: {found} roots in the window, where the \
                     unit cell predicts {}",
                    d.target.re, d.target.im, d.in_window
                ),
                log,
            );
        }
    }
    Ok(merge.finish(log))
}

/// The strip search without a known spectrum: disks of about [`ADAPTIVE_NEV`] roots
/// each up the strip from the window's own disk (radius `covered`) until their union spans the strip
/// up to `bound`, the highest Im w the damping allows a root in the window.
pub(crate) fn search_adaptive(
    mat: &Matrices,
    o: &ModeOptions,
    main: ModeSolution,
    covered: f64,
    bound: f64,
    log: &mut dyn FnMut(&str),
) -> Result<ModeSolution> {
    let (a, b) = o.window.expect("a window");
    let c = 0.5 * (a + b);
    // the half-width a disk must exceed to span the window (its edges' slack included)
    let half = window_half_width(a, b, o.cluster_tol, bound);
    let mut cover = Cover::new(covered, half);
    let mut merge = StripMerge::new(main, covered, (a, b));
    merge.note(
        format!(
            "strip search: the window's search reached Im w = {:.4e}, and the damping allows \
             roots in it up to Im w = {bound:.4e} (from D <= c K and Lanczos on \
             M^-1/2 D M^-1/2, M^-1/2 K M^-1/2): shifts up the strip cover the rest",
            cover.top()
        ),
        log,
    );
    // each disk holds about ADAPTIVE_NEV roots by the density the last one met (an empty
    // one doubles the next: fourfold, FCC 6x6x5 free at zeta 0.719 went from 0 roots in a
    // disk to 194 in the next, which did not converge), and spans at most what is left
    let mut radius = covered.max(2.0 * half);
    let mut density: Option<f64> = None;
    // a disk that does not converge ends the search (with a note) rather than the solve
    let dopts = ModeOptions {
        max_restarts: o.max_restarts.min(STRIP_RESTARTS),
        stall_fallback: false,
        ..o.clone()
    };
    let mut disks = 0;
    while cover.top() < bound {
        if disks == MAX_DISKS {
            merge.note(
                format!(
                    "strip search: stopped after {disks} shifts at Im w = {:.4e} (of {bound:.4e}); \
                     roots in the window above it may be missing",
                    cover.top()
                ),
                log,
            );
            break;
        }
        let top = cover.top();
        let r_density = match density {
            Some(rho) if rho > 0.0 => (ADAPTIVE_NEV as f64 / (std::f64::consts::PI * rho))
                .sqrt()
                .min(2.0 * radius),
            Some(_) => 2.0 * radius,
            None => radius,
        };
        // a disk at top + 0.95 h covers up to top + 1.95 h
        let h_left = (bound - top) / 1.9 + 1e-12 * bound;
        let h = ((r_density - half) * (r_density + half))
            .max(0.0)
            .sqrt()
            .max(half)
            .min(h_left);
        let r = half.hypot(h);
        let y = top + 0.95 * h;
        log(&format!(
            "strip search {}: the roots within {r:.4e} of what = {c:.6}{y:+.6}j (covered up to \
             Im w = {top:.4e} of {bound:.4e})",
            disks + 1
        ));
        let all = match merge.disk(mat, &dopts, C64::new(c, y), DiskWant::Within(r), None, log) {
            Ok((_, _, all)) => all,
            Err(Error::Numerical(e)) => {
                merge.note(
                    format!(
                        "strip search: stopped at Im w = {top:.4e} (of {bound:.4e}): {e}; roots \
                         in the window above it may be missing"
                    ),
                    log,
                );
                break;
            }
            Err(e) => return Err(e),
        };
        disks += 1;
        cover.add(y, r);
        density = Some(all as f64 / (std::f64::consts::PI * r * r));
        radius = r;
    }
    merge.note(format!("strip search: {disks} shifts"), log);
    Ok(merge.finish(log))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::finite::{solve_modes, Matrices};

    /// A periodic FCC block's matrices and its spectrum from the unit cell, for the law
    /// (zeta, rK, rD) and Q.
    fn periodic_fcc(cells: [usize; 3], law: (f64, f64, f64), q: f64) -> (Matrices, Vec<C64>) {
        use crate::finite::{cluster_hint::block_spectrum, Block, Boundary};
        use crate::model::{ContactLaw, Lattice, Model};
        let l = Lattice::fcc();
        let law = ContactLaw::nondimensional(law.0, law.1, law.2).unwrap();
        let m = Model::new(l.clone(), law, q).unwrap();
        let block = Block::uniform(&l, cells, Boundary::Periodic).unwrap();
        (
            Matrices::assemble(&block, &m),
            block_spectrum(&m, &block).unwrap(),
        )
    }

    fn opts() -> ModeOptions {
        ModeOptions::default()
    }

    #[test]
    fn a_window_root_high_up_the_strip_gets_a_disk_of_its_own() {
        // a window 0.9:1.1 with a triple at 1.0 + 0.01j (near the axis), a pair at
        // 1.05 + 2j (high up), and a ring of roots about (1, 1) in between
        let ring = |spec: &mut Vec<C64>, count: usize, r0: f64| {
            for i in 0..count {
                let t = i as f64 / count as f64 * std::f64::consts::TAU;
                spec.push(C64::new(1.0, 1.0) + C64::from_polar(r0 + 1e-4 * i as f64, t));
            }
        };
        let mut spec = vec![C64::new(1.0, 0.01); 3];
        spec.extend([C64::new(1.05, 2.0); 2]);
        ring(&mut spec, MAIN_CAP / 2, 0.5);
        // the main disk needs them all to reach the pair: within the cap, so no cap
        assert_eq!(main_height(&spec, 0.9, 1.1, 1e-8), None);
        // with as many again about (1, 1) it is capped below the pair, where it holds at
        // most the cap
        ring(&mut spec, MAIN_CAP, 0.3);
        let c = C64::new(1.0, 0.0);
        let h = main_height(&spec, 0.9, 1.1, 1e-8).expect("capped");
        let covered = window_reach(0.9, 1.1, 1e-8, h);
        assert!((0.01..2.0).contains(&h), "{h}");
        assert!(spec.iter().filter(|w| (**w - c).norm() <= covered).count() <= MAIN_CAP);
        // the in-window roots beyond the capped disk get disks
        let disks = plan(&spec, 0.9, 1.1, &opts(), covered);
        assert!(!disks.is_empty());
        let inside = |w: C64| {
            disks.iter().any(|d| {
                // a disk's nev nearest roots of spec
                let mut ds: Vec<f64> = spec.iter().map(|x| (*x - d.target).norm()).collect();
                ds.sort_by(f64::total_cmp);
                (w - d.target).norm() <= ds[d.nev - 1]
            })
        };
        for w in spec.iter().filter(|w| in_window(**w, 0.9, 1.1, 1e-8)) {
            if (*w - c).norm() > covered {
                assert!(inside(*w), "{w} is in no disk");
            }
        }
        // the pair's disk holds both members: its rim cuts no cluster
        let pair = disks
            .iter()
            .find(|d| (d.target - C64::new(1.05, 2.0)).norm() < 1e-3)
            .expect("a disk at the pair");
        assert!(pair.nev >= 2 && pair.cluster >= 2);
        assert!(disks.iter().all(|d| d.nev <= DISK_CAP));
    }

    /// FCC 3^3 periodic (1,296 roots, above the whole-space limit for windows) at zeta
    /// 0.719, rK 1, rD 0, Q 0.298: the window 1.74:1.77 holds a 12-fold cluster at
    /// w = 1.7538 + 3.5950j behind 534 nearer roots, which the window's own search never
    /// reaches (it used to return none of them). Both strip searches return all 12, matching
    /// the unit cell: the one placed by the spectrum, and the adaptive one without it.
    #[test]
    fn a_window_high_up_the_strip_is_complete_on_a_periodic_block() {
        let (mat, spec) = periodic_fcc([3, 3, 3], (0.719, 1.0, 0.0), 0.298);
        let (a, b) = (1.74, 1.77);
        let want: Vec<C64> = spec
            .iter()
            .copied()
            .filter(|w| in_window(*w, a, b, 1e-8))
            .collect();
        assert_eq!(want.len(), 12);
        assert!(want.iter().all(|w| w.im > 3.5));
        let o = ModeOptions {
            target: 0.5 * (a + b),
            window: Some((a, b)),
            max_cluster: 48,
            ..Default::default()
        };
        let planned = ModeOptions {
            spectrum: Some(crate::finite::eigs::Spectrum(std::sync::Arc::new(spec))),
            ..o.clone()
        };
        for (how, opts) in [("adaptive", &o), ("planned", &planned)] {
            let sol = solve_modes(&mat, opts, |_| {}).unwrap();
            assert_eq!(sol.modes.len(), 12, "{how}");
            for md in &sol.modes {
                let near = want
                    .iter()
                    .map(|w| (md.omega - w).norm() / w.norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(near <= 1e-12, "{how}: {} is {near:.1e} off", md.omega);
                assert!(md.backward_error <= 1e-13, "{how}: {}", md.backward_error);
                assert_eq!(md.cluster, sol.modes[0].cluster, "{how}");
            }
            assert!(
                sol.messages.iter().any(|m| m.contains("strip search")),
                "{how}"
            );
            assert!(
                !sol.messages.iter().any(|m| m.contains("may be missing")),
                "{how}"
            );
        }
    }

    /// An empty window's search needs only its guard to prove the empty disk: FCC 4x4x5
    /// periodic at zeta 1, rK 1, rD 2.704, Q 1.858, window 1.013:1.178 holds no root (the
    /// unit cell says so), and the nearest root sits in a pack of near-ties that a strict
    /// convergence never got through (an error after 300 restarts, 80 s).
    #[test]
    fn an_empty_window_is_proved_empty_by_its_guard() {
        let (mat, spec) = periodic_fcc([4, 4, 5], (1.0, 1.0, 2.704), 1.858);
        let (a, b) = (1.013, 1.178);
        assert_eq!(
            spec.iter().filter(|w| in_window(**w, a, b, 1e-8)).count(),
            0
        );
        let o = ModeOptions {
            target: 0.5 * (a + b),
            window: Some((a, b)),
            max_cluster: 48,
            spectrum: Some(crate::finite::eigs::Spectrum(std::sync::Arc::new(spec))),
            ..Default::default()
        };
        let sol = solve_modes(&mat, &o, |_| {}).unwrap();
        assert!(sol.modes.is_empty());
        assert!(sol.restarts <= 30, "{} restarts", sol.restarts);
    }

    #[test]
    fn the_cover_is_the_gapless_union_from_the_axis() {
        let mut c = Cover::new(0.5, 0.3);
        assert!((c.top() - 0.4).abs() < 1e-15);
        // a disk above a gap adds nothing yet; the one that closes the gap adds both
        c.add(2.0, 0.5);
        assert!((c.top() - 0.4).abs() < 1e-15);
        c.add(1.0, 0.8);
        assert!((c.top() - 2.4).abs() < 1e-12);
        // a disk narrower than the strip covers nothing
        c.add(2.4, 0.29);
        assert!((c.top() - 2.4).abs() < 1e-12);
    }

    #[test]
    fn a_root_on_a_regions_rim_is_held_only_if_the_region_found_it() {
        let r = Region {
            centre: C64::new(0.0, 0.0),
            radius: 1.0,
            found: vec![C64::new(1.0, 0.0)],
        };
        assert!(r.holds(C64::new(0.5, 0.0), 1e-8));
        assert!(r.holds(C64::new(1.0 + 1e-9, 0.0), 1e-8));
        assert!(!r.holds(C64::new(0.0, 1.0 + 1e-9), 1e-8));
        assert!(!r.holds(C64::new(1.1, 0.0), 1e-8));
    }
}
