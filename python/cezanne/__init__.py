"""cezanne from Python: load or build a scene, change its keys, render it.

    import cezanne
    scene = cezanne.load("scenes/default.toml")
    scene["projection"][0]["n"] = [-1, -1, 0, 0]
    r = scene.render(width=320, height=240)
    r.R, r.Z, r.objectId ...          # numpy float32 views of the render
    r.write("results/out.exr")       # the EXR and PNG, as `cezanne render -o`

A scene is its TOML as a dict (the keys of the scene file). Every render,
raster or check goes through the same parser as the command line, so every
check applies, and bad input raises cezanne.SceneError with the message the
command line prints after "cezanne: error: ".
"""

import copy as _copy
import json as _json
import os as _os

# compare() needs the OpenImageIO plugin, which the core looks for beside the
# running executable: here that is Python, so point it at the build's copy
# (build/libcezanne_oiio.so, two folders above this package) unless the user
# already has.
_plugin = _os.path.join(_os.path.dirname(_os.path.dirname(_os.path.dirname(
    _os.path.abspath(__file__)))), "libcezanne_oiio.so")
if not _os.environ.get("CEZANNE_OIIO_PLUGIN") and _os.path.exists(_plugin):
    _os.environ["CEZANNE_OIIO_PLUGIN"] = _plugin

from . import _cezanne
from ._cezanne import Render, SceneError

__all__ = ["Scene", "SceneError", "Render", "load", "compare", "paint", "read", "styles", "write_png"]


class Scene:
    """A scene: its keys as nested dicts and lists (``scene.data``).

    ``scene["camera"]["fov"] = 60`` and ``scene.set("projection.NAME.n", [...])``
    change it; the next render sees the change. Line numbers in the errors of a
    changed scene refer to ``scene.to_toml()``.
    """

    def __init__(self, data, name="<dict>", base_dir="."):
        self.data = data
        self.name = name          # names the scene in messages and outputs
        self.base_dir = base_dir  # mesh files are relative to it
        self._text = None         # the file's own text while data is unchanged
        self._as_loaded = None

    @classmethod
    def from_dict(cls, data, base_dir="."):
        """A scene from a dict shaped like the scene file, checked as a file is."""
        scene = cls(_copy.deepcopy(dict(data)), "<dict>", str(base_dir))
        scene.check()  # bad input raises here, not at the first render
        return scene

    def __getitem__(self, key):
        return self.data[key]

    def __setitem__(self, key, value):
        self.data[key] = value

    def __contains__(self, key):
        return key in self.data

    def set(self, path, value):
        """Sets a key by a dotted path: "camera.fov", "image.width",
        "projection.NAME.n" or "projection.0.n" (a [[projection]], [[object]],
        [[material]] or [[light]] by its name or index)."""
        parts = path.split(".")
        node = self.data
        for i, part in enumerate(parts[:-1]):
            if isinstance(node, list):
                node = _find(node, part, ".".join(parts[: i + 1]))
            else:
                node = node.setdefault(part, {})
        last = parts[-1]
        if isinstance(node, list):
            raise KeyError(f"{path}: ends at a list; name an entry and a key")
        node[last] = value

    def get(self, path):
        """The value at a dotted path (as in set)."""
        node = self.data
        for i, part in enumerate(path.split(".")):
            node = _find(node, part, path) if isinstance(node, list) else node[part]
        return node

    def to_toml(self):
        """The scene as TOML text: what the parser reads."""
        if self._unchanged():
            return self._text
        return _cezanne.dict_to_toml(self.data)

    def _unchanged(self):
        return self._text is not None and self.data == self._as_loaded

    def _source(self, width=None, height=None, spp=None):
        if self._unchanged():  # the file's text: messages name its lines
            return _cezanne._Source(self._text, self.name, self.base_dir, width, height, spp)
        return _cezanne._Source(_cezanne.dict_to_toml(self.data), self.name, self.base_dir,
                                width, height, spp)

    def render(self, width=None, height=None, spp=None, tol=0.05, threads=0, seed=None,
               quiet=True):
        """Ray-traces the scene (`cezanne render`). Returns a Render: numpy views of
        every channel, .stats (what `render` prints) and .write(path)."""
        return _cezanne.render(self._source(width, height, spp), tol, seed, threads, quiet)

    def raster(self, width=None, height=None, spp=None, tol=0.05, gouraud=False, threads=0,
               seed=None, quiet=True):
        """The forward-warp rasterizer (`cezanne raster`)."""
        return _cezanne.raster(self._source(width, height, spp), tol, gouraud, seed, threads,
                               quiet)

    def stmap(self, plate_fov=None, overscan=1.0, width=None, height=None, threads=0):
        """The STMap of `cezanne stmap` (docs/stmap.md): a dict with "map" (output
        pixel -> plate position, a Render: R = s, G = t, A = defined), "inverse"
        (plate pixel -> output position), "plate" (width, height, fov, overscan,
        render_fov), "projection" and the counts of undefined pixels. Raises
        SceneError where no single map exists."""
        return _cezanne.stmap(self._source(width, height, None), plate_fov, overscan, threads)

    def check(self, width=None, height=None, spp=None):
        """Every resolved value: the dict `cezanne check --json` prints."""
        return _json.loads(_cezanne.check(self._source(width, height, spp)))

    def __repr__(self):
        return f"cezanne.Scene({self.name!r})"


def _find(entries, part, path):
    if part.lstrip("-").isdigit():
        return entries[int(part)]
    for e in entries:
        if isinstance(e, dict) and e.get("name") == part:
            return e
    raise KeyError(f"{path}: no entry named {part!r}")


def load(path):
    """Loads a scene file; raises SceneError as `cezanne check` would fail."""
    path = _os.fspath(path)
    text = _cezanne.load_text(path)
    scene = Scene(_cezanne.toml_to_dict(text, path), path,
                  _os.path.dirname(path) or ".")
    scene._text = text
    scene._as_loaded = _copy.deepcopy(scene.data)
    return scene


def read(path):
    """Reads a render's EXR (any EXR with R, G, B) as a Render."""
    return _cezanne.read(_os.fspath(path))


def compare(a, b, threads=0):
    """The metrics of `cezanne compare --json` between two renders (Render objects
    or EXR paths), as a dict."""
    a = a if isinstance(a, Render) else _os.fspath(a)
    b = b if isinstance(b, Render) else _os.fspath(b)
    return _json.loads(_cezanne.compare(a, b, threads))


def paint(render, style="impressionist", seed=None, threads=0, **params):
    """The painterly pass (`cezanne paint`) on a Render or an EXR path. Parameters
    are the command line's options with _ for -: threshold, radii, curvature,
    blur_factor, opacity, grid, min_length, max_length, jitter_h ... jitter_b,
    clip_ids, depth_scale, normal_threshold, order_jitter, layer_error."""
    render = render if isinstance(render, Render) else _os.fspath(render)
    return _cezanne.paint(render, style, seed, threads, **params)


def write_png(path, rgb):
    """Writes a height x width x 3 (or 4) array of linear floats as an 8-bit sRGB
    PNG, as the renders' PNGs are written."""
    _cezanne.write_png(_os.fspath(path), rgb)


def styles():
    """The painting styles paint() accepts."""
    return list(_cezanne.styles())
