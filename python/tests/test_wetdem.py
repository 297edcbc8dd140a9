"""The Python package against the command line it wraps: the same files byte for byte, the
same errors, a resume that continues bit for bit, a study's table equal to its study.csv,
and the docs' example executed."""

import os
import re
import signal
import subprocess

import numpy as np
import pytest

import wetdem

# A small, short version of the quick scene: 300 spheres, a tenth of a rotation settled,
# half a rotation measured (about 5 s on one core).
SMALL = {
    "bed.count": 300,
    "bed.granule": 20,
    "bed.free_wet": 40,
    "bed.settle_rotations": 0.1,
    "time.rotations": 0.5,
    "output.thermo_every": 500,
}


def small():
    return wetdem.Scene.preset("quick").set(**SMALL)


def sets(d):
    out = []
    for k, v in d.items():
        out += ["--set", f"{k}={wetdem._toml_value(v)}"]
    return out


def cli_run(cli, out, extra=()):
    args = [cli, "run", "quick", "-q", "--backend", "cpu", "--threads", "2", "--out", str(out)] + sets(SMALL) + list(extra)
    return subprocess.run(args, capture_output=True, text=True)


# The files a run writes that hold no timings (thermo.csv and summary.json do).
SAME = ["granule.csv", "state_final.csv", "bonds_final.csv", "scene.toml"]


def test_a_run_writes_the_cli_files_and_reads_them_as_arrays(cli, tmp_path):
    r = wetdem.run(small(), out=tmp_path / "py", backend="cpu", threads=2)
    p = cli_run(cli, tmp_path / "cli")
    assert p.returncode == 0, p.stderr
    for f in SAME:
        assert (tmp_path / "py" / f).read_bytes() == (tmp_path / "cli" / f).read_bytes(), f
    # The arrays are the files' numbers.
    rows = np.loadtxt(tmp_path / "cli" / "state_final.csv", delimiter=",", skiprows=1)
    st = r.state()
    assert st["pos"].shape == (300, 3) and np.array_equal(st["pos"], rows[:, 1:4])
    assert np.array_equal(st["id"], rows[:, 0].astype(int)) and st["wet"].sum() == 60
    g = r.granule
    n_g = g["n_g"] if isinstance(g, dict) else g["n_g"].to_numpy()
    acc = g["accreted"] if isinstance(g, dict) else g["accreted"].to_numpy()
    ero = g["eroded"] if isinstance(g, dict) else g["eroded"].to_numpy()
    assert n_g[0] == 20 and np.array_equal(n_g, 20 + acc - ero)
    b = r.bonds()
    assert b["pairs"].shape[1] == 2 and len(b["pairs"]) == len(b["volume"]) > 0
    assert len(b["pairs"]) == int(g["bonds"][len(g["bonds"]) - 1])
    assert r.summary["particles"] == 300 and r.summary["exit"] == "ok"
    assert wetdem.load(tmp_path / "cli").state()["pos"].tolist() == st["pos"].tolist()


def test_scene_errors_raise_the_cli_message(cli, tmp_path):
    with pytest.raises(wetdem.SceneError) as e:
        wetdem.Scene.preset("quick").set(**{"bed.count": -3})
    p = subprocess.run([cli, "check", "quick", "--set", "bed.count=-3"], capture_output=True, text=True)
    assert p.returncode == 2
    assert str(e.value).strip() == p.stderr.strip(), (str(e.value), p.stderr)
    with pytest.raises(wetdem.SceneError, match="no built-in scene"):
        wetdem.Scene.preset("no-such-scene")


# Two particles rammed into each other at 50 m/s with a dt near the spring limit (the
# CLI's own unstable case, tests/cli.rs).
RAMMED = """
[time]
dt = 1.5e-4
allow_unstable = true
steps = 10

[drum]
diameter = 0.02
facets = 24
froude = 0.5

[[particle]]
pos = [0.0, 0.0, -0.005]
radius = 5e-4
wet = true
vel = [0.0, 0.0, 50.0]

[[particle]]
pos = [0.0, 0.0, -0.0039]
radius = 5e-4
wet = true
"""


def test_an_unstable_run_raises_after_writing_its_files(tmp_path):
    scene = wetdem.Scene("rammed", RAMMED)
    with pytest.raises(wetdem.Unstable, match="unstable at step") as e:
        wetdem.run(scene, out=tmp_path / "u", backend="cpu")
    assert "particle" in str(e.value)
    assert '"unstable"' in (tmp_path / "u" / "summary.json").read_text()


def test_an_interrupted_run_resumes_bit_for_bit(tmp_path):
    # Two rotations, so that the run is still going at the first progress call (100 ms).
    longer = small().set(**{"time.rotations": 2.0})
    whole = wetdem.run(longer, out=tmp_path / "whole", backend="cpu", threads=2)
    # Ctrl-C (SIGINT) from the first progress call, so it lands inside the run whatever the
    # machine's speed: the run writes its checkpoint, the call raises.
    sent = []

    def interrupt(fraction, rotations, n_g):
        if not sent:
            sent.append(fraction)
            os.kill(os.getpid(), signal.SIGINT)

    # Python raises KeyboardInterrupt on SIGINT only where it found SIGINT's default action
    # at start-up; a background job (`cmd &` in a script) starts with it ignored.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            wetdem.run(longer, out=tmp_path / "cut", backend="cpu", threads=2, progress=interrupt)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert sent and (tmp_path / "cut" / "checkpoint.bin").is_file()
    assert not (tmp_path / "cut" / "state_final.csv").exists()
    again = wetdem.run(longer, out=tmp_path / "cut", backend="cpu", threads=2, resume=True)
    for f in ["granule.csv", "state_final.csv", "bonds_final.csv"]:
        assert (tmp_path / "cut" / f).read_bytes() == (tmp_path / "whole" / f).read_bytes(), f
    assert again.summary["steps"] == whole.summary["steps"]


def test_a_study_table_is_its_csv(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        '[study]\nbase = "quick"\nreplicas = 2\nrotations = 0.3\n'
        '[set]\n"bed.count" = 300\n"bed.granule" = 20\n"bed.free_wet" = 40\n"bed.settle_rotations" = 0.1\n'
        '[sweep]\n"bed.size_ratio" = [1.0, 2.0]\n'
    )
    s = wetdem.study(f, out=tmp_path / "out", jobs=2)
    t = s.table
    rows = (tmp_path / "out" / "study.csv").read_text().splitlines()
    header = rows[0].split(",")
    cols = t if isinstance(t, dict) else {c: t[c].tolist() for c in t.columns}
    assert list(cols) == header and len(cols["n_g"]) == len(rows) - 1
    n_g = [float(r.split(",")[header.index("n_g")]) for r in rows[1:]]
    assert list(map(float, cols["n_g"])) == n_g
    assert "## The paper's statements" in s.report


def test_the_docs_example_runs(tmp_path, monkeypatch):
    """docs/python.md's example, executed as written (in a scratch folder)."""
    text = open(os.path.join(os.path.dirname(__file__), "..", "..", "docs", "python.md")).read()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "docs/python.md has no python block"
    monkeypatch.chdir(tmp_path)
    env = {}
    for b in blocks:
        exec(compile(b, "docs/python.md", "exec"), env)
    assert (tmp_path / "fig4.png").stat().st_size > 10_000
