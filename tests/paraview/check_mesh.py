"""Open a mesh drum's ParaView series (drum.pvd of a run with drum.mesh) as a user does and
check that it shows the mesh turning: every frame has the mesh's triangles (summary.json),
and a corner of the mesh turns about +y by omega times the time between two frames (to
the f32 rounding of the points). Renders the last frame, the drum with the bed.

    pvpython tests/paraview/check_mesh.py RUN_DIR OUT.png
"""
import json
import math
import sys
import xml.etree.ElementTree as ET

from paraview.simple import ColorBy, GetActiveViewOrCreate, OpenDataFile, Render, SaveScreenshot, Show, servermanager

run, png = sys.argv[1], sys.argv[2]
summary = json.load(open(run + "/summary.json"))
mesh = summary["drum"]["mesh"]
omega = summary["drum"]["omega"]
drum = OpenDataFile(run + "/drum.pvd")
particles = OpenDataFile(run + "/particles.pvd")
times = list(drum.TimestepValues)
files = {float(d.get("timestep")): d.get("file") for d in ET.parse(run + "/drum.pvd").getroot().iter("DataSet")}
if sorted(files) != times:
    print("FAILED: drum.pvd's times %s, ParaView read %s" % (sorted(files), times))
    sys.exit(1)
if len(times) < 3:
    print("FAILED: %d drum frames" % len(times))
    sys.exit(1)


def corner(t):
    # each frame's file by itself (Fetch of the collection gives its current time's)
    reader = OpenDataFile("%s/%s" % (run, files[t]))
    reader.UpdatePipeline()
    data = servermanager.Fetch(reader)
    if data.GetNumberOfCells() != mesh["triangles"]:
        print("FAILED: %d cells at t = %g, the mesh has %d triangles" % (data.GetNumberOfCells(), t, mesh["triangles"]))
        sys.exit(1)
    # the first triangle's first corner (on the mantle, away from the axis)
    x, y, z = data.GetPoint(0)
    if x * x + z * z < 1e-12:
        print("FAILED: the first triangle's corner lies on the axis: pick another")
        sys.exit(1)
    return math.atan2(-z, x)


worst = 0.0
for t0, t1 in zip(times, times[1:]):
    turned = (corner(t1) - corner(t0)) % (2 * math.pi)
    want = (omega * (t1 - t0)) % (2 * math.pi)
    worst = max(worst, abs((turned - want + math.pi) % (2 * math.pi) - math.pi))
if worst > 1e-5:
    print("FAILED: the mesh turns by omega dt to within %.2e rad, not 1e-5" % worst)
    sys.exit(1)
print("ok: %d drum frames of %d triangles, turning at %.4f rad/s (to %.1e rad)" % (len(times), mesh["triangles"], omega, worst))

view = GetActiveViewOrCreate("RenderView")
view.ViewTime = times[-1]
view.ViewSize = [800, 800]
view.UseColorPaletteForBackground = 0
view.Background = [1, 1, 1]
d = Show(drum, view)
ColorBy(d, ("CELLS", "wall"))
d.Opacity = 0.35
p = Show(particles, view)
p.SetRepresentationType("Points")
p.PointSize = 3
view.CameraPosition = [0, 0.2, 0]
view.CameraFocalPoint = [0, 0, 0]
view.CameraViewUp = [0, 0, 1]
view.ResetCamera()
Render(view)
SaveScreenshot(png, view)
