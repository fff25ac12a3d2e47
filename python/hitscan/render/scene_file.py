"""Scene description files for `hitscan render`: meshes and built-in shapes with a transform
and a material each, lights and a camera, in TOML (or JSON of the same structure).

    desc = load_scene("cornell")             # bundled scene, or a .toml/.json path, or a mesh
    desc.mesh, desc.material_ids, desc.materials, desc.lights, desc.camera

The format (docs/scene_format.md has the full reference and an example):

    [camera]                     # optional; eye, target required; up = [0, 1, 0],
    eye = [0, 1, 5]              # fov = 60 (vertical, degrees), size = [640, 480]
    target = [0, 0.5, 0]

    [materials.white]            # name -> material; "default" exists and may be redefined
    type = "diffuse"             # diffuse (color = albedo), mirror and glass (color = tint,
    color = [0.73, 0.73, 0.73]   # glass: ior = 1.5), emissive (color, intensity required)
    smooth = true                # interpolated vertex normals; smooth is a material property

    [[objects]]
    mesh = "bunny.ply"           # relative to the scene file; "bunny" = the bundled mesh
    material = "white"           # optional, "default"; name = "..." optional
    scale = 2.0                  # or [sx, sy, sz]; then rotate (in list order), then translate
    rotate = [{axis = [0, 1, 0], degrees = 30}]
    translate = [0, 1, 0]        # matrix = 4 rows of 4 instead of scale/rotate/translate
    [[objects]]
    shape = "sphere"             # sphere: center, radius, subdivisions = 4 (icosphere)
    center = [0, 1, 0]           # quad: corner, edge_u, edge_v (normal cross(u, v))
    radius = 1                   # box: min, max (normals outwards); transforms apply too

    [[lights]]
    type = "point"               # position, intensity (radiant intensity), color = [1, 1, 1]
    position = [0, 10, 0]
    intensity = 100
    [[lights]]
    type = "rect"                # corner, edge_u, edge_v, intensity (radiance), color,
    corner = [-1, 3, -1]         # two_sided = false (emits towards cross(u, v) only)
    edge_u = [2, 0, 0]
    edge_v = [0, 0, 2]
    intensity = 5

A rect light is also geometry: its two triangles (two pairs, opposite windings, when two-sided)
are appended to the mesh after the objects with a generated emissive material, so camera and
reflected rays see it. Emissive triangles emit on the side of cross(v1 - v0, v2 - v0).

Every mistake is a HitscanError naming the file, the key path and the value, e.g.
`cornell.toml: objects[2].material = "gold": no such material; defined: default, white`.
"""

from __future__ import annotations

import difflib
import json
import math
import numbers
import os
import re
from dataclasses import dataclass, field, fields
from typing import Any, Union

import numpy as np

from .._core import HitscanError
from ..api import Mesh
from .camera import UP, Camera
from ..sampling import unit

_DATA = os.path.join(os.path.dirname(os.path.dirname(__file__)), "data")  # hitscan/data

#: Scene files shipped with the package, by the name load_scene() accepts instead of a path.
BUNDLED_SCENES = {
    "cornell": os.path.join(_DATA, "scenes", "cornell.toml"),
    "showcase": os.path.join(_DATA, "scenes", "showcase.toml"),
}

MATERIAL_KINDS = ("diffuse", "mirror", "glass", "emissive")
SHAPES = ("sphere", "quad", "box")
LIGHT_TYPES = ("point", "rect")
SCENE_EXTENSIONS = {".toml": "toml", ".json": "json"}

#: Camera defaults when the scene's [camera] leaves them out.
DEFAULT_FOV = 60.0
DEFAULT_SIZE = (640, 480)
#: Icosphere subdivisions: 4 gives 5120 triangles, 7 gives 327,680 (the most allowed).
DEFAULT_SUBDIVISIONS = 4
MAX_SUBDIVISIONS = 7


def _frozen_array(where: str, name: str, value: Any, nonnegative: bool = True) -> np.ndarray:
    arr = np.array(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or (nonnegative and np.any(arr < 0)):
        raise HitscanError(f"{where}: {name} = {value!r}; expected 3 finite numbers"
                           + (" >= 0" if nonnegative else ""))
    arr.flags.writeable = False
    return arr


class _ValueEq:
    """Equality and hashing by field values, arrays compared elementwise (frozen records
    holding numpy arrays cannot use the dataclass-generated __eq__)."""

    def _key(self):
        return tuple(tuple(v.tolist()) if isinstance(v, np.ndarray) else v
                     for v in (getattr(self, f.name) for f in fields(self)))

    def __eq__(self, other):
        return type(other) is type(self) and self._key() == other._key()

    def __hash__(self):
        return hash(self._key())


@dataclass(frozen=True, eq=False)
class Material(_ValueEq):
    """How a surface scatters or emits. color: albedo (diffuse), tint (mirror, glass) or the
    emitted colour (emissive, which reflects nothing); None gives (0.8, 0.8, 0.8) for diffuse,
    (1, 1, 1) otherwise. emission: radiance, intensity * color for emissive, else zeros."""

    name: str
    kind: str
    color: Any = None
    ior: float = 1.5
    emission: Any = None
    smooth: bool = False

    def __post_init__(self):
        where = f"Material({self.name!r})"
        if self.kind not in MATERIAL_KINDS:
            raise HitscanError(f"{where}: kind = {self.kind!r}; expected one of "
                               f"{', '.join(MATERIAL_KINDS)}")
        color = self.color
        if color is None:
            color = (0.8, 0.8, 0.8) if self.kind == "diffuse" else (1.0, 1.0, 1.0)
        object.__setattr__(self, "color", _frozen_array(where, "color", color))
        emission = np.zeros(3) if self.emission is None else self.emission
        object.__setattr__(self, "emission", _frozen_array(where, "emission", emission))
        if self.kind != "emissive" and np.any(self.emission != 0):
            raise HitscanError(f"{where}: emission = {self.emission.tolist()} on a {self.kind} "
                               "material; expected zeros (only emissive materials emit)")
        ior = self.ior if isinstance(self.ior, numbers.Real) else math.nan
        if not (math.isfinite(ior) and ior > 0):
            raise HitscanError(f"{where}: ior = {self.ior!r}; expected a finite number > 0")
        object.__setattr__(self, "ior", float(ior))
        object.__setattr__(self, "smooth", bool(self.smooth))


#: Material 0 of every scene unless the file redefines "default": the renderer's albedo.
DEFAULT_MATERIAL = Material("default", "diffuse", color=(0.85, 0.80, 0.72))


@dataclass(frozen=True, eq=False)
class PointLight(_ValueEq):
    """An isotropic point light; intensity is radiant intensity per channel, so a surface at
    distance r facing it at angle theta receives irradiance intensity * cos(theta) / r^2."""

    position: Any
    intensity: Any

    def __post_init__(self):
        object.__setattr__(self, "position",
                           _frozen_array("PointLight", "position", self.position, False))
        object.__setattr__(self, "intensity",
                           _frozen_array("PointLight", "intensity", self.intensity))


@dataclass(frozen=True, eq=False)
class RectLight(_ValueEq):
    """A parallelogram corner + s * edge_u + t * edge_v (s, t in [0, 1]) of constant radiance.
    Its triangles are also in the scene mesh with material materials[material_id]; one-sided
    lights emit towards normal = normalize(cross(edge_u, edge_v)) only."""

    corner: Any
    edge_u: Any
    edge_v: Any
    radiance: Any
    two_sided: bool = False
    material_id: int = -1

    def __post_init__(self):
        for name in ("corner", "edge_u", "edge_v"):
            object.__setattr__(self, name,
                               _frozen_array("RectLight", name, getattr(self, name), False))
        object.__setattr__(self, "radiance", _frozen_array("RectLight", "radiance",
                                                           self.radiance))
        if not np.linalg.norm(np.cross(self.edge_u, self.edge_v)) > 0:
            raise HitscanError(f"RectLight: edge_u = {self.edge_u.tolist()} and edge_v = "
                               f"{self.edge_v.tolist()} span no area; expected two non-parallel "
                               "nonzero edges")
        object.__setattr__(self, "two_sided", bool(self.two_sided))
        object.__setattr__(self, "material_id", int(self.material_id))

    @property
    def normal(self) -> np.ndarray:
        """Unit normal of the emitting side (of the front side when two-sided)."""
        n = np.cross(self.edge_u, self.edge_v)
        return n / np.linalg.norm(n)

    @property
    def area(self) -> float:
        return float(np.linalg.norm(np.cross(self.edge_u, self.edge_v)))


Light = Union[PointLight, RectLight]


@dataclass
class SceneDescription:
    """A scene ready to build and render: one world-space mesh of every object and rect light
    (objects first, in file order), with a material and vertex normals for shading."""

    mesh: Mesh
    material_ids: np.ndarray      # (F,) int32 index into materials, per triangle of mesh
    materials: list               # list[Material]; materials[0] is "default"
    vertex_normals: np.ndarray    # (V, 3) float64 unit (zero for vertices of no proper triangle)
    lights: list = field(default_factory=list)   # list[PointLight | RectLight], file order
    camera: Camera | None = None  # None: the renderer's default camera
    objects: list = field(default_factory=list)  # (name, first triangle, count) in mesh order
    path: str | None = None

    def material_of(self, name: str) -> int:
        """Index of the material called name."""
        for i, m in enumerate(self.materials):
            if m.name == name:
                return i
        raise HitscanError(f"SceneDescription: no material {name!r}; defined: "
                           f"{', '.join(m.name for m in self.materials)}")


# ---------------------------------------------------------------- errors and key paths


def _path_str(path: tuple) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _show(value: Any) -> str:
    """A value as the file spells it (strings in double quotes, lists in brackets)."""
    try:
        return json.dumps(value, ensure_ascii=False, default=str)
    except (TypeError, ValueError):
        return repr(value)


_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z_\"'][^\]]*?)\s*\]\]?\s*(#.*)?$")


def _toml_line(text: str, path: tuple) -> int | None:
    """Line (1-based) of the key at path in TOML text, found by reading table headers and
    `key =` lines only (no inline tables or dotted keys): good enough to point at, not a parser.
    """
    if not path:
        return None
    lines = text.splitlines()
    # The table the path lives in: [[objects]] number i, [materials.name], [camera], ...
    if len(path) >= 2 and isinstance(path[1], int):
        header, nth, rest = (path[0],), path[1], path[2:]
        double = True
    elif path[0] == "materials" and len(path) >= 2:
        header, nth, rest, double = ("materials", path[1]), 0, path[2:], False
    elif len(path) >= 2:
        header, nth, rest, double = (path[0],), 0, path[1:], False
    else:  # a top-level key: its own header or `key =` before the first header
        for i, line in enumerate(lines):
            m = _HEADER.match(line)
            if m and _split_key(m.group(2))[:1] == [str(path[0])]:
                return i + 1
            if re.match(rf"^\s*{re.escape(str(path[0]))}\s*=", line):
                return i + 1
        return None
    start, seen = None, -1
    for i, line in enumerate(lines):
        m = _HEADER.match(line)
        if m is None:
            continue
        if start is not None:
            end = i
            break
        if (m.group(1) == "[[") == double and _split_key(m.group(2)) == [str(h) for h in header]:
            seen += 1
            if seen == nth:
                start = i
    else:
        end = len(lines)
    if start is None:
        return None
    key = next((str(p) for p in rest if not isinstance(p, int)), None)
    if key is not None:
        for i in range(start + 1, end):
            m = re.match(r'^\s*("?)([^"=\s]+)\1\s*=', lines[i])
            if m and m.group(2) == key:
                return i + 1
    return start + 1


def _split_key(key: str) -> list[str]:
    return [p.strip().strip('"').strip("'") for p in key.split(".")]


class _Reader:
    """Reads one parsed scene document; every check goes through fail() so messages agree."""

    def __init__(self, name: str, text: str | None, fmt: str, base_dir: str):
        self.name = name
        self.text = text
        self.fmt = fmt
        self.base_dir = base_dir

    def fail(self, path: tuple, message: str, value: Any = ..., *,
             line_of: tuple | None = None) -> HitscanError:
        """The error for the key at path (line_of: the key whose line to name, if not path)."""
        where = self.name
        if self.fmt == "toml" and self.text is not None:
            line = _toml_line(self.text, path if line_of is None else line_of)
            if line is not None:
                where += f": line {line}"
        key = _path_str(path)
        if value is not ...:
            key = f"{key or 'the document'} = {_show(value)}"
        return HitscanError(f"{where}: {key}: {message}" if key else f"{where}: {message}")

    # -------------------------------------------------------- typed values

    def table(self, path: tuple, value: Any) -> dict:
        if not isinstance(value, dict):
            raise self.fail(path, "expected a table", value)
        return value

    def keys(self, path: tuple, table: dict, allowed, required=(), hint: dict | None = None):
        for key in table:
            if key not in allowed:
                extra = (hint or {}).get(key)
                if extra is None:
                    close = difflib.get_close_matches(str(key), allowed, n=1)
                    extra = (f"did you mean {_show(close[0])}? " if close else "") + \
                        f"expected one of {', '.join(allowed)}"
                raise self.fail(path, f"unknown key {_show(key)}; {extra}", line_of=path + (key,))
        for key in required:
            if key not in table:
                raise self.fail(path, f"missing key {_show(key)}")

    def number(self, path: tuple, value: Any, *, minimum: float | None = None,
               positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise self.fail(path, "expected a number", value)
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(path, "expected a finite number", value)
        if positive and not x > 0:
            raise self.fail(path, "expected a number > 0", value)
        if minimum is not None and x < minimum:
            raise self.fail(path, f"expected a number >= {minimum:g}", value)
        return x

    def integer(self, path: tuple, value: Any, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or \
                not lo <= value <= hi:
            raise self.fail(path, f"expected an integer from {lo} to {hi}", value)
        return int(value)

    def boolean(self, path: tuple, value: Any) -> bool:
        if not isinstance(value, bool):
            raise self.fail(path, "expected true or false", value)
        return value

    def string(self, path: tuple, value: Any) -> str:
        if not isinstance(value, str):
            raise self.fail(path, "expected a string", value)
        return value

    def vector(self, path: tuple, value: Any, n: int = 3, *, nonzero: bool = False,
               lo: float | None = None, hi: float | None = None) -> np.ndarray:
        if not isinstance(value, (list, tuple)) or \
                any(isinstance(c, bool) or not isinstance(c, numbers.Real) for c in value):
            raise self.fail(path, f"expected a list of {n} numbers", value)
        if len(value) != n:
            raise self.fail(path, f"expected {n} numbers, got {len(value)}", value)
        v = np.array(value, dtype=np.float64)
        if not np.all(np.isfinite(v)):
            raise self.fail(path, "expected finite numbers", value)
        if nonzero and not np.any(v != 0):
            raise self.fail(path, "expected a nonzero vector", value)
        if lo is not None and np.any(v < lo) or hi is not None and np.any(v > hi):
            bounds = f"in [{lo:g}, {hi:g}]" if hi is not None else f">= {lo:g}"
            raise self.fail(path, f"expected every component {bounds}", value)
        return v

    # -------------------------------------------------------- sections

    def materials(self, doc: dict) -> list[Material]:
        out = {"default": DEFAULT_MATERIAL}
        section = self.table(("materials",), doc.get("materials", {}))
        for name, spec in section.items():
            path = ("materials", name)
            spec = self.table(path, spec)
            if "type" not in spec:
                raise self.fail(path, f"missing key \"type\"; expected one of "
                                f"{', '.join(MATERIAL_KINDS)}")
            kind = self.string(path + ("type",), spec["type"])
            if kind not in MATERIAL_KINDS:
                raise self.fail(path + ("type",), "unknown material type; expected one of "
                                f"{', '.join(MATERIAL_KINDS)}", kind)
            allowed = {"diffuse": ("type", "color", "smooth"),
                       "mirror": ("type", "color", "smooth"),
                       "glass": ("type", "color", "ior", "smooth"),
                       "emissive": ("type", "color", "intensity")}[kind]
            self.keys(path, spec, allowed, ("intensity",) if kind == "emissive" else ())
            color = None
            if "color" in spec:
                color = self.vector(path + ("color",), spec["color"], lo=0.0,
                                    hi=None if kind == "emissive" else 1.0)
            ior = 1.5
            if "ior" in spec:
                ior = self.number(path + ("ior",), spec["ior"], positive=True)
            emission = None
            if kind == "emissive":
                intensity = self.number(path + ("intensity",), spec["intensity"], minimum=0.0)
                color = np.ones(3) if color is None else color
                emission = intensity * color
            smooth = self.boolean(path + ("smooth",), spec.get("smooth", False))
            out[name] = Material(name, kind, color, ior, emission, smooth)
        return list(out.values())

    def camera(self, doc: dict) -> Camera | None:
        if "camera" not in doc:
            return None
        path = ("camera",)
        spec = self.table(path, doc["camera"])
        self.keys(path, spec, ("eye", "target", "up", "fov", "size"), ("eye", "target"))
        eye = self.vector(path + ("eye",), spec["eye"])
        target = self.vector(path + ("target",), spec["target"])
        if np.array_equal(eye, target):
            raise self.fail(path + ("target",), "same point as eye; expected the point looked "
                            "at", spec["target"])
        up = self.vector(path + ("up",), spec.get("up", list(UP)), nonzero=True)
        fov = self.number(path + ("fov",), spec.get("fov", DEFAULT_FOV))
        if not 0 < fov < 180:
            raise self.fail(path + ("fov",), "expected 0 < fov < 180 (vertical, degrees)",
                            spec["fov"])
        size = spec.get("size", list(DEFAULT_SIZE))
        if not isinstance(size, (list, tuple)) or len(size) != 2 or any(
                isinstance(s, bool) or not isinstance(s, numbers.Integral) or s < 1
                for s in size):
            raise self.fail(path + ("size",), "expected [width, height], integers >= 1", size)
        return Camera(tuple(eye.tolist()), tuple(target.tolist()), int(size[0]), int(size[1]),
                      fov, tuple(up.tolist()))

    def transform(self, path: tuple, spec: dict) -> tuple[np.ndarray, np.ndarray]:
        """The object's linear part L (3x3) and translation t: world = L @ p + t."""
        trs = [k for k in ("scale", "rotate", "translate") if k in spec]
        if "matrix" in spec:
            if trs:
                raise self.fail(path, f"both matrix and {', '.join(trs)} given; expected "
                                "either a matrix or scale/rotate/translate")
            mpath = path + ("matrix",)
            rows = spec["matrix"]
            if not isinstance(rows, (list, tuple)) or len(rows) != 4:
                raise self.fail(mpath, "expected 4 rows of 4 numbers", rows)
            m = np.array([self.vector(mpath + (i,), r, 4) for i, r in enumerate(rows)])
            if not np.array_equal(m[3], [0, 0, 0, 1]):
                raise self.fail(mpath + (3,), "expected [0, 0, 0, 1] (affine transforms only)",
                                rows[3])
            linear, offset = m[:3, :3], m[:3, 3]
            if not np.linalg.cond(linear) < 1e12:
                raise self.fail(mpath, "singular (determinant "
                                f"{np.linalg.det(linear):.3g}); expected an invertible transform")
            return linear, offset
        linear = np.eye(3)
        if "scale" in spec:
            s = spec["scale"]
            spath = path + ("scale",)
            if isinstance(s, (list, tuple)):
                factors = self.vector(spath, s)
            else:
                factors = np.full(3, self.number(spath, s))
            if np.any(factors == 0):
                raise self.fail(spath, "expected nonzero factors (a zero scale flattens the "
                                "object)", s)
            linear = np.diag(factors)
        if "rotate" in spec:
            rpath = path + ("rotate",)
            rotations = spec["rotate"]
            if not isinstance(rotations, (list, tuple)):
                raise self.fail(rpath, "expected a list of {axis, degrees} tables", rotations)
            for i, r in enumerate(rotations):
                r = self.table(rpath + (i,), r)
                self.keys(rpath + (i,), r, ("axis", "degrees"), ("axis", "degrees"))
                axis = self.vector(rpath + (i, "axis"), r["axis"], nonzero=True)
                degrees = self.number(rpath + (i, "degrees"), r["degrees"])
                linear = _rotation(axis, degrees) @ linear
        offset = np.zeros(3)
        if "translate" in spec:
            offset = self.vector(path + ("translate",), spec["translate"])
        return linear, offset

    def shape(self, path: tuple, spec: dict, shape: str):
        """Object-space vertices, faces and unit vertex normals of a built-in shape."""
        if shape == "sphere":
            self.keys(path, spec, _OBJECT_KEYS + ("center", "radius", "subdivisions"),
                      ("center", "radius"), _SMOOTH_HINT)
            center = self.vector(path + ("center",), spec["center"])
            radius = self.number(path + ("radius",), spec["radius"], positive=True)
            sub = self.integer(path + ("subdivisions",),
                               spec.get("subdivisions", DEFAULT_SUBDIVISIONS), 0, MAX_SUBDIVISIONS)
            import trimesh

            ico = trimesh.creation.icosphere(subdivisions=sub, radius=1.0)
            on_sphere = unit(np.asarray(ico.vertices, np.float64))
            return center + radius * on_sphere, np.asarray(ico.faces), on_sphere
        if shape == "quad":
            self.keys(path, spec, _OBJECT_KEYS + ("corner", "edge_u", "edge_v"),
                      ("corner", "edge_u", "edge_v"), _SMOOTH_HINT)
            corner, u, v = self.parallelogram(path, spec)
            return _quad(corner, u, v)
        self.keys(path, spec, _OBJECT_KEYS + ("min", "max"), ("min", "max"), _SMOOTH_HINT)
        lo = self.vector(path + ("min",), spec["min"])
        hi = self.vector(path + ("max",), spec["max"])
        if not np.all(lo < hi):
            raise self.fail(path + ("max",), f"expected every component > min = "
                            f"{_show(spec['min'])}", spec["max"])
        return _box(lo, hi)

    def parallelogram(self, path: tuple, spec: dict):
        corner = self.vector(path + ("corner",), spec["corner"])
        u = self.vector(path + ("edge_u",), spec["edge_u"], nonzero=True)
        v = self.vector(path + ("edge_v",), spec["edge_v"], nonzero=True)
        n = np.cross(u, v)
        if not np.linalg.norm(n) > 1e-12 * np.linalg.norm(u) * np.linalg.norm(v):
            raise self.fail(path + ("edge_v",), f"parallel to edge_u = {_show(spec['edge_u'])}; "
                            "expected two edges spanning an area", spec["edge_v"])
        return corner, u, v

    def mesh_file(self, path: tuple, spec: dict):
        from ..io import load

        self.keys(path, spec, _OBJECT_KEYS, hint=_SMOOTH_HINT)
        rel = self.string(path + ("mesh",), spec["mesh"])
        file = rel if rel == "bunny" else os.path.join(self.base_dir, rel)
        try:
            mesh = load(file)
        except HitscanError as exc:
            why = str(exc).split(": ", 1)[-1]   # drop load()'s own prefix
            raise self.fail(path + ("mesh",), why, rel) from None
        v = np.asarray(mesh.vertices, np.float64)
        return v, np.asarray(mesh.faces), _vertex_normals(v, mesh.faces)

    def objects(self, doc: dict, materials: list[Material]):
        """Each object as (name, vertices, faces, normals, material id), in world space."""
        index = {m.name: i for i, m in enumerate(materials)}
        items = doc.get("objects", [])
        if not isinstance(items, list):
            raise self.fail(("objects",), "expected a list of tables ([[objects]])", items)
        out = []
        for i, spec in enumerate(items):
            path = ("objects", i)
            spec = self.table(path, spec)
            if "mesh" in spec and "shape" in spec:
                raise self.fail(path, "both mesh and shape given; expected one of them")
            if "mesh" in spec:
                v, f, n = self.mesh_file(path, spec)
                default_name = os.path.splitext(os.path.basename(spec["mesh"]))[0]
            elif "shape" in spec:
                shape = self.string(path + ("shape",), spec["shape"])
                if shape not in SHAPES:
                    raise self.fail(path + ("shape",), "unknown shape; expected one of "
                                    f"{', '.join(SHAPES)}", shape)
                v, f, n = self.shape(path, spec, shape)
                default_name = shape
            else:
                raise self.fail(path, "neither mesh nor shape given; expected mesh = \"FILE\" "
                                f"or shape = one of {', '.join(SHAPES)}")
            name = self.string(path + ("name",), spec.get("name", default_name))
            mat = self.string(path + ("material",), spec.get("material", "default"))
            if mat not in index:
                raise self.fail(path + ("material",), "no such material; defined: "
                                f"{', '.join(index)}", mat)
            linear, offset = self.transform(path, spec)
            v, f, n = _apply(linear, offset, v, f, n)
            out.append((name, v, f, n, index[mat]))
        return out

    def lights(self, doc: dict, materials: list[Material]):
        """The lights, and each rect light's geometry as (name, vertices, faces, normals, id);
        appends the rect lights' emissive materials to materials."""
        items = doc.get("lights", [])
        if not isinstance(items, list):
            raise self.fail(("lights",), "expected a list of tables ([[lights]])", items)
        lights, geometry = [], []
        for i, spec in enumerate(items):
            path = ("lights", i)
            spec = self.table(path, spec)
            if "type" not in spec:
                raise self.fail(path, f"missing key \"type\"; expected one of "
                                f"{', '.join(LIGHT_TYPES)}")
            kind = self.string(path + ("type",), spec["type"])
            if kind not in LIGHT_TYPES:
                raise self.fail(path + ("type",), "unknown light type; expected one of "
                                f"{', '.join(LIGHT_TYPES)}", kind)
            common = ("type", "name", "color", "intensity")
            if kind == "point":
                self.keys(path, spec, common + ("position",), ("position", "intensity"))
            else:
                self.keys(path, spec, common + ("corner", "edge_u", "edge_v", "two_sided"),
                          ("corner", "edge_u", "edge_v", "intensity"))
            color = self.vector(path + ("color",), spec["color"], lo=0.0) if "color" in spec \
                else np.ones(3)
            power = color * self.number(path + ("intensity",), spec["intensity"], minimum=0.0)
            name = self.string(path + ("name",), spec.get("name", _path_str(path)))
            if kind == "point":
                lights.append(PointLight(self.vector(path + ("position",), spec["position"]),
                                         power))
                continue
            corner, u, v = self.parallelogram(path, spec)
            two_sided = self.boolean(path + ("two_sided",), spec.get("two_sided", False))
            materials.append(Material(name, "emissive", color, emission=power))
            light = RectLight(corner, u, v, power, two_sided, len(materials) - 1)
            lights.append(light)
            verts, faces, normals = _quad(corner, u, v)
            if two_sided:
                verts = np.concatenate([verts, verts])
                faces = np.concatenate([faces, faces[:, ::-1] + 4])
                normals = np.concatenate([normals, -normals])
            geometry.append((name, verts, faces, normals, light.material_id))
        return lights, geometry

    def scene(self, doc: Any, path: str | None) -> SceneDescription:
        doc = self.table((), doc)
        self.keys((), doc, ("camera", "materials", "objects", "lights"))
        materials = self.materials(doc)
        camera = self.camera(doc)
        parts = self.objects(doc, materials)
        lights, light_parts = self.lights(doc, materials)
        parts += light_parts
        if not parts:
            raise HitscanError(f"{self.name}: no objects and no rect lights: the scene has no "
                               "triangles; expected at least one [[objects]] entry")
        return _assemble(parts, materials, lights, camera, path, self.name)


_OBJECT_KEYS = ("name", "mesh", "shape", "material", "scale", "rotate", "translate", "matrix")
_SMOOTH_HINT = {"smooth": "smooth is a material property: put smooth = true in the object's "
                          "[materials.NAME] table"}


# ---------------------------------------------------------------- geometry


def _rotation(axis: np.ndarray, degrees: float) -> np.ndarray:
    """Right-handed rotation about axis (Rodrigues' formula)."""
    k = axis / np.linalg.norm(axis)
    a = math.radians(degrees)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * cross + (1 - math.cos(a)) * cross @ cross


def _quad(corner, u, v):
    """Two triangles (c, c+u, c+u+v), (c, c+u+v, c+v): both with normal cross(u, v)."""
    verts = np.array([corner, corner + u, corner + u + v, corner + v])
    n = np.cross(u, v)
    normals = np.tile(n / np.linalg.norm(n), (4, 1))
    return verts, np.array([[0, 1, 2], [0, 2, 3]]), normals


def _box(lo, hi):
    """Six quads with their own vertices (flat normals even when smooth), normals outwards."""
    d = hi - lo
    x, y, z = np.diag(d)
    faces = [(lo, z, y), (lo + x, y, z), (lo, x, z), (lo + y, z, x), (lo, y, x), (lo + z, x, y)]
    parts = [_quad(c, u, v) for c, u, v in faces]
    verts = np.concatenate([p[0] for p in parts])
    tris = np.concatenate([p[1] + 4 * i for i, p in enumerate(parts)])
    normals = np.concatenate([p[2] for p in parts])
    return verts, tris, normals


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit vertex normals: the sum of the unit normals of the faces around each vertex,
    weighted by the face's angle at that vertex (zero for vertices of no proper triangle).
    In numpy: trimesh's own sums take 18 s on the bunny where scipy is not installed."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    corners = v[f]                                          # (F, 3, 3)
    face_n = unit(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
    out = np.zeros_like(v)
    for k in range(3):
        a = unit(corners[:, (k + 1) % 3] - corners[:, k])
        b = unit(corners[:, (k + 2) % 3] - corners[:, k])
        angle = np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0))
        weighted = face_n * angle[:, None]
        for c in range(3):
            out[:, c] += np.bincount(f[:, k], weights=weighted[:, c], minlength=len(v))
    return unit(out)


def _apply(linear, offset, verts, faces, normals):
    """Transform positions (L p + t) and normals (L^-T n); a mirroring L also reverses the
    winding, so cross(v1 - v0, v2 - v0) stays on the side the normals point to."""
    verts = verts @ linear.T + offset
    normals = unit(normals @ np.linalg.inv(linear))
    if np.linalg.det(linear) < 0:
        faces = faces[:, ::-1]
    return verts, faces, normals


def _assemble(parts, materials, lights, camera, path, name) -> SceneDescription:
    verts, faces, normals, ids, objects = [], [], [], [], []
    v_count = f_count = 0
    for obj_name, v, f, n, mat in parts:
        verts.append(v)
        faces.append(np.asarray(f, np.int64) + v_count)
        normals.append(n)
        ids.append(np.full(len(f), mat, np.int32))
        objects.append((obj_name, f_count, len(f)))
        v_count += len(v)
        f_count += len(f)
    mesh = Mesh(np.concatenate(verts), np.concatenate(faces), _where=name)
    return SceneDescription(mesh, np.concatenate(ids), materials, np.concatenate(normals),
                            lights, camera, objects, path)


# ---------------------------------------------------------------- entry points


def parse_scene(text: str, *, fmt: str = "toml", base_dir: Any = ".", name: str = "<scene>",
                path: str | None = None) -> SceneDescription:
    """A scene from the text of a TOML or JSON scene file; mesh paths are relative to base_dir
    and name starts every error message."""
    if fmt not in SCENE_EXTENSIONS.values():
        raise HitscanError(f"parse_scene(): fmt = {fmt!r}; expected toml or json")
    if fmt == "toml":
        try:
            import tomllib
        except ModuleNotFoundError:  # Python < 3.11
            from .._optional import require

            tomllib = require("tomli", "TOML scene files on Python < 3.11")
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            msg = str(exc)
            m = re.search(r"\s*\(at line (\d+), column (\d+)\)$", msg)
            if m:
                msg = f"line {m.group(1)}, column {m.group(2)}: {msg[:m.start()]}"
            elif msg.endswith("(at end of document)"):
                msg = f"at the end: {msg[:-len('(at end of document)')].rstrip()}"
            raise HitscanError(f"{name}: {msg}") from None
    else:
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise HitscanError(f"{name}: line {exc.lineno}, column {exc.colno}: {exc.msg}"
                               ) from None
    return _Reader(name, text, fmt, os.fspath(base_dir)).scene(doc, path)


def scene_from_mesh(mesh: Any, name: str = "mesh", path: str | None = None) -> SceneDescription:
    """A one-object scene: the mesh with the default material, no lights, no camera."""
    if isinstance(mesh, Mesh):
        v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces)
        normals = _vertex_normals(v, f)
    else:  # trimesh.Trimesh: keep the normals it carries
        v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces)
        normals = unit(np.array(mesh.vertex_normals, dtype=np.float64))
    return _assemble([(name, v, f, normals, 0)], [DEFAULT_MATERIAL], [], None, path, name)


def load_scene(source: Any) -> SceneDescription:
    """A scene from a .toml or .json scene file, any mesh file trimesh reads (one object, default
    material), a bundled name (BUNDLED_SCENES, or "bunny"), a hitscan.Mesh or a trimesh.Trimesh.
    Bundled names win over files of the same name in the working directory, as in io.load."""
    if isinstance(source, SceneDescription):
        return source
    if isinstance(source, Mesh) or (hasattr(source, "vertices") and hasattr(source, "faces")):
        return scene_from_mesh(source)
    if isinstance(source, bytes):
        source = source.decode()
    if not isinstance(source, str) and not hasattr(source, "__fspath__"):
        raise HitscanError(f"load_scene(): source is a {type(source).__name__}; expected a path, "
                           "a bundled scene name, a hitscan.Mesh or a trimesh.Trimesh")
    source = os.fspath(source)
    file = BUNDLED_SCENES.get(source, source)
    fmt = SCENE_EXTENSIONS.get(os.path.splitext(file)[1].lower())
    if fmt is None:
        from ..io import DEFAULT_SCENE, load

        mesh = load(file)
        stem = os.path.splitext(os.path.basename(DEFAULT_SCENE if file == "bunny" else file))[0]
        return scene_from_mesh(mesh, stem, DEFAULT_SCENE if file == "bunny" else file)
    name = os.path.basename(file)
    try:
        with open(file, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise HitscanError(f"load_scene(): cannot read {file!r}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise HitscanError(f"{name}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    return parse_scene(text, fmt=fmt, base_dir=os.path.dirname(os.path.abspath(file)),
                       name=name, path=file)
