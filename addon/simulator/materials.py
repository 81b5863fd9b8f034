"""Procedural site materials for Cycles, with the texture SfM and stereo matching need.

Everything is built from shader nodes that Blender 3.4 and 5.0 both have; sockets are looked up
by position or by either version's name, since 5.0 renamed some (``Fac`` became ``Factor``).
Texture coordinates are the object's, which for Workface's meshes (built in world coordinates
with the object at the origin) are world metres, so patterns have real sizes:

- ``brick_wall`` / ``cmu_wall``: running bond (brick 203 x 68 mm, CMU 406 x 203 mm modules) with
  per-unit colour variation, surface noise, and mortar joints bumped in so they look recessed;
- ``brick_unit`` / ``cmu_unit``: one unit per object (the sample models lay single units), its
  colour varied per object, with noise and, for CMU, aggregate speckle;
- ``concrete``, ``gravel`` (the ground), and the props' ``wood``, ``metal``, ``plastic``, ``cloth``.
"""

import bpy


def site_material(name: str):
    """The ``bpy.types.Material`` called ``workface_<name>``, created on first use."""
    full_name = f"workface_{name}"
    existing = bpy.data.materials.get(full_name)
    if existing is not None:
        return existing
    if name not in _BUILDERS:
        raise KeyError(f"unknown site material {name!r}")
    material = bpy.data.materials.new(full_name)
    if material.node_tree is None:  # Blender < 5 creates materials without nodes
        material.use_nodes = True
    tree = material.node_tree
    bsdf = next(node for node in tree.nodes if node.bl_idname == "ShaderNodeBsdfPrincipled")
    _BUILDERS[name](_Graph(tree), bsdf)
    return material


class _Graph:
    """Small helpers over a material's node tree."""

    def __init__(self, tree):
        self.tree = tree
        self._coordinates = None

    def node(self, kind: str, **settings):
        node = self.tree.nodes.new(kind)
        for key, value in settings.items():
            setattr(node, key, value)
        return node

    def link(self, output, node, input_name_or_index):
        self.tree.links.new(output, _socket(node.inputs, input_name_or_index))

    def set(self, node, input_name_or_index, value):
        _socket(node.inputs, input_name_or_index).default_value = value

    def coordinates(self):
        """The Object texture coordinate output (world metres for Workface meshes)."""
        if self._coordinates is None:
            self._coordinates = self.node("ShaderNodeTexCoord").outputs["Object"]
        return self._coordinates

    def noise(self, scale: float, detail: float = 4.0, vector=None):
        node = self.node("ShaderNodeTexNoise")
        self.link(vector if vector is not None else self.coordinates(), node, "Vector")
        self.set(node, "Scale", scale)
        self.set(node, "Detail", detail)
        return node.outputs[0]

    def voronoi(self, scale: float, output: int = 0):
        node = self.node("ShaderNodeTexVoronoi")
        self.link(self.coordinates(), node, "Vector")
        self.set(node, "Scale", scale)
        return node.outputs[output]

    def ramp(self, factor, stops: list[tuple[float, tuple[float, float, float]]]):
        node = self.node("ShaderNodeValToRGB")
        self.link(factor, node, 0)
        elements = node.color_ramp.elements
        while len(elements) < len(stops):
            elements.new(0.5)
        for element, (position, color) in zip(elements, stops):
            element.position = position
            element.color = (*color, 1.0)
        return node.outputs[0]

    def mix(self, blend_type: str, color1, color2, factor: float = 1.0):
        node = self.node("ShaderNodeMixRGB", blend_type=blend_type)
        self.set(node, 0, factor)
        self.link(color1, node, 1)
        self.link(color2, node, 2)
        return node.outputs[0]

    def math(self, operation: str, a, b):
        node = self.node("ShaderNodeMath", operation=operation)
        for index, value in enumerate((a, b)):
            if isinstance(value, (int, float)):
                node.inputs[index].default_value = value
            else:
                self.link(value, node, index)
        return node.outputs[0]

    def bump(self, height, strength: float, distance: float):
        node = self.node("ShaderNodeBump")
        self.set(node, "Strength", strength)
        self.set(node, "Distance", distance)
        self.link(height, node, "Height")
        return node.outputs[0]

    def finish(self, bsdf, color, roughness: float, normal=None, metallic: float = 0.0):
        self.link(color, bsdf, "Base Color")
        self.set(bsdf, "Roughness", roughness)
        self.set(bsdf, "Metallic", metallic)
        if normal is not None:
            self.link(normal, bsdf, "Normal")


def _socket(sockets, name_or_index):
    if isinstance(name_or_index, int):
        return sockets[name_or_index]
    aliases = {"Fac": ("Fac", "Factor"), "Factor": ("Factor", "Fac")}.get(name_or_index, (name_or_index,))
    for alias in aliases:
        if alias in sockets:
            return sockets[alias]
    raise KeyError(f"no socket {name_or_index!r} in {[s.name for s in sockets]}")


def _running_bond(graph: _Graph, bsdf, unit_width: float, row_height: float, colors, mortar_color) -> None:
    # Walls run along x or y: u = x + y follows either, v = z goes up the wall.
    separate = graph.node("ShaderNodeSeparateXYZ")
    graph.link(graph.coordinates(), separate, 0)
    combine = graph.node("ShaderNodeCombineXYZ")
    graph.link(graph.math("ADD", separate.outputs[0], separate.outputs[1]), combine, 0)
    graph.link(separate.outputs[2], combine, 1)
    brick = graph.node("ShaderNodeTexBrick")
    graph.link(combine.outputs[0], brick, "Vector")
    graph.set(brick, "Scale", 1.0)
    graph.set(brick, "Brick Width", unit_width)
    graph.set(brick, "Row Height", row_height)
    graph.set(brick, "Mortar Size", 0.01)
    graph.set(brick, "Bias", 0.0)
    graph.set(brick, "Color1", (*colors[0], 1.0))
    graph.set(brick, "Color2", (*colors[1], 1.0))
    graph.set(brick, "Mortar", (*mortar_color, 1.0))
    grain = graph.ramp(graph.noise(60.0, detail=4.0), [(0.3, (0.7, 0.7, 0.7)), (0.7, (1.0, 1.0, 1.0))])
    blotches = graph.ramp(graph.noise(6.0), [(0.35, (0.8, 0.8, 0.8)), (0.65, (1.0, 1.0, 1.0))])
    color = graph.mix("MULTIPLY", graph.mix("MULTIPLY", brick.outputs[0], grain), blotches)
    # Mortar (factor 1) sits lower than the unit faces.
    height = graph.math("ADD", graph.math("SUBTRACT", 1.0, brick.outputs[1]),
                        graph.math("MULTIPLY", graph.noise(60.0, detail=4.0), 0.15))
    graph.finish(bsdf, color, 0.9, graph.bump(height, 0.7, 0.006))


def _unit(graph: _Graph, bsdf, tones, speckle: bool) -> None:
    info = graph.node("ShaderNodeObjectInfo")
    base = graph.ramp(info.outputs["Random"], [(0.0, tones[0]), (1.0, tones[1])])
    blotches = graph.ramp(graph.noise(9.0, detail=3.0), [(0.3, (0.75, 0.75, 0.75)), (0.7, (1.0, 1.0, 1.0))])
    color = graph.mix("MULTIPLY", base, blotches)
    if speckle:
        specks = graph.ramp(graph.voronoi(120.0), [(0.08, (0.35, 0.35, 0.35)), (0.12, (1.0, 1.0, 1.0))])
        color = graph.mix("MULTIPLY", color, specks)
    grain = graph.ramp(graph.noise(45.0, detail=4.0), [(0.3, (0.75, 0.75, 0.75)), (0.7, (1.0, 1.0, 1.0))])
    color = graph.mix("MULTIPLY", color, grain)
    graph.finish(bsdf, color, 0.9, graph.bump(graph.noise(45.0, detail=4.0), 0.4, 0.003))


def _brick_wall(graph, bsdf):
    _running_bond(graph, bsdf, 0.203, 0.0677, ((0.42, 0.13, 0.07), (0.55, 0.22, 0.12)), (0.55, 0.53, 0.5))


def _cmu_wall(graph, bsdf):
    _running_bond(graph, bsdf, 0.406, 0.203, ((0.45, 0.44, 0.42), (0.55, 0.54, 0.5)), (0.62, 0.6, 0.57))


def _brick_unit(graph, bsdf):
    _unit(graph, bsdf, ((0.38, 0.12, 0.06), (0.58, 0.24, 0.13)), speckle=False)


def _cmu_unit(graph, bsdf):
    _unit(graph, bsdf, ((0.3, 0.29, 0.27), (0.46, 0.44, 0.4)), speckle=True)


def _concrete(graph, bsdf):
    color = graph.mix("MULTIPLY", graph.ramp(graph.noise(4.0), [(0.3, (0.45, 0.45, 0.44)), (0.7, (0.62, 0.62, 0.6))]),
                      graph.ramp(graph.noise(80.0, detail=4.0), [(0.3, (0.8, 0.8, 0.8)), (0.7, (1.0, 1.0, 1.0))]))
    graph.finish(bsdf, color, 0.85, graph.bump(graph.noise(80.0, detail=4.0), 0.3, 0.002))


def _gravel(graph, bsdf):
    stones = graph.ramp(graph.voronoi(30.0, output=1), [(0.0, (0.16, 0.15, 0.13)), (0.5, (0.3, 0.28, 0.25)),
                                                        (1.0, (0.42, 0.4, 0.37))])
    patches = graph.ramp(graph.noise(0.8, detail=3.0), [(0.3, (0.7, 0.68, 0.65)), (0.7, (1.0, 1.0, 1.0))])
    color = graph.mix("MULTIPLY", stones, patches)
    # No bump: the ground fills most of every image, and a bump triples its shading cost.
    graph.finish(bsdf, color, 0.95)


def _wood(graph, bsdf):
    separate = graph.node("ShaderNodeSeparateXYZ")
    graph.link(graph.coordinates(), separate, 0)
    stretched = graph.node("ShaderNodeCombineXYZ")
    graph.link(graph.math("MULTIPLY", separate.outputs[0], 0.1), stretched, 0)
    graph.link(separate.outputs[1], stretched, 1)
    graph.link(separate.outputs[2], stretched, 2)
    color = graph.ramp(graph.noise(25.0, detail=3.0, vector=stretched.outputs[0]),
                       [(0.3, (0.35, 0.22, 0.11)), (0.7, (0.6, 0.43, 0.25))])
    graph.finish(bsdf, color, 0.8)


def _metal(graph, bsdf):
    color = graph.ramp(graph.noise(20.0), [(0.3, (0.08, 0.08, 0.09)), (0.7, (0.2, 0.2, 0.22))])
    graph.finish(bsdf, color, 0.5, metallic=0.7)


def _plastic(graph, bsdf):
    color = graph.ramp(graph.noise(15.0), [(0.3, (0.6, 0.2, 0.02)), (0.7, (0.8, 0.35, 0.05))])
    graph.finish(bsdf, color, 0.5)


def _cloth(graph, bsdf):
    color = graph.ramp(graph.noise(30.0, detail=4.0), [(0.3, (0.05, 0.12, 0.3)), (0.7, (0.15, 0.25, 0.45))])
    graph.finish(bsdf, color, 1.0)


_BUILDERS = {
    "brick_wall": _brick_wall, "brick_unit": _brick_unit, "cmu_wall": _cmu_wall, "cmu_unit": _cmu_unit,
    "concrete": _concrete, "gravel": _gravel, "wood": _wood, "metal": _metal, "plastic": _plastic, "cloth": _cloth,
}
