//! VTK output of mode shapes for ParaView (PolyData .vtp, .pvd collections).
