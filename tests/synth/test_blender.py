"""The Blender backend against analytic geometry: real bpy, Cycles on the CPU, tiny images."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.ndimage import binary_erosion

from realdata.camera import Intrinsics, look_at, pixel_rays
from synth.blender import BlenderConfig, camera_params, hdri_path, render_scene, studio_hdri_dir
from synth.lighting import STUDIO_HDRIS, LightingConfig, at_level
from synth.scenes import (
    EnvironmentSpec,
    LightSpec,
    MaterialSpec,
    MeshSpec,
    ObjectSpec,
    SceneSpec,
    TableSpec,
    TextureSpec,
    ViewSpec,
    matrix4,
)

pytestmark = pytest.mark.blender

CFG = BlenderConfig(samples=4)
PAINT = MaterialSpec("painted", 1, (0.5, 0.5, 0.5), 0.0, 0.6)
STEEL = MaterialSpec("steel", 2, (0.8, 0.8, 0.8), 1.0, 0.3)
# Square pixels, principal point at the exact image centre.
CENTRED = Intrinsics(fx=70.0, fy=70.0, cx=47.5, cy=35.5, width=96, height=72)
# fx != fy and an off-centre principal point: exercises Blender's shift and pixel aspect.
SKEWED = Intrinsics(fx=64.0, fy=69.0, cx=40.2, cy=38.7, width=96, height=72)
# For the renders that only look at colours: 64x48.
TINY = Intrinsics(fx=50.0, fy=50.0, cx=31.5, cy=23.5, width=64, height=48)
BOX_SIZE = (0.2, 0.15, 0.05)
BOX_ID = 5


def _scene(objects=(), views=(), table_size=(4.0, 4.0)) -> SceneSpec:
    return SceneSpec(
        scene_id="scene_test",
        seed=0,
        index=0,
        objects=tuple(objects),
        table=TableSpec(size=table_size, thickness=0.03, material=PAINT),
        lights=(LightSpec(position=(0.3, -0.2, 1.0), target=(0, 0, 0), power=8.0, size=0.3),),
        ambient=0.1,
        views=tuple(views),
    )


def _box_pose(yaw_deg: float, xy: tuple[float, float]) -> np.ndarray:
    a = np.radians(yaw_deg)
    T = np.eye(4)
    T[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    T[:3, 3] = (xy[0], xy[1], BOX_SIZE[2] / 2)
    return T


def _box(T_world_obj: np.ndarray, material: MaterialSpec) -> ObjectSpec:
    sx, sy, sz = BOX_SIZE
    mesh = MeshSpec("box", {"size_x": sx, "size_y": sy, "size_z": sz})
    return ObjectSpec(BOX_ID, mesh, matrix4(T_world_obj), material)


def _rays_world(intr: Intrinsics, T_world_cam: np.ndarray) -> np.ndarray:
    """(H, W, 3) world directions of the pixel-centre rays, scaled so that camera z = 1."""
    return pixel_rays(intr) @ T_world_cam[:3, :3].T


def _plane_depth(intr: Intrinsics, T_world_cam: np.ndarray, height: float) -> np.ndarray:
    """(H, W) z-depth of the plane z = height along each pixel-centre ray (inf if missed)."""
    d = _rays_world(intr, T_world_cam)
    with np.errstate(divide="ignore"):
        z = (height - T_world_cam[2, 3]) / d[..., 2]
    return np.where(z > 0, z, np.inf)


def _angle_deg(n: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(n @ ref, -1.0, 1.0)))


def _table_normal_cam(T_world_cam: np.ndarray) -> np.ndarray:
    return T_world_cam[:3, :3].T @ np.array([0.0, 0.0, 1.0])


def test_camera_params_centred_principal_point_has_no_shift():
    p = camera_params(CENTRED)
    assert p["shift_x"] == 0 and p["shift_y"] == 0
    assert p["pixel_aspect_x"] == p["pixel_aspect_y"] == 1
    assert p["lens"] == pytest.approx(70.0 * p["sensor_width"] / 96)


def test_table_plane_depth_and_normals(tmp_path):
    down = look_at((0.02, -0.01, 0.8), (0.02, -0.01, 0.0), up=(0, 1, 0))
    tilted = look_at((0.35, -0.25, 0.5), (0.0, 0.05, 0.0))
    spec = _scene(
        views=[
            ViewSpec("down", CENTRED, matrix4(down)),
            ViewSpec("tilted", SKEWED, matrix4(tilted)),
        ]
    )
    out = render_scene(spec, CFG, tmp_path)
    assert set(out) == {"down", "tilted"}
    assert {p.name for p in tmp_path.iterdir()} == {"down.exr", "tilted.exr"}
    for name, intr, T in [("down", CENTRED, down), ("tilted", SKEWED, tilted)]:
        p = out[name]
        expected = _plane_depth(intr, T, 0.0)
        assert np.all(np.isfinite(expected)), "the table must fill the view"
        assert p.depth.dtype == np.float32 and p.depth.shape == (intr.height, intr.width)
        assert np.abs(p.depth - expected).max() < 1e-3, name
        assert p.normals.dtype == np.float32 and p.normals.shape == (intr.height, intr.width, 3)
        assert _angle_deg(p.normals, _table_normal_cam(T)).max() < 2.0, name
        assert p.instance.dtype == np.uint16 and not p.instance.any()
    # The tilted view's depth varies across the image: the pose and intrinsics were used.
    assert np.ptp(out["tilted"].depth) > 0.2


def test_box_on_table(tmp_path):
    T_box = _box_pose(20.0, (0.03, -0.02))
    box = _box(T_box, STEEL)
    # Over the box top, so no side face is in view; the box covers part of the image.
    T = look_at((0.05, 0.0, 0.35), (0.05, 0.0, 0.0), up=(0, 1, 0))
    p = render_scene(_scene([box], [ViewSpec("v", SKEWED, matrix4(T))]), CFG, tmp_path)["v"]

    top = BOX_SIZE[2]
    z_top = _plane_depth(SKEWED, T, top)
    hit = T[:3, 3] + _rays_world(SKEWED, T) * z_top[..., None]
    local = (hit - T_box[:3, 3]) @ T_box[:3, :3]  # in the box frame
    margin = np.min(
        [BOX_SIZE[0] / 2 - np.abs(local[..., 0]), BOX_SIZE[1] / 2 - np.abs(local[..., 1])], 0
    )
    on_top = margin > 0
    assert 0.1 < on_top.mean() < 0.7
    expected = np.where(on_top, z_top, _plane_depth(SKEWED, T, 0.0))

    # Depth and instance ids are of the ray through each pixel centre, never blended: exact
    # everywhere but within 1/50 pixel of the box's outline.
    clear = np.abs(margin) > 0.02 * z_top / SKEWED.fx
    assert np.abs(p.depth - expected)[clear].max() < 1e-3
    assert np.array_equal(p.instance[clear], np.where(on_top, BOX_ID, 0)[clear])

    inner_top = binary_erosion(on_top, iterations=2)
    inner_table = binary_erosion(~on_top, iterations=2)
    assert inner_top.sum() > 100
    assert np.abs(p.depth - expected)[inner_top].max() < 1e-3
    n_top = T[:3, :3].T @ T_box[:3, 2]
    assert _angle_deg(p.normals[inner_top], n_top).max() < 2.0
    assert _angle_deg(p.normals[inner_table], _table_normal_cam(T)).max() < 2.0
    assert np.all(p.instance[inner_top] == BOX_ID) and np.all(p.instance[inner_table] == 0)


def test_small_filter_gives_centre_normals_at_edges(tmp_path):
    T_box = _box_pose(0.0, (0.0, 0.0))
    box = _box(T_box, PAINT)
    # Tilted so that the box's side faces are in view next to table pixels.
    T = look_at((0.3, -0.25, 0.3), (0.0, 0.0, 0.0))
    cfg = BlenderConfig(samples=4, filter_width=0.01)
    p = render_scene(_scene([box], [ViewSpec("v", CENTRED, matrix4(T))]), cfg, tmp_path)["v"]
    table = p.instance == 0
    assert 0.2 < table.mean() < 0.95
    assert np.abs(p.depth - _plane_depth(CENTRED, T, 0.0))[table].max() < 1e-3
    assert _angle_deg(p.normals[table], _table_normal_cam(T)).max() < 2.0
    # Each box pixel has one of the six face normals of the box, not a blend of two.
    faces = np.concatenate([T_box[:3, :3], -T_box[:3, :3]], 1).T @ T[:3, :3]
    box_px = p.normals[~table]
    assert np.all(np.degrees(np.arccos(np.clip(box_px @ faces.T, -1, 1))).min(1) < 2.0)


def test_rgb_normals_orientation_and_repeat_calls(tmp_path):
    T = look_at((0.05, 0.0, 0.35), (0.05, 0.0, 0.0), up=(0, 1, 0))
    box = _box(_box_pose(0.0, (0.0, 0.0)), STEEL)
    first = render_scene(_scene([box], [ViewSpec("v", CENTRED, matrix4(T))]), CFG, tmp_path / "a")
    p = first["v"]
    assert p.rgb.dtype == np.uint8 and p.rgb.shape == (CENTRED.height, CENTRED.width, 3)
    assert p.rgb.std() > 5, "lights make a non-uniform image"
    assert (p.instance == BOX_ID).any()
    # Unit normals facing the camera.
    assert np.allclose(np.linalg.norm(p.normals, axis=-1), 1.0, atol=1e-4)
    assert np.all(np.einsum("hwc,hwc->hw", p.normals, pixel_rays(CENTRED)) < 0)

    # A second call in the same process starts from an empty scene: the box is gone.
    second = render_scene(_scene([], [ViewSpec("v", CENTRED, matrix4(T))]), CFG, tmp_path / "b")
    assert not second["v"].instance.any()
    assert np.abs(second["v"].depth - 0.35).max() < 1e-3


def test_no_surface_gives_zeros(tmp_path):
    # A small table seen from close by: the view looks past its edge at the background.
    T = look_at((0.0, -0.3, 0.3), (0.0, 0.0, 0.0))
    p = render_scene(
        _scene(views=[ViewSpec("v", CENTRED, matrix4(T))], table_size=(0.3, 0.3)), CFG, tmp_path
    )["v"]
    sky = p.depth == 0
    assert 0.05 < sky.mean() < 0.9
    assert not p.normals[sky].any() and not p.instance[sky].any()
    assert np.all(p.depth[~sky] > 0.05)


def test_bad_device_is_refused(tmp_path):
    with pytest.raises(ValueError, match="CPU' or 'GPU"):
        render_scene(_scene(), BlenderConfig(device="TPU"), tmp_path)


def _view(eye, target=(0.0, 0.0, 0.0), up=None) -> ViewSpec:
    T = look_at(eye, target) if up is None else look_at(eye, target, up=up)
    return ViewSpec("v", TINY, matrix4(T))


def _render(spec: SceneSpec, tmp_path, name: str):
    return render_scene(spec, CFG, tmp_path / name)["v"]


def test_studio_hdris_ship_with_bpy():
    folder = studio_hdri_dir()
    assert all((folder / name).is_file() for name in STUDIO_HDRIS)
    assert hdri_path("studio.exr") == folder / "studio.exr"
    with pytest.raises(FileNotFoundError, match="studio.exr"):
        hdri_path("nowhere.exr")


def test_hdri_world_lights_the_scene(tmp_path):
    dark_room = dataclasses.replace(
        _scene(views=[_view((0.2, -0.3, 0.4))], table_size=(0.6, 0.6)), lights=(), ambient=0.0
    )
    black = _render(dark_room, tmp_path, "black")
    assert black.rgb.max() <= 2
    lit = dataclasses.replace(dark_room, environment=EnvironmentSpec("studio.exr", 0.6, 0.0))
    a = _render(lit, tmp_path, "hdri")
    table = a.instance == 0
    assert a.rgb[a.depth > 0].mean() > 20  # the table is lit
    assert a.rgb[a.depth == 0].mean() > 5  # the HDRI is seen past the table's edge
    assert np.array_equal(a.depth > 0, black.depth > 0) and table.all()


def test_hdri_rotation_turns_the_world_counterclockwise_about_z(tmp_path):
    """Turned by +90 degrees, what was seen towards +x is seen towards +y."""
    wide = Intrinsics(fx=30.0, fy=30.0, cx=31.5, cy=23.5, width=64, height=48)

    def horizon(direction, rotation_deg):
        T = look_at((0, 0, 1.0), (*direction, 1.0), up=(0, 0, 1))
        spec = dataclasses.replace(
            _scene(views=[ViewSpec("v", wide, matrix4(T))], table_size=(0.01, 0.01)),
            lights=(),
            ambient=0.0,
            environment=EnvironmentSpec("sunset.exr", 0.5, rotation_deg),
        )
        return _render(spec, tmp_path, f"{direction}_{rotation_deg}").rgb.astype(int)

    x = horizon((1, 0), 0.0)
    assert x.mean() > 10
    assert np.abs(horizon((0, 1), 90.0) - x).mean() < 1
    assert np.abs(horizon((0, 1), 0.0) - x).mean() > 10


def test_dark_level_is_darker_than_bright(tmp_path):
    spec = _scene([_box(_box_pose(10.0, (0.0, 0.0)), STEEL)], [_view((0.25, -0.35, 0.45))])
    bright = _render(spec, tmp_path, "bright")
    dark = _render(at_level(spec, LightingConfig(), "dark"), tmp_path, "dark")
    assert bright.rgb.mean() > 20
    assert dark.rgb.mean() < 0.7 * bright.rgb.mean()
    assert np.array_equal(dark.instance, bright.instance)


def test_textured_table_is_not_uniform(tmp_path):
    view = _view((0.0, 0.0, 0.6), up=(0, 1, 0))
    plain = _render(_scene(views=[view]), tmp_path, "plain")
    checker = TextureSpec("checker", 10.0, (0.05, 0.1, 0.5), 0.3, 20.0)
    spec = _scene(views=[view])
    spec = dataclasses.replace(spec, table=dataclasses.replace(spec.table, texture=checker))
    textured = _render(spec, tmp_path, "textured")
    assert textured.rgb.std() > 2 * plain.rgb.std()
    # Only the colour changes: blue squares in a grey table, the geometry is the same.
    assert np.abs(plain.rgb[..., 2].astype(int) - plain.rgb[..., 0]).max() < 12
    blue = textured.rgb[..., 2].astype(int) - textured.rgb[..., 0]
    assert 0.2 < (blue > 30).mean() < 0.8
    assert np.array_equal(textured.depth, plain.depth) and not textured.instance.any()


def test_anisotropic_and_coated_materials_render(tmp_path):
    mesh = MeshSpec("washer", {"outer_d": 0.1, "inner_d": 0.03, "thickness": 0.005})
    view = _view((0.0, -0.07, 0.15))
    light = LightSpec((0.05, 0.1, 0.5), (0, 0, 0), 1.0, 0.1)

    def washer(m: MaterialSpec) -> SceneSpec:
        spec = _scene([ObjectSpec(1, mesh, matrix4(np.eye(4)), m)], [view])
        return dataclasses.replace(spec, lights=(light,))

    steel = MaterialSpec("steel", 1, (0.6, 0.6, 0.6), 1.0, 0.3)
    brushed = dataclasses.replace(steel, anisotropy=0.9, anisotropic_rotation=0.25)
    paint = MaterialSpec("painted", 6, (0.05, 0.05, 0.05), 0.0, 0.7)
    coated = dataclasses.replace(paint, coat=1.0, coat_roughness=0.05)
    for name, (plain, changed) in {"aniso": (steel, brushed), "coat": (paint, coated)}.items():
        a = _render(washer(plain), tmp_path, f"{name}_plain")
        b = _render(washer(changed), tmp_path, name)
        part = a.instance == 1
        assert part.mean() > 0.1 and np.array_equal(a.instance, b.instance)
        assert 5 < b.rgb[part].mean() < 250, name
        diff = np.abs(b.rgb[part].astype(int) - a.rgb[part])
        assert diff.mean() > 3, name


def test_backdrop_floor_and_wall_render_as_the_ray_caster_sees_them(tmp_path):
    """The room's boxes (``SceneSpec.backdrop``) are built by Blender as by the Mitsuba/ray-cast
    path: the same depth behind a small table, all labelled 0 (not a part)."""
    from synth.ir_render import raycast_passes
    from synth.scenes import BoxSpec

    T = look_at((-0.6, -0.5, 0.6), (0.4, 0.3, -0.3))
    spec = dataclasses.replace(
        _scene(views=[ViewSpec("v", CENTRED, matrix4(T))], table_size=(0.4, 0.4)),
        backdrop=(
            BoxSpec((4.0, 4.0, 0.02), (0.0, 0.0, -0.61)),  # floor top at z = -0.6
            BoxSpec((0.02, 4.0, 3.0), (1.01, 0.0, 0.5)),  # wall face at x = 1.0
        ),
    )
    p = render_scene(spec, CFG, tmp_path)["v"]
    depth, _, instance = raycast_passes(spec, T, CENTRED)
    assert (p.depth > 0).mean() > 0.9 and p.depth.max() > 1.2  # mostly floor and wall
    close = np.abs(p.depth - depth) < 2e-3  # holes (0) agree too
    assert close.mean() > 0.97  # all but the edge pixels
    assert not p.instance.any() and not instance.any()
    # without the backdrop the same view sees mostly nothing
    bare = render_scene(dataclasses.replace(spec, backdrop=()), CFG, tmp_path / "bare")["v"]
    assert (bare.depth > 0).mean() < 0.6
