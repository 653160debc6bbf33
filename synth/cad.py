"""User CAD parts: STL, OBJ, PLY and GLB files with declared units, checked and cached.

A user's folder of CAD meshes joins the procedural families of :mod:`synth.parts`. Each file
is loaded with :func:`load_cad`: scaled to metres by its declared ``units_m`` (metres per file
unit: 0.001 for millimetres, 0.0254 for inches, 1 for metres), centred on its bounding box like
:func:`synth.parts.build_part`, and checked. A file that cannot be used is a :class:`CadError`
whose message names the file and the problem:

- unreadable file, or an extension other than ``.stl``, ``.obj``, ``.ply``, ``.glb``;
- empty: no faces;
- non-finite (NaN or infinite) vertex coordinates;
- degenerate: every face of zero area, or all vertices on one line or in one plane (no volume);
- absurd size: the largest extent in metres below 2 mm or above 2 m, which is almost always
  a wrong unit; the message says what was assumed and which ``units_m`` would fit.

Meshes that are not watertight are accepted (a renderer only needs the surface); the
``watertight`` flag is in ``mesh.metadata["cad"]`` and in :class:`CadInfo`.

Multi-object files (GLB and OBJ scenes) are flattened into one mesh with their node transforms.
After the first conversion the scaled, centred mesh is cached as a compressed ``.npz``
(``vertices`` float64, ``faces`` int64) in ``cache_dir`` (default ``$METALDEPTH_CACHE/cad``, or
``~/.cache/metaldepth/cad``), named by the file's SHA-256 and the units, so later loads skip
parsing; a changed file has a new hash and is converted again.

:func:`scan_cad_folder` loads every supported file of a folder, in sorted order, and returns the
good parts and a ``(path, message)`` list of the bad ones, so a batch can skip and report them.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import trimesh

from synth.scenes import MeshSpec

SUPPORTED_EXTENSIONS = (".glb", ".obj", ".ply", ".stl")
"""File types :func:`load_cad` reads (lower case; the match ignores case)."""

UNSUPPORTED_CAD_EXTENSIONS = (
    ".3mf", ".blend", ".dae", ".f3d", ".fbx", ".gltf", ".iges", ".igs", ".off", ".sldprt",
    ".step", ".stp", ".x_t",
)  # fmt: skip
"""CAD-like files a folder scan reports as unsupported rather than skipping silently
(``.gltf`` too: its buffers may live in other files, which the cache key would not see)."""

MIN_EXTENT_M = 0.002
"""Smallest accepted largest extent of a part, metres."""
MAX_EXTENT_M = 2.0
"""Largest accepted largest extent of a part, metres."""

UNIT_NAMES = {1.0: "m", 0.01: "cm", 0.001: "mm", 0.0254: "inch", 1e-6: "um"}
"""Common ``units_m`` values and their names, for messages and suggestions."""

CACHE_VERSION = 1
"""Bumped whenever the conversion changes, so that old cache entries are not reused."""

CACHE_ENV = "METALDEPTH_CACHE"
"""Environment variable naming the metaldepth cache root (CAD meshes go in its ``cad/``)."""


CAD_ROOT_ENV = "METALDEPTH_CAD_ROOT"
"""Environment variable: CAD roots (``os.pathsep``-separated) where the relative CAD paths of
a scene description are looked up first, e.g. on a machine the dataset was moved to."""

_SCANNED_ROOTS: list[Path] = []


class CadError(ValueError):
    """A CAD file that cannot be used as a part; the message names the file."""


def register_cad_root(folder: str | Path) -> None:
    """Make ``folder`` a CAD root of this process (:func:`scan_cad_folder` does it)."""
    folder = Path(folder).resolve()
    if folder not in _SCANNED_ROOTS:
        _SCANNED_ROOTS.append(folder)


def cad_roots() -> list[Path]:
    """Where relative CAD paths are looked up: ``$METALDEPTH_CAD_ROOT``'s folders, then the
    folders scanned in this process (the config's ``scene.parts.cad_folder``)."""
    env = [Path(p) for p in os.environ.get(CAD_ROOT_ENV, "").split(os.pathsep) if p]
    return [*env, *_SCANNED_ROOTS]


def resolve_cad_file(path: str, sha256: str = "") -> Path:
    """The file a scene description's CAD reference names: ``path`` relative to a CAD root
    (:func:`cad_roots`) whose bytes have ``sha256`` (when given). An absolute ``path`` (scene
    descriptions written before relative references) is taken as it is.

    Raises:
        CadError: no root holds the file, or the file there has other bytes.
    """
    if Path(path).is_absolute():
        return Path(path)
    roots = cad_roots()
    changed = []
    for root in roots:
        cand = root / path
        if cand.is_file():
            if not sha256 or _file_sha256(cand) == sha256:
                return cand
            changed.append(str(cand))
    where = ", ".join(map(str, roots)) or "none"
    if changed:
        raise CadError(
            f"{changed[0]}: CAD file {path} has changed since the scene was sampled (sha256 "
            f"{sha256[:12]}... expected); restore it or sample the scenes again"
        )
    raise CadError(
        f"{path}: CAD file not found under the CAD roots ({where}); set scene.parts.cad_folder "
        f"or {CAD_ROOT_ENV} to the folder that holds it"
    )


@dataclass(frozen=True)
class CadInfo:
    """What :func:`load_cad` found in a file.

    Attributes:
        path: the source file.
        units_m: metres per file unit, as declared.
        sha256: hex digest of the file's bytes.
        n_vertices: vertex count of the converted mesh.
        n_faces: face count of the converted mesh.
        extents: (x, y, z) size in metres after scaling.
        watertight: whether the mesh is a closed surface (open meshes are accepted).
        from_cache: True when the mesh came from the cache instead of parsing the file.
    """

    path: str
    units_m: float
    sha256: str
    n_vertices: int
    n_faces: int
    extents: tuple[float, float, float]
    watertight: bool
    from_cache: bool


@dataclass(frozen=True, eq=False)
class CadPart:
    """A checked user CAD part: its mesh (metres, centred) and what was found loading it."""

    path: Path
    units_m: float
    mesh: trimesh.Trimesh = field(repr=False)
    info: CadInfo

    def mesh_spec(self, root: Path) -> MeshSpec:
        """The scene description's reference to this part: its path relative to the CAD root
        ``root`` (the folder it was scanned in) and the SHA-256 of its bytes."""
        rel = Path(self.path).resolve().relative_to(Path(root).resolve()).as_posix()
        params = {"units_m": float(self.units_m)}
        return MeshSpec(kind="cad", params=params, path=rel, sha256=self.info.sha256)


class CadScan(NamedTuple):
    """The result of :func:`scan_cad_folder`: the good parts and the bad files."""

    parts: list[CadPart]
    errors: list[tuple[Path, str]]
    root: Path = Path(".")
    """The scanned folder: the CAD root the mesh specs' paths are relative to."""

    def mesh_specs(self) -> list[MeshSpec]:
        return [p.mesh_spec(self.root) for p in self.parts]

    def report(self) -> str:
        """One line per bad file (empty when every file was good)."""
        return "\n".join(msg for _path, msg in self.errors)


def default_cache_dir() -> Path:
    """``$METALDEPTH_CACHE/cad``, or ``~/.cache/metaldepth/cad``."""
    root = os.environ.get(CACHE_ENV)
    base = Path(root) if root else Path.home() / ".cache" / "metaldepth"
    return base / "cad"


def unit_name(units_m: float) -> str:
    """``"mm"`` for 0.001 and the like; ``"<x> m"`` for others."""
    for value, name in UNIT_NAMES.items():
        if np.isclose(units_m, value, rtol=1e-9, atol=0.0):
            return name
    return f"{units_m:g} m"


def _suggest_units(extent_units: float) -> str:
    """The common units that make a largest extent of ``extent_units`` file units plausible."""
    fits = []
    for value, name in UNIT_NAMES.items():
        size = extent_units * value
        if MIN_EXTENT_M <= size <= MAX_EXTENT_M:
            fits.append((abs(np.log(size / 0.1)), value, name, size))
    if not fits:
        return "no common unit (m, cm, mm, inch, um) gives a plausible size"
    fits.sort()
    return "; ".join(
        f"in {name} (units_m={value:g}) it would be {size:.3g} m" for _, value, name, size in fits
    )


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _cache_file(cache_dir: Path, sha256: str, units_m: float) -> Path:
    return cache_dir / f"{sha256}_u{units_m!r}_v{CACHE_VERSION}.npz"


def _read_cache(path: Path) -> tuple[np.ndarray, np.ndarray, bool] | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            vertices = np.asarray(z["vertices"], dtype=np.float64)
            faces = np.asarray(z["faces"], dtype=np.int64)
            watertight = bool(z["watertight"])
    except (OSError, KeyError, ValueError, EOFError):
        return None  # missing or corrupt: convert again
    ok = (
        vertices.ndim == 2
        and vertices.shape[1] == 3
        and faces.ndim == 2
        and faces.shape[1] == 3
        and len(faces) > 0
        and faces.min() >= 0
        and faces.max() < len(vertices)
    )
    return (vertices, faces, watertight) if ok else None


def _write_cache(path: Path, mesh: trimesh.Trimesh, watertight: bool) -> None:
    """Write atomically (a temporary name, then rename) so parallel workers never see half."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    with tmp.open("wb") as f:
        np.savez_compressed(
            f,
            vertices=np.asarray(mesh.vertices, dtype=np.float64),
            faces=np.asarray(mesh.faces, dtype=np.int64),
            watertight=np.bool_(watertight),
        )
    tmp.replace(path)


def _parse(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of every mesh in the file, node transforms applied, unprocessed."""
    try:
        loaded = trimesh.load(
            str(path), file_type=path.suffix.lower().lstrip("."), force="mesh", process=False
        )
    except Exception as err:  # trimesh's loaders raise anything from ValueError to IndexError
        raise CadError(f"{path}: cannot read the file: {type(err).__name__}: {err}") from err
    if isinstance(loaded, trimesh.Scene):  # force="mesh" flattens scenes; older trimesh may not
        loaded = loaded.to_mesh() if loaded.geometry else trimesh.Trimesh()
    if not isinstance(loaded, trimesh.Trimesh):
        raise CadError(f"{path}: no triangle mesh in the file (found {type(loaded).__name__})")
    vertices = np.asarray(loaded.vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(loaded.faces, dtype=np.int64).reshape(-1, 3)
    return vertices, faces


def _convert(path: Path, units_m: float) -> tuple[trimesh.Trimesh, bool]:
    """Parse, check, scale and centre; the mesh and whether it is watertight."""
    vertices, faces = _parse(path)
    if len(faces) == 0 or len(vertices) == 0:
        raise CadError(f"{path}: empty mesh (no faces)")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise CadError(f"{path}: faces refer to vertices that do not exist")
    used = np.unique(faces)
    bad = ~np.isfinite(vertices[used]).all(axis=1)
    if bad.any():
        raise CadError(
            f"{path}: {int(bad.sum())} of {len(used)} vertices have non-finite (NaN or "
            "infinite) coordinates"
        )
    mesh = trimesh.Trimesh(vertices=vertices * units_m, faces=faces, process=False)
    mesh.remove_unreferenced_vertices()
    mesh.merge_vertices()

    extents = mesh.extents
    largest = float(extents.max())
    if largest <= 0:
        raise CadError(f"{path}: degenerate mesh: all vertices are one point")
    centred = mesh.vertices - mesh.vertices.mean(axis=0)
    sv = np.linalg.svd(centred / largest, compute_uv=False)
    if sv[1] < 1e-9 * sv[0]:
        raise CadError(f"{path}: degenerate mesh: all vertices lie on one line")
    if sv[2] < 1e-9 * sv[0]:
        raise CadError(f"{path}: degenerate mesh: all vertices lie in one plane (no volume)")
    keep = mesh.area_faces > (largest * 1e-9) ** 2
    if not keep.any():
        raise CadError(f"{path}: degenerate mesh: all {len(mesh.faces)} faces have zero area")
    if not keep.all():
        mesh.update_faces(keep)
        mesh.remove_unreferenced_vertices()

    if not MIN_EXTENT_M <= largest <= MAX_EXTENT_M:
        extent_units = largest / units_m
        raise CadError(
            f"{path}: absurd size: largest extent {extent_units:.4g} file units = "
            f"{largest:.4g} m with units_m={units_m:g} ({unit_name(units_m)} assumed); a part "
            f"should be {MIN_EXTENT_M:g} m to {MAX_EXTENT_M:g} m. Check the declared units: "
            f"{_suggest_units(extent_units)}"
        )

    watertight = bool(mesh.is_watertight)
    if watertight and mesh.volume < 0:
        mesh.invert()  # inside out: faces wound the wrong way round
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh, watertight


def load_cad_part(
    path: str | Path, units_m: float, cache_dir: Path | None = None, use_cache: bool = True
) -> CadPart:
    """Load, check, scale and centre one CAD file (see the module doc); the part and its info.

    Args:
        path: an ``.stl``, ``.obj``, ``.ply`` or ``.glb`` file.
        units_m: metres per file unit (0.001 for millimetres).
        cache_dir: where converted meshes are kept; None = :func:`default_cache_dir`.
        use_cache: False neither reads nor writes the cache.

    Raises:
        CadError: the file cannot be used; the message names it and says why.
    """
    path = Path(path)
    units_m = float(units_m)
    if not np.isfinite(units_m) or units_m <= 0:
        raise CadError(f"{path}: units_m must be a positive number of metres, got {units_m!r}")
    if path.suffix.lower() not in SUPPORTED_EXTENSIONS:
        raise CadError(
            f"{path}: unsupported file type {path.suffix or '(none)'!r} "
            f"(supported: {', '.join(SUPPORTED_EXTENSIONS)})"
        )
    if not path.is_file():
        raise CadError(f"{path}: no such file")
    try:
        if path.stat().st_size == 0:
            raise CadError(f"{path}: empty file (0 bytes)")
        sha = _file_sha256(path)
    except OSError as err:
        raise CadError(f"{path}: cannot read the file: {err}") from err

    cache_path = None
    if use_cache:
        cache_path = _cache_file(
            Path(cache_dir) if cache_dir else default_cache_dir(), sha, units_m
        )
        cached = _read_cache(cache_path) if cache_path.is_file() else None
        if cached is not None:
            vertices, faces, watertight = cached
            mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
            return _part(path, units_m, sha, mesh, watertight, from_cache=True)

    mesh, watertight = _convert(path, units_m)
    if cache_path is not None:
        try:
            _write_cache(cache_path, mesh, watertight)
        except OSError:
            pass  # a read-only cache costs time, not correctness
    return _part(path, units_m, sha, mesh, watertight, from_cache=False)


def _part(path, units_m, sha, mesh, watertight, from_cache) -> CadPart:
    info = CadInfo(
        path=str(path),
        units_m=units_m,
        sha256=sha,
        n_vertices=len(mesh.vertices),
        n_faces=len(mesh.faces),
        extents=tuple(float(x) for x in mesh.extents),
        watertight=watertight,
        from_cache=from_cache,
    )
    mesh.metadata["cad"] = dict(vars(info))
    return CadPart(path=path, units_m=units_m, mesh=mesh, info=info)


def load_cad(
    path: str | Path, units_m: float, cache_dir: Path | None = None, use_cache: bool = True
) -> trimesh.Trimesh:
    """The checked mesh of one CAD file, metres, centred on its bounding box.

    ``mesh.metadata["cad"]`` holds the :class:`CadInfo` fields (``watertight``, ``from_cache``,
    ...). See :func:`load_cad_part` for the arguments; raises :class:`CadError`.
    """
    return load_cad_part(path, units_m, cache_dir, use_cache).mesh


def scan_cad_folder(
    folder: str | Path,
    units_m: float,
    cache_dir: Path | None = None,
    recursive: bool = False,
    use_cache: bool = True,
) -> CadScan:
    """Load every supported CAD file of ``folder`` (sorted by path): good parts and bad files.

    Files with a known but unsupported CAD extension (STEP, IGES, FBX, glTF, ...) are reported
    as bad; other files (textures, ``.mtl``, notes) are ignored. A bad file never stops the
    scan: it is listed in ``errors`` as ``(path, message)``.

    Raises:
        CadError: ``folder`` is not a folder.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise CadError(f"{folder}: CAD folder not found")
    files = folder.rglob("*") if recursive else folder.iterdir()
    parts: list[CadPart] = []
    errors: list[tuple[Path, str]] = []
    for path in sorted(p for p in files if p.is_file()):
        ext = path.suffix.lower()
        if ext in UNSUPPORTED_CAD_EXTENSIONS:
            errors.append(
                (path, f"{path}: unsupported file type {ext!r}: export it as STL, OBJ, PLY or GLB")
            )
        elif ext in SUPPORTED_EXTENSIONS:
            try:
                parts.append(load_cad_part(path, units_m, cache_dir, use_cache))
            except CadError as err:
                errors.append((path, str(err)))
    register_cad_root(folder)
    return CadScan(parts=parts, errors=errors, root=folder)
