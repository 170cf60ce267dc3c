"""Checks grainwave's VTK mode files with VTK's own reader and in real ParaView.

Make the demo files, then run either
    python3 tests/paraview_check.py DIR            # VTK reader checks only (pip install vtk)
    xvfb-run -a pvbatch tests/paraview_check.py DIR [OUT]   # and the ParaView pipeline
where DIR comes from
    cargo run --release --example bench_vtk -- --demo DIR
and OUT (default DIR) receives the screenshots animate_modes.png and phase_series.png.

VTK reader checks (vtkXMLPolyDataReader, raw and base64 files): every array is present with
its number of components, raw and base64 files agree exactly, `displacement` equals
`displacement_re`, the Bloch field satisfies U(X) = U(X0) exp(-j k.(X - X0)) with k from the
field data, the contact cell data equals |Delta| of eq. 3-4 recomputed from the point arrays,
and the field data (omega, branch string) reads back.

ParaView checks: the PVD reader lists the modes at time Re(omega) in ascending order; Animate
Modes (DisplacementPreapplied = 0) moves the points by Re(U) cos(2 pi t) * magnitude, i.e. by
Re(U) at t = 0, by 0 at a quarter period, by -Re(U) at half a period; Glyph draws spheres scaled
by `radius`; Warp By Vector on a phase series moves the points by Re[U exp(j 2 pi t)] times
the decay exp(-2 pi t Im w / Re w).
"""

import glob
import math
import os
import sys

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

failures = []
checked = []


def check(cond, what):
    checked.append(what)
    print(("ok    " if cond else "FAIL  ") + what)
    if not cond:
        failures.append(what)


def read(path):
    r = vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    out = r.GetOutput()
    if r.GetErrorCode() != 0 or out.GetNumberOfPoints() == 0:
        raise RuntimeError(f"VTK cannot read {path}")
    return out


def point_array(pd, name):
    a = pd.GetPointData().GetArray(name)
    if a is None:
        raise KeyError(name)
    return vtk_to_numpy(a).astype(float)


def field(pd, name):
    a = pd.GetFieldData().GetAbstractArray(name)
    if a is None:
        raise KeyError(name)
    if a.IsA("vtkStringArray"):
        return [a.GetValue(i) for i in range(a.GetNumberOfValues())]
    return vtk_to_numpy(a).astype(float).ravel()


def complex_disp(pd):
    return point_array(pd, "displacement_re") + 1j * point_array(pd, "displacement_im")


def complex_rot(pd):
    return point_array(pd, "rotation_re") + 1j * point_array(pd, "rotation_im")


def check_mode_file(path):
    name = os.path.relpath(path)
    pd = read(path)
    n = pd.GetNumberOfPoints()
    x = vtk_to_numpy(pd.GetPoints().GetData()).astype(float)
    for arr, ncomp in [("radius", 1), ("displacement", 3), ("displacement_re", 3),
                       ("displacement_im", 3), ("rotation_re", 3), ("rotation_im", 3),
                       ("amplitude", 1), ("bloch_phase", 1)]:
        a = pd.GetPointData().GetArray(arr)
        check(a is not None and a.GetNumberOfComponents() == ncomp
              and a.GetNumberOfTuples() == n, f"{name}: point array {arr} ({ncomp})")
    check(pd.GetPointData().GetVectors().GetName() == "displacement",
          f"{name}: displacement is the active Vectors")
    check(pd.GetNumberOfVerts() == n, f"{name}: one vertex per sphere")
    u = complex_disp(pd)
    th = complex_rot(pd)
    check(np.array_equal(point_array(pd, "displacement"), u.real),
          f"{name}: displacement = Re(u)")
    # Bloch field: U(X) = U(X0) exp(-j k.(X - X0)).
    k = field(pd, "k")
    ph = np.exp(-1j * (x - x[0]) @ k)
    check(np.allclose(u, u[0] * ph[:, None], atol=1e-12)
          and np.allclose(th, th[0] * ph[:, None], atol=1e-12),
          f"{name}: u, theta = U0 exp(-j k.X) with k = {k}")
    # Contacts: line cells after the vertices; |Delta| of eq. 3-4.
    lines = pd.GetLines()
    conn = vtk_to_numpy(lines.GetConnectivityArray()).astype(int).reshape(-1, 2)
    rel = vtk_to_numpy(pd.GetCellData().GetArray("relative_displacement")).astype(float)
    check(len(rel) == n + len(conn) and np.all(np.isnan(rel[:n])),
          f"{name}: relative_displacement covers {n} vertices (NaN) + {len(conn)} contacts")
    p, q = conn[:, 0], conn[:, 1]
    nrm = (x[q] - x[p]) / 2.0
    check(np.allclose(np.linalg.norm(x[q] - x[p], axis=1), 2.0), f"{name}: contacts at 2R")
    delta = u[p] - u[q] - np.cross(nrm, th[p] + th[q])
    want = np.sqrt(np.sum(np.abs(delta) ** 2, axis=1))
    check(np.allclose(rel[n:], want, rtol=1e-12, atol=1e-14),
          f"{name}: contact |Delta| = |u_p - u_q - n x (R th_p + R th_q)|")
    w = field(pd, "omega")
    check(len(w) == 2, f"{name}: omega = {w[0]} + {w[1]}j")
    br = field(pd, "branch")
    check(len(br) == 1 and br[0] in ("LA", "TA", "LO"), f"{name}: branch {br}")
    return pd


def vtk_reader_checks(d):
    raw = sorted(glob.glob(os.path.join(d, "raw", "mode_*.vtp")))
    b64 = sorted(glob.glob(os.path.join(d, "base64", "mode_*.vtp")))
    check(len(raw) == 3 and len(b64) == 3, "three demo modes in raw/ and base64/")
    for a, b in zip(raw, b64):
        pa, pb = check_mode_file(a), check_mode_file(b)
        same = all(np.array_equal(point_array(pa, s), point_array(pb, s))
                   for s in ("displacement", "displacement_im", "rotation_re", "rotation_im"))
        check(same, f"{os.path.basename(a)}: raw and base64 files hold the same values")
    frames = sorted(glob.glob(os.path.join(d, "phase", "mode_0002_phase_*.vtp")))
    check(len(frames) == 24, "24 phase frames")
    for f in frames:
        read(f)


# ------------------------------------------------------------------ ParaView


def output_at(proxy, t):
    """The data a proxy produces at time t (pvbatch runs in one process: the client-side
    object is the real filter)."""
    proxy.UpdatePipeline(time=t)
    got = proxy.GetClientSideObject().GetOutputDataObject(0)
    if got.IsA("vtkMultiBlockDataSet"):
        got = got.GetBlock(0)
    return got


def oblique_camera(view):
    """Looks at the block from a corner, z up, and fits it in the view."""
    view.ResetCamera()
    cam = view.GetActiveCamera()
    fx, fy, fz = cam.GetFocalPoint()
    cam.SetPosition(fx - 30, fy - 45, fz + 25)
    cam.SetViewUp(0, 0, 1)
    view.ResetCamera()
    cam.Zoom(1.15)


def paraview_checks(d, out):
    import paraview.simple as pv

    mode_files = sorted(glob.glob(os.path.join(d, "raw", "mode_*.vtp")))
    modes = [read(f) for f in mode_files]
    re_w = sorted(field(m, "omega")[0] for m in modes)

    reader = pv.PVDReader(FileName=os.path.join(d, "raw", "modes.pvd"))
    reader.UpdatePipelineInformation()
    ts = list(reader.TimestepValues)
    check(np.allclose(ts, re_w), f"modes.pvd timesteps {ts} = sorted Re w {re_w}")

    # As after Apply in the GUI: with the reader's arrays known, Animate Modes picks the
    # active Vectors (`displacement`) itself.
    reader.UpdatePipeline(ts[0])
    anim = pv.AnimateModes(Input=reader)
    check(list(anim.Vectors) == ["POINTS", "displacement"],
          f"Animate Modes picks the active vectors by default ({list(anim.Vectors)})")
    anim.DisplacementPreapplied = 0
    anim.DisplacementMagnitude = 1.0
    # Mode 3 in time order (largest Re w): the demo's damped mixed mode.
    anim.ModeShape = 3
    by_time = sorted(modes, key=lambda m: field(m, "omega")[0])
    m3 = by_time[2]
    x0 = vtk_to_numpy(m3.GetPoints().GetData()).astype(float)
    re_u = point_array(m3, "displacement")
    for t, factor in [(0.0, 1.0), (0.125, math.cos(math.pi / 4)), (0.25, 0.0), (0.5, -1.0)]:
        got = output_at(anim, t)
        pts = vtk_to_numpy(got.GetPoints().GetData()).astype(float)
        moved = pts - x0
        err = np.max(np.abs(moved - factor * re_u))
        check(err < 1e-6,
              f"Animate Modes t={t}: points moved by {factor:+.3f} Re(U) "
              f"(max |moved| {np.max(np.abs(moved)):.4f}, error {err:.1e})")

    # Repeated Re w (and w = 0): every mode keeps its own time step and Animate Modes shows
    # each one's own displacement.
    dreader = pv.PVDReader(FileName=os.path.join(d, "degenerate", "modes.pvd"))
    dreader.UpdatePipelineInformation()
    dts = list(dreader.TimestepValues)
    check(len(dts) == 3 and dts[0] == 0.0 and dts[1] == 0.5 and 0.5 < dts[2] < 0.5 + 1e-6,
          f"degenerate modes.pvd keeps three distinct time steps {dts}")
    dreader.UpdatePipeline(dts[0])
    danim = pv.AnimateModes(Input=dreader)
    danim.DisplacementPreapplied = 0
    for shape, f in [(1, "mode_0000.vtp"), (2, "mode_0001.vtp"), (3, "mode_0002.vtp")]:
        danim.ModeShape = shape
        m = read(os.path.join(d, "degenerate", f))
        got = output_at(danim, 0.0)
        moved = vtk_to_numpy(got.GetPoints().GetData()) - vtk_to_numpy(m.GetPoints().GetData())
        err = np.max(np.abs(moved - point_array(m, "displacement")))
        check(err < 1e-9, f"degenerate set: Mode Shape {shape} shows {f} (error {err:.1e})")

    glyph = pv.Glyph(Input=anim, GlyphType="Sphere")
    glyph.ScaleArray = ["POINTS", "radius"]
    # ParaView's sphere glyph has radius 0.5: a factor 2 draws the true radius; 1.8 leaves
    # small gaps so that the packing reads as spheres.
    glyph.ScaleFactor = 1.8
    glyph.GlyphMode = "All Points"
    glyph.OrientationArray = ["POINTS", "No orientation array"]
    glyph.GlyphType.ThetaResolution = 24
    glyph.GlyphType.PhiResolution = 16
    g = output_at(glyph, 0.0)
    npts_sphere = g.GetNumberOfPoints() / len(x0)
    check(g.GetNumberOfPoints() > 0 and abs(npts_sphere - round(npts_sphere)) < 1e-9,
          f"Glyph: one sphere per point ({g.GetNumberOfPoints()} points)")
    b = g.GetBounds()
    span_x = b[1] - b[0]
    want_span = (x0[:, 0].max() + re_u[:, 0].max()) - (x0[:, 0].min() + re_u[:, 0].min())
    check(span_x > want_span, f"Glyph spheres extend past the centres ({span_x:.2f} > {want_span:.2f})")

    view = pv.CreateView("RenderView")
    view.ViewSize = [1200, 800]
    view.OrientationAxesVisibility = 1
    disp = pv.Show(glyph, view)
    pv.ColorBy(disp, ("POINTS", "displacement", "Magnitude"))
    disp.RescaleTransferFunctionToDataRange(True, False)
    disp.SetScalarBarVisibility(view, True)
    view.ViewTime = 0.0
    oblique_camera(view)
    pv.Render(view)
    png = os.path.join(out, "animate_modes.png")
    pv.SaveScreenshot(png, view, ImageResolution=[1200, 800])
    check(os.path.getsize(png) > 10000, f"screenshot {png}")
    pv.Hide(glyph, view)

    # Phase series: Warp By Vector of the frames.
    ph = pv.PVDReader(FileName=os.path.join(d, "phase", "mode_0002_phase.pvd"))
    ph.UpdatePipelineInformation()
    pts_t = list(ph.TimestepValues)
    check(np.allclose(pts_t, np.arange(24) / 24.0), "phase series timesteps f/24")
    ph.UpdatePipeline(0.0)
    warp = pv.WarpByVector(Input=ph)
    warp.Vectors = ["POINTS", "displacement"]
    warp.ScaleFactor = 1.0
    m2 = read(os.path.join(d, "raw", "mode_0002.vtp"))
    u2 = complex_disp(m2)
    w2 = field(m2, "omega")
    x2 = vtk_to_numpy(m2.GetPoints().GetData()).astype(float)
    for t in (0.0, 0.25, 0.5):
        got = output_at(warp, t)
        pts = vtk_to_numpy(got.GetPoints().GetData()).astype(float)
        decay = math.exp(-2 * math.pi * t * w2[1] / w2[0])
        want = (u2 * np.exp(2j * math.pi * t)).real * decay
        err = np.max(np.abs(pts - x2 - want))
        check(err < 1e-6, f"Warp By Vector t={t}: Re[U exp(j 2 pi t)] * {decay:.4f} (error {err:.1e})")

    glyph2 = pv.Glyph(Input=warp, GlyphType="Sphere")
    glyph2.ScaleArray = ["POINTS", "radius"]
    # Smaller spheres here, so that the contact lines (coloured by their instantaneous
    # relative displacement) show between them.
    glyph2.ScaleFactor = 1.0
    glyph2.GlyphMode = "All Points"
    glyph2.OrientationArray = ["POINTS", "No orientation array"]
    glyph2.GlyphType.ThetaResolution = 24
    glyph2.GlyphType.PhiResolution = 16
    d2 = pv.Show(glyph2, view)
    pv.ColorBy(d2, ("POINTS", "displacement", "Magnitude"))
    lines = pv.Show(warp, view)
    pv.ColorBy(lines, ("CELLS", "relative_displacement"))
    lines.LineWidth = 2.0
    lines.SetScalarBarVisibility(view, True)
    view.ViewTime = 0.25
    pv.Render(view)
    d2.RescaleTransferFunctionToDataRange(True, False)
    lines.RescaleTransferFunctionToDataRange(True, False)
    pv.Render(view)
    png2 = os.path.join(out, "phase_series.png")
    pv.SaveScreenshot(png2, view, ImageResolution=[1200, 800])
    check(os.path.getsize(png2) > 10000, f"screenshot {png2}")


def main():
    if len(sys.argv) < 2:
        print(__doc__)
        sys.exit(2)
    d = sys.argv[1]
    out = sys.argv[2] if len(sys.argv) > 2 else d
    vtk_reader_checks(d)
    try:
        import paraview.simple  # noqa: F401
        have_paraview = True
    except ImportError:
        have_paraview = False
        print("(paraview not importable: VTK reader checks only; run under pvbatch for more)")
    if have_paraview:
        paraview_checks(d, out)
    print(f"{len(checked) - len(failures)} passed, {len(failures)} failed")
    sys.stdout.flush()
    sys.stderr.flush()
    # os._exit: under Xvfb, pvbatch's OpenGL teardown can raise an X error (GLXBadContext)
    # after every check has run, which would turn the exit status to 1.
    os._exit(1 if failures else 0)


if __name__ == "__main__":
    main()
