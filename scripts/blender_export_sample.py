"""Exports one CMU sample as FBX, glTF and BVH from Blender, for tests/ingest_formats.rs.

Run: blender --background --factory-startup --python scripts/blender_export_sample.py -- \
     samples/cmu_02_01_walk.bvh samples/blender_cmu_02_01
It writes PREFIX.source.bvh (the source's first FRAMES frames, what Blender imports), then
PREFIX.fbx (binary), PREFIX.glb and PREFIX.bvh: the same action as one tool (Blender 3.4)
exports it. glTF needs a skinned mesh for a skin, so a
small triangle weighted to the root bone rides along.
"""

import sys

import bpy

FRAMES = 31  # the first 31 frames (0.25 s at 120 fps): small files

src, prefix = sys.argv[sys.argv.index("--") + 1 :][:2]

# The first FRAMES frames of the source, so that every export holds just those.
with open(src) as f:
    text = f.read()
head, motion = text.split("MOTION", 1)
lines = motion.strip().splitlines()
rows = [ln for ln in lines[2:] if ln.strip()][:FRAMES]
trimmed = prefix + ".source.bvh"
with open(trimmed, "w") as f:
    f.write(head + "MOTION\nFrames: %d\n%s\n" % (len(rows), lines[1]) + "\n".join(rows) + "\n")
bpy.ops.wm.read_factory_settings(use_empty=True)
# Debian's Blender 3.4 runs Python 3.11, where the BVH importer's open(path, "rU") fails:
# give that module an open() without the "U".
import builtins  # noqa: E402

import io_anim_bvh.import_bvh as import_bvh  # noqa: E402

import_bvh.open = lambda path, mode="r", *a, **k: builtins.open(path, mode.replace("U", ""), *a, **k)
bpy.ops.import_anim.bvh(filepath=trimmed, update_scene_fps=True, update_scene_duration=True)
arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
scene = bpy.context.scene
scene.frame_start, scene.frame_end = 1, FRAMES

# A triangle skinned to the root bone, so that glTF gets a skin.
mesh = bpy.data.meshes.new("marker")
mesh.from_pydata([(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0)], [], [(0, 1, 2)])
tri = bpy.data.objects.new("marker", mesh)
scene.collection.objects.link(tri)
tri.parent = arm
group = tri.vertex_groups.new(name=arm.data.bones[0].name)
group.add([0, 1, 2], 1.0, "REPLACE")
mod = tri.modifiers.new("armature", "ARMATURE")
mod.object = arm

bpy.ops.export_scene.fbx(
    filepath=prefix + ".fbx",
    add_leaf_bones=False,
    bake_anim=True,
    bake_anim_use_all_actions=False,
    bake_anim_use_nla_strips=False,
    bake_anim_simplify_factor=0.0,
    bake_anim_force_startend_keying=True,
)
bpy.ops.export_scene.gltf(
    filepath=prefix + ".glb",
    export_format="GLB",
    export_animations=True,
    export_force_sampling=True,
    export_frame_range=True,
)
bpy.context.view_layer.objects.active = arm
arm.select_set(True)
bpy.ops.export_anim.bvh(filepath=prefix + ".bvh", frame_start=1, frame_end=FRAMES)
