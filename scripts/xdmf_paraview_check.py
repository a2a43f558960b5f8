"""Opens a run's snapshots.xmf in ParaView and renders every time step (not run by CI).

usage: xvfb-run -a pvbatch scripts/xdmf_paraview_check.py out/<case>/snapshots.xmf [shot.png]
(Debian: apt-get install paraview xvfb). Prints points, cells and the id range of each step;
ParaView aborts on an index whose connectivity points past the points.
"""
import sys
from paraview.simple import GetActiveViewOrCreate, Show, ColorBy, Render, SaveScreenshot, XDMFReader, servermanager

reader = XDMFReader(FileNames=[sys.argv[1]])
reader.UpdatePipelineInformation()
times = reader.TimestepValues
times = list(times) if hasattr(times, "__len__") else [times]
view = GetActiveViewOrCreate("RenderView")
ColorBy(Show(reader, view), ("POINTS", "pressure"))
for t in times:
    view.ViewTime = t
    reader.UpdatePipeline(t)
    data = servermanager.Fetch(reader)
    block = data.GetBlock(0) if data.IsA("vtkMultiBlockDataSet") else data
    Render(view)
    ids = block.GetPointData().GetArray("id").GetRange()
    print(f"t={t:.6g} points={block.GetNumberOfPoints()} cells={block.GetNumberOfCells()} id range={ids}")
    assert block.GetNumberOfCells() == block.GetNumberOfPoints()
if len(sys.argv) > 2:
    SaveScreenshot(sys.argv[2], view)
print("rendered", len(times), "time steps")
