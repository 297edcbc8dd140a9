"""wetdem from Python: runs and studies in a notebook, results as arrays.

The same Rust code as the ``wetdem`` command line (the runs write the same files, byte for
byte, so a run started here opens in ParaView and resumes from the CLI)::

    import wetdem
    scene = wetdem.Scene.preset("paper-mm").set(**{"bed.size_ratio": 3, "time.rotations": 2})
    run = wetdem.run(scene, out="runs/a3", backend="cpu", threads=2, progress=True)
    run.granule        # granule.csv: a pandas DataFrame if pandas is installed, else a dict of numpy arrays
    run.state()        # the final state: pos (N, 3), vel, omega, radius, wet, granule, id
    run.bonds()        # the bonds: pairs (M, 2) of particle ids and each bridge's liquid (m^3)
    run.summary        # summary.json as a dict
    study = wetdem.study("study/quick", out="runs/q")
    study.table        # study.csv
    wetdem.load("runs/a3")

Errors: a scene the CLI refuses raises ``SceneError`` with the CLI's message; an unstable
run raises ``Unstable`` (where and when) after writing what the CLI writes; Ctrl-C writes
the run's checkpoint and raises ``KeyboardInterrupt``, and ``run(..., resume=True)``
continues it bit for bit.
"""

import json
import math
import os
import sys

import numpy as np

from . import _wetdem
from ._wetdem import SceneError, Unstable

__all__ = ["Scene", "Run", "Study", "run", "study", "load", "SceneError", "Unstable"]


def _toml_value(v):
    """A Python value as the TOML of a ``--set key=value`` override."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            raise SceneError(f"error: {v} is not a number a scene can hold")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise SceneError(f"error: {v!r}: a scene value is a number, a bool, a string or a list of them")


class Scene:
    """A scene: its TOML text and the ``key.path = value`` overrides on top (as ``--set``)."""

    def __init__(self, name, text, overrides=()):
        self.name, self.text, self.overrides = name, text, list(overrides)
        _wetdem.check_scene(self.name, self.text, self.overrides)

    @classmethod
    def preset(cls, name):
        """A built-in scene (``quick``, ``paper-mm``, ``paper-table1``, ``bench/dry-5k``...)."""
        return cls(name, _wetdem.preset_text(name))

    @classmethod
    def file(cls, path):
        """A scene file."""
        with open(path) as f:
            return cls(str(path), f.read())

    def set(self, **keys):
        """A copy with keys set: ``scene.set(**{"bed.size_ratio": 3})``; a bad key or value
        raises ``SceneError`` naming it."""
        extra = [f"{k}={_toml_value(v)}" for k, v in keys.items()]
        return Scene(self.name, self.text, self.overrides + extra)

    def __repr__(self):
        return f"Scene({self.name!r}, overrides={self.overrides!r})"


def _columns(table):
    """The extension's table as {name: numpy array (f64) or list of str}."""
    out = {}
    for name, kind, payload in table:
        out[name] = np.frombuffer(payload, dtype="<f8").copy() if kind == "f" else list(payload)
    return out


def _frame(columns):
    """A pandas DataFrame where pandas is installed, else the dict of arrays itself."""
    try:
        import pandas as pd
    except ImportError:
        return columns
    return pd.DataFrame(columns)


class Run:
    """A finished run's results, read from its folder (whatever wrote it)."""

    def __init__(self, directory):
        r = _wetdem.load(str(directory))
        self.dir = r["dir"]
        self.summary = json.loads(r["summary"])
        self._granule = _columns(r["granule"])
        self._state = _columns(r["state"])
        a, b, v = r["bonds"]
        self._bonds = (np.frombuffer(a, dtype="<u4"), np.frombuffer(b, dtype="<u4"), np.frombuffer(v, dtype="<f8"))

    @property
    def granule(self):
        """granule.csv's columns (step, rotations, n_g, accreted, eroded, bonds, free_wet and
        the distinct counts): a DataFrame, or a dict of numpy arrays without pandas."""
        return _frame(dict(self._granule))

    def state(self):
        """The final state by particle id: pos, vel, omega (N, 3), radius, wet (bool),
        granule (the label of the particle's wet component, -1 for none), id."""
        s = self._state
        vec = lambda a, b, c: np.stack([s[a], s[b], s[c]], axis=1)
        return {
            "id": s["id"].astype(np.int64),
            "pos": vec("x", "y", "z"),
            "vel": vec("vx", "vy", "vz"),
            "omega": vec("wx", "wy", "wz"),
            "radius": s["radius"],
            "wet": s["wet"] != 0,
            "granule": s["granule"].astype(np.int64),
        }

    def bonds(self):
        """The wet-particle graph at the end: ``pairs`` (M, 2) of particle ids (smaller
        first, sorted) and each bridge's liquid ``volume`` (m^3)."""
        a, b, v = self._bonds
        return {"pairs": np.stack([a, b], axis=1).astype(np.int64), "volume": v.copy()}

    def __repr__(self):
        return f"Run({self.dir!r})"


class Study:
    """A study's aggregate, read from its folder."""

    def __init__(self, directory):
        self.dir = str(directory)

    @property
    def table(self):
        """study.csv: a DataFrame, or a dict of numpy arrays (text columns as lists)."""
        return _frame(_columns(_wetdem.read_table(os.path.join(self.dir, "study.csv"))))

    @property
    def report(self):
        """study.md."""
        with open(os.path.join(self.dir, "study.md")) as f:
            return f.read()

    def __repr__(self):
        return f"Study({self.dir!r})"


class _Progress:
    """Progress for a long call: tqdm where installed, else a line on stderr."""

    def __init__(self, what):
        self.what, self.bar, self.last = what, None, -1.0
        try:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=1000, desc=what, unit="‰")
        except ImportError:
            pass

    def __call__(self, fraction, rotations, n_g):
        done = int(1000 * fraction)
        if self.bar is not None:
            self.bar.update(max(0, done - self.bar.n))
            if n_g is not None:
                self.bar.set_postfix(rotations=f"{rotations:.2f}", n_g=n_g)
        elif fraction - self.last >= 0.01:
            self.last = fraction
            extra = f", {rotations:.2f} rotations, N_g {n_g}" if n_g is not None else ""
            print(f"\r{self.what}: {100 * fraction:5.1f} %{extra}", end="", file=sys.stderr, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()
        elif self.last >= 0:
            print(file=sys.stderr)


def _with_progress(what, show, call):
    """``show``: False, True (a bar) or your own ``f(fraction, rotations, n_g)``, called
    every 100 ms; an exception it raises stops the run as Ctrl-C does."""
    if callable(show):
        return call(show)
    bar = _Progress(what) if show else None
    try:
        return call(bar)
    finally:
        if bar is not None:
            bar.close()


def run(scene, out=None, backend="auto", threads=None, resume=False, force=False, progress=False):
    """Run a scene as ``wetdem run`` does, writing the same files into ``out``; returns the
    ``Run``. ``resume=True`` continues an interrupted run in ``out`` from its checkpoint."""
    if isinstance(scene, str):
        scene = Scene.preset(scene) if not os.path.exists(scene) else Scene.file(scene)
    out = None if out is None else str(out)
    call = lambda bar: _wetdem.run(
        scene.name, scene.text, scene.overrides, out, backend, threads, resume, force, bar
    )
    return Run(_with_progress(f"wetdem {scene.name}", progress, call))


def study(study, out=None, jobs=None, threads=1, backend="auto", progress=False):
    """Run a study as ``wetdem study`` does (a study file or a built-in one such as
    ``study/quick``), keeping its finished runs and continuing interrupted ones; returns
    the ``Study``."""
    out = None if out is None else str(out)
    call = lambda bar: _wetdem.study(str(study), out, jobs, threads, backend, bar)
    return Study(_with_progress(f"wetdem study {study}", progress, call))


def load(directory):
    """An existing run folder's results, whatever wrote it."""
    return Run(directory)
