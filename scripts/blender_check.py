"""Import dfn's exported motion into Blender headless and report frame and joint counts.

Usage:
    blender -b --python scripts/blender_check.py -- [--fps N] FILE.bvh|FILE.glb [EXPECTED_FRAMES] ...

Each file may be followed by the expected number of frames (an integer). glTF keys are in
seconds; Blender turns them into frames at the scene rate, which is set to --fps (default 30,
the models' tick rate) before each glTF import. For a BVH the
armature's bone count and the imported action's frame range are reported; for a GLB the
armatures (bone count), skinned meshes and actions (frame range per action) are reported.
Exits non-zero when an import fails or a frame or joint count is not the expected one
(canonical BVH: 24 joints; GLB: the action named "dfn" must exist).

Run outside Blender (plain `python3 scripts/blender_check.py ...`), the script prints a
skip message and exits 0, so CI without Blender is not blocked.
"""

import sys

try:
    import bpy  # noqa: F401  (only inside Blender)
except ImportError:
    print("SKIPPED: Blender is not available (run: blender -b --python scripts/blender_check.py -- FILES)")
    sys.exit(0)


def compat_shims():
    """Debian's Blender 3.4 runs on Python 3.11 and numpy 1.24, which removed two things its
    bundled importers still use: open(..., 'rU') (BVH importer) and np.bool (glTF importer).
    Restore both for this process only."""
    import builtins

    real_open = builtins.open

    def open_compat(file, mode="r", *a, **k):
        if isinstance(mode, str) and "U" in mode:
            mode = mode.replace("U", "") or "r"
        return real_open(file, mode, *a, **k)

    builtins.open = open_compat
    try:
        import numpy

        if "bool" not in numpy.__dict__:
            numpy.bool = bool
    except ImportError:
        print("note: numpy is missing; Blender's glTF importer needs it (apt-get install python3-numpy)")


compat_shims()


FPS = [30]


def args():
    argv = sys.argv
    argv = argv[argv.index("--") + 1:] if "--" in argv else []
    if len(argv) >= 2 and argv[0] == "--fps":
        FPS[0] = int(argv[1])
        argv = argv[2:]
    out = []
    for a in argv:
        if a.isdigit() and out:
            out[-1] = (out[-1][0], int(a))
        else:
            out.append((a, None))
    return out


def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def frame_count(action):
    lo, hi = action.frame_range
    return int(round(hi - lo)) + 1


def check_bvh(path, expect):
    reset()
    bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True, update_scene_duration=True)
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    ok = len(arms) == 1
    bones = len(arms[0].data.bones) if arms else 0
    act = arms[0].animation_data.action if arms and arms[0].animation_data else None
    frames = frame_count(act) if act else 0
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    print(f"{path}: BVH armature {arms[0].name if arms else None}: {bones} bones, "
          f"action {act.name if act else None}: {frames} frames at {fps:g} fps")
    ok = ok and bones == 24 and (expect is None or frames == expect)
    return ok


def check_glb(path, expect):
    reset()
    bpy.context.scene.render.fps = FPS[0]
    bpy.context.scene.render.fps_base = 1.0
    bpy.ops.import_scene.gltf(filepath=path)
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    skinned = [m for m in meshes if any(md.type == "ARMATURE" for md in m.modifiers)]
    for a in arms:
        print(f"{path}: armature {a.name}: {len(a.data.bones)} bones")
    print(f"{path}: {len(meshes)} meshes, {len(skinned)} skinned")
    ok = len(arms) >= 1 and len(skinned) >= 1
    found = False
    for act in bpy.data.actions:
        n = frame_count(act)
        print(f"{path}: action {act.name}: {n} frames, {len(act.fcurves)} fcurves")
        if act.name.startswith("dfn"):
            found = True
            ok = ok and (expect is None or n == expect)
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    print(f"{path}: scene fps {fps:g}")
    return ok and found


def main():
    files = args()
    if not files:
        print("usage: blender -b --python scripts/blender_check.py -- FILE [FRAMES] ...")
        sys.exit(2)
    ok = True
    for path, expect in files:
        try:
            good = check_bvh(path, expect) if path.lower().endswith(".bvh") else check_glb(path, expect)
        except Exception as e:  # report and go on
            print(f"{path}: import failed: {e}")
            good = False
        print(f"{path}: {'OK' if good else 'FAILED'}" + (f" (expected {expect} frames)" if expect else ""))
        ok = ok and good
    sys.exit(0 if ok else 1)


main()
