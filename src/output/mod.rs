//! Files around a run: VTK for ParaView.

pub mod vtk;
