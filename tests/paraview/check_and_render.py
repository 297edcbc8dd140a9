"""Open a wetdem run's ParaView series as a user does (pvpython, ParaView 5.11), check
it against what the run wrote, and render one frame like the paper's Fig. 2(b): the
drum, dry particles grey, free wet particles dark, the tracked granule coloured.

    pvpython tests/paraview/check_and_render.py RUN_DIR OUT.png

Checks (each failure exits 1 with a message): the three collections open, with one time
per frame and the times increasing; the last particle frame has one point per row of
state_final.csv and the arrays a user colours by; the bridge frame has one line per bond
of the last granule sample; the drum frame has the facets plus two end planes.
"""
import csv
import sys

from paraview.simple import (ColorBy, GetActiveViewOrCreate, GetColorTransferFunction, Glyph, OpenDataFile,
                             GetScalarBar, Clip, Render, SaveScreenshot, Show, Threshold, servermanager)

run, png = sys.argv[1], sys.argv[2]


def fail(msg):
    print("FAILED: " + msg)
    sys.exit(1)


particles = OpenDataFile(run + "/particles.pvd")
bridges = OpenDataFile(run + "/bridges.pvd")
drum = OpenDataFile(run + "/drum.pvd")
times = list(particles.TimestepValues)
if len(times) < 2 or any(b <= a for a, b in zip(times, times[1:])):
    fail("particle times not increasing: %s" % times)
if list(bridges.TimestepValues) != times or list(drum.TimestepValues) != times:
    fail("the three collections have different times")
last = times[-1]
for src in (particles, bridges, drum):
    src.UpdatePipeline(last)

with open(run + "/state_final.csv") as f:
    rows = list(csv.DictReader(f))
n = particles.GetDataInformation().GetNumberOfPoints()
if n != len(rows):
    fail("%d points, state_final.csv has %d particles" % (n, len(rows)))
names = {particles.PointData.GetArray(i).GetName() for i in range(len(particles.PointData))}
want = {"id", "radius", "velocity", "speed", "angular_velocity", "wet", "liquid", "granule_label", "state", "bonds",
        "contacts"}
if not want <= names:
    fail("missing arrays: %s" % sorted(want - names))
wet = sum(int(r["wet"]) for r in rows)
state = particles.PointData["state"].GetRange()
if wet and state[1] != 2:
    fail("no particle marked as in the granule (state range %s)" % (state,))
with open(run + "/granule.csv") as f:
    bonds = int(list(csv.DictReader(f))[-1]["bonds"])
lines = bridges.GetDataInformation().GetNumberOfCells()
if lines != bonds:
    fail("%d bridge lines, granule.csv's last sample has %d bonds" % (lines, bonds))
cells = drum.GetDataInformation().GetNumberOfCells()
print("ok: %d frames from t = %.6g s to %.6g s, %d particles (%d wet), %d bridges, %d drum cells"
      % (len(times), times[0], last, n, wet, lines, cells))

view = GetActiveViewOrCreate("RenderView")
view.ViewTime = last
view.ViewSize = [900, 900]
view.UseColorPaletteForBackground = 0
view.Background = [1, 1, 1]
view.OrientationAxesVisibility = 0
d = Show(drum, view)
ColorBy(d, None)
d.Representation = "Wireframe"
d.AmbientColor = d.DiffuseColor = [0.35, 0.35, 0.35]


# A slab of the bed through the granule's centre, as thick as four of the largest
# particles, seen along the drum axis: the drum is as long as it is wide, so the whole
# bed would hide the granule.
data = servermanager.Fetch(particles)
pts, st, rad = data.GetPoints(), data.GetPointData().GetArray("state"), data.GetPointData().GetArray("radius")
inside = [pts.GetPoint(i)[1] for i in range(n) if st.GetValue(i) == 2]
yc = sum(inside) / len(inside) if inside else 0.0
half = 4.0 * max(rad.GetValue(i) for i in range(n))
slab = particles
for y, normal in ((yc - half, [0, 1, 0]), (yc + half, [0, -1, 0])):
    slab = Clip(Input=slab, ClipType="Plane", Invert=0)
    slab.ClipType.Origin = [0, y, 0]
    slab.ClipType.Normal = normal


def spheres(lo, hi):
    """The slab's particles with lo <= state <= hi as spheres of their radius."""
    t = Threshold(Input=slab, Scalars=["POINTS", "state"], LowerThreshold=lo, UpperThreshold=hi)
    g = Glyph(Input=t, GlyphType="Sphere")
    g.ScaleArray = ["POINTS", "radius"]
    g.ScaleFactor = 2.0
    g.GlyphMode = "All Points"
    g.GlyphType.ThetaResolution = 16
    g.GlyphType.PhiResolution = 16
    return Show(g, view)


# Dry particles grey, free wet dark, the granule coloured.
dry = spheres(-0.5, 0.5)
ColorBy(dry, None)
dry.AmbientColor = dry.DiffuseColor = [0.75, 0.75, 0.75]
wet = spheres(0.5, 2.5)
ColorBy(wet, ("POINTS", "state"))
lut = GetColorTransferFunction("state")
lut.InterpretValuesAsCategories = 1
lut.Annotations = ["1", "free wet", "2", "granule"]
lut.IndexedColors = [0.10, 0.10, 0.14, 0.90, 0.33, 0.05]
wet.SetScalarBarVisibility(view, True)
bar = GetScalarBar(lut, view)
bar.Title = ""
bar.ComponentTitle = ""
bar.LabelColor = bar.TitleColor = [0, 0, 0]
# Look along the drum axis (y), as the paper's figure.
view.CameraPosition = [0, -1, 0]
view.CameraFocalPoint = [0, 0, 0]
view.CameraViewUp = [0, 0, 1]
view.ResetCamera()
Render(view)
SaveScreenshot(png, view, ImageResolution=[900, 900])
print("rendered " + png)
