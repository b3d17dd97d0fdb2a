"""Load grist's VTK output in ParaView (pvpython) and print what ParaView sees.

Usage: pvpython tests/reference/paraview/check_vtk.py VTK_DIR/mix_<speed>.pvd [screenshot.png]
Not part of CI (needs Debian's `paraview`). Prints, per time step: the time, the particle count, the
point-data arrays with their components and ranges, and the surface cell count and bounds; with a second
argument it also renders the last frame (spheres glyphed by radius, surfaces) to a PNG.
"""
import sys

import glob

from paraview.simple import (PVDReader, UpdatePipeline, servermanager, Glyph, Show, GetActiveViewOrCreate,
                             ResetCamera, SaveScreenshot, ColorBy, XMLUnstructuredGridReader, XMLPolyDataReader)

def leaves(d):
    """The data sets inside a (nested) multiblock."""
    if hasattr(d, "GetNumberOfBlocks"):
        for b in range(d.GetNumberOfBlocks()):
            child = d.GetBlock(b)
            if child is not None:
                yield from leaves(child)
    else:
        yield d


pvd = sys.argv[1]
reader = PVDReader(FileName=pvd)
times = list(reader.TimestepValues) if reader.TimestepValues else [0.0]
print(f"{pvd}: {len(times)} time steps, t = {times[0]:.4f} … {times[-1]:.4f} s")
for t in times:
    UpdatePipeline(time=t, proxy=reader)
    data = servermanager.Fetch(reader)
    # The collection holds two data sets per step, particles (.vtu) and surfaces (.vtp), as (nested) blocks.
    for block in leaves(data):
        kind = block.GetClassName()
        pd = block.GetPointData()
        arrays = []
        for a in range(pd.GetNumberOfArrays()):
            arr = pd.GetArray(a)
            lo, hi = arr.GetRange(-1)
            arrays.append(f"{arr.GetName()}[{arr.GetNumberOfComponents()}] {lo:.4g}…{hi:.4g}")
        cd = block.GetCellData()
        cell_arrays = [cd.GetArray(a).GetName() for a in range(cd.GetNumberOfArrays())]
        bounds = ", ".join(f"{x:.4f}" for x in block.GetBounds())
        print(f"  t={t:.4f} {kind}: {block.GetNumberOfPoints()} points, {block.GetNumberOfCells()} cells, "
              f"bounds ({bounds}); point arrays: {'; '.join(arrays) or '-'}; cell arrays: {', '.join(cell_arrays) or '-'}")

if len(sys.argv) > 2:
    # The last frame's two files, read directly (glyphing the whole collection would glyph surface vertices too).
    stem = pvd[:-len(".pvd")]
    particles = XMLUnstructuredGridReader(FileName=sorted(glob.glob(stem + "_particles_*.vtu"))[-1])
    surfaces = XMLPolyDataReader(FileName=sorted(glob.glob(stem + "_surfaces_*.vtp"))[-1])
    view = GetActiveViewOrCreate('RenderView')
    view.ViewSize = [1000, 700]
    shown = Show(surfaces, view)
    ColorBy(shown, ('CELLS', 'part'))
    glyph = Glyph(Input=particles, GlyphType='Sphere')
    glyph.ScaleArray = ['POINTS', 'radius']
    glyph.ScaleFactor = 2.0
    glyph.GlyphMode = 'All Points'
    g = Show(glyph, view)
    ColorBy(g, ('POINTS', 'velocity', 'Magnitude'))
    shown.Opacity = 0.3
    view.CameraPosition = [0.5, -0.45, 0.25]
    view.CameraFocalPoint = [0.07, 0.0, -0.03]
    view.CameraViewUp = [0, 0, 1]
    ResetCamera(view)
    SaveScreenshot(sys.argv[2], view, ImageResolution=[1000, 700])
    print(f"rendered {sys.argv[2]}")
