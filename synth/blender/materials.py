"""Materials (principled BSDF with anisotropy and coat, procedural table textures) and the
world (uniform light plus an optional studio HDRI)."""

from __future__ import annotations

import math
from pathlib import Path

from synth._bpy import import_bpy
from synth.blender.config import HDRI_MAP_RESOLUTION
from synth.scenes import (
    EnvironmentSpec,
    MaterialSpec,
    TextureSpec,
)


def studio_hdri_dir() -> Path:
    """The folder of the CC0 studio HDRIs that ship inside the bpy wheel."""
    bpy = import_bpy()
    found = bpy.utils.system_resource("DATAFILES", path="studiolights/world")
    if not found:
        raise FileNotFoundError("bpy has no datafiles/studiolights/world folder")
    return Path(found)


def hdri_path(name: str) -> Path:
    """The image file of ``EnvironmentSpec.hdri``: a studio HDRI's file name, or a path."""
    p = Path(name)
    if len(p.parts) == 1 and not p.is_absolute():
        folder = studio_hdri_dir()
        if (folder / name).is_file():
            return folder / name
        known = sorted(q.name for q in folder.glob("*.exr"))
        raise FileNotFoundError(f"HDRI {name!r} is not a bpy studio HDRI (known: {known})")
    if not p.is_file():
        raise FileNotFoundError(f"HDRI {name!r}: no such file")
    return p


def make_material(bpy, m: MaterialSpec, texture: TextureSpec):
    mat = bpy.data.materials.new(m.name)
    # New materials in bpy 5.0 come with a Principled BSDF node tree (use_nodes is deprecated).
    bsdf = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (*m.base_color, 1.0)
    bsdf.inputs["Metallic"].default_value = m.metallic
    bsdf.inputs["Roughness"].default_value = m.roughness
    # Only non-neutral values touch the node: anisotropy 0 / coat 0 is Blender's default BSDF.
    if m.anisotropy > 0:
        # The Tangent input stays unlinked: Cycles then uses a radial tangent about the
        # object's z (generated coordinates), which needs no UV map.
        bsdf.inputs["Anisotropic"].default_value = m.anisotropy
        bsdf.inputs["Anisotropic Rotation"].default_value = m.anisotropic_rotation
    if m.coat > 0:
        bsdf.inputs["Coat Weight"].default_value = m.coat
        bsdf.inputs["Coat Roughness"].default_value = m.coat_roughness
    if texture.kind != "none":
        color = _texture_color(mat.node_tree, texture, m.base_color)
        mat.node_tree.links.new(color, bsdf.inputs["Base Color"])
    return mat


def _socket(sockets, identifier: str):
    """A node socket by identifier (the Mix node has several sockets of each name)."""
    return next(s for s in sockets if s.identifier == identifier)


def _texture_color(tree, tex: TextureSpec, base_color):
    """Output socket of a colour mixing ``base_color`` and ``tex.color2`` by the pattern."""
    nodes, links = tree.nodes, tree.links
    coord = nodes.new("ShaderNodeTexCoord")  # Object: the table's own frame, metres
    turn = nodes.new("ShaderNodeMapping")
    turn.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(tex.rotation_deg))
    links.new(coord.outputs["Object"], turn.inputs["Vector"])
    scale = nodes.new("ShaderNodeMapping")  # p * scale + location, after the turn
    s = tex.scale
    links.new(turn.outputs["Vector"], scale.inputs["Vector"])
    # The seed moves the checker by a fraction of a period; z = 0.5 keeps the top face
    # (object z = 0) inside one layer of checker cells.
    frac = (tex.seed % 1.0, (tex.seed * 0.6180339887) % 1.0, 0.5)
    if tex.kind == "checker":
        scale.inputs["Scale"].default_value = (s, s, s)
        scale.inputs["Location"].default_value = frac
        pattern = nodes.new("ShaderNodeTexChecker")
        pattern.inputs["Scale"].default_value = 1.0
        factor = pattern.outputs["Factor"]
    elif tex.kind == "voronoi":
        scale.inputs["Scale"].default_value = (s, s, s)
        pattern = nodes.new("ShaderNodeTexVoronoi")
        pattern.voronoi_dimensions = "4D"
        pattern.inputs["W"].default_value = tex.seed
        pattern.inputs["Scale"].default_value = 1.0
        factor = pattern.outputs["Distance"]
    elif tex.kind in ("noise", "brushed"):
        # brushed: streaks along x, 40 times longer than wide.
        sx = s / 40.0 if tex.kind == "brushed" else s
        scale.inputs["Scale"].default_value = (sx, s, s)
        pattern = nodes.new("ShaderNodeTexNoise")
        pattern.noise_dimensions = "4D"
        pattern.inputs["W"].default_value = tex.seed
        pattern.inputs["Scale"].default_value = 1.0
        pattern.inputs["Detail"].default_value = 6.0 if tex.kind == "brushed" else 3.0
        stretch = nodes.new("ShaderNodeMapRange")  # noise clusters about 0.5: widen it
        stretch.clamp = True
        stretch.inputs["From Min"].default_value = 0.3
        stretch.inputs["From Max"].default_value = 0.7
        links.new(pattern.outputs["Factor"], stretch.inputs["Value"])
        factor = stretch.outputs["Result"]
    else:
        raise ValueError(f"unknown texture kind {tex.kind!r}")
    links.new(scale.outputs["Vector"], pattern.inputs["Vector"])
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.clamp_factor = True
    _socket(mix.inputs, "A_Color").default_value = (*base_color, 1.0)
    _socket(mix.inputs, "B_Color").default_value = (*tex.color2, 1.0)
    links.new(factor, _socket(mix.inputs, "Factor_Float"))
    return _socket(mix.outputs, "Result_Color")


def set_world(bpy, scene, ambient: float, env: EnvironmentSpec) -> None:
    world = bpy.data.worlds.new("world")
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = next(n for n in nodes if n.bl_idname == "ShaderNodeBackground")
    background.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    background.inputs["Strength"].default_value = ambient
    if env.hdri:
        output = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputWorld")
        coord = nodes.new("ShaderNodeTexCoord")  # Generated: the world direction
        turn = nodes.new("ShaderNodeMapping")
        # Looking the image up in directions turned by -a turns the HDRI by +a about z.
        turn.inputs["Rotation"].default_value = (0.0, 0.0, -math.radians(env.rotation_deg))
        image = nodes.new("ShaderNodeTexEnvironment")
        image.image = bpy.data.images.load(str(hdri_path(env.hdri)), check_existing=True)
        hdri = nodes.new("ShaderNodeBackground")
        hdri.inputs["Strength"].default_value = env.strength
        links.new(coord.outputs["Generated"], turn.inputs["Vector"])
        links.new(turn.outputs["Vector"], image.inputs["Vector"])
        links.new(image.outputs["Color"], hdri.inputs["Color"])
        # Blender's automatic importance map (1024 wide for these images) costs about 1-3 s
        # a render on 2 CPU cores; 512 gives the same image (mean within 0.3%) in ~0.05 s.
        world.cycles.sampling_method = "MANUAL"
        world.cycles.sample_map_resolution = HDRI_MAP_RESOLUTION
        if ambient > 0:
            add = nodes.new("ShaderNodeAddShader")
            links.new(background.outputs["Background"], add.inputs[0])
            links.new(hdri.outputs["Background"], add.inputs[1])
            links.new(add.outputs["Shader"], output.inputs["Surface"])
        else:
            links.new(hdri.outputs["Background"], output.inputs["Surface"])
    scene.world = world
