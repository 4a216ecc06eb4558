#!/usr/bin/env python3
"""Issue 9 acceptance: the CFD surface written by `rhinomorph export` / `demo`,
checked with real tools (pymeshlab, the Khronos glTF validator, OpenFOAM).

For every case (a folder with meshes/NAME.glb and the stack it was made from):
  * pymeshlab: load the .glb in a single layer, weld at 1e-6 m, then
    two-manifold, 0 boundary edges, 1 connected component, 0 self-intersecting
    faces, volume > 0 and within 3 % of the stack's voxel volume between the
    cut planes (trapezoid rule, computed here from the NRRD);
  * symmetric Hausdorff distance (all vertices) between the export and the
    unsmoothed marching-cubes surface of the same binary stack (scikit-image,
    computed here; from the reference, its components below 1 % of the
    largest's volume are left out, as the export removes such stray voxel
    islands): max <= slice spacing, mean <= pixel size (true size);
  * bounding box extent in metres within [0.03, 0.2]; nodes named wall,
    inlet_right, inlet_left, outlet; each cap planar (max distance to its
    best-fit plane < 0.1 mm) with area within 5 % of the stack's
    cross-section there (pixel components of the cut slice, side by majority
    class 1 = right / 2 = left, otherwise the sign of x);
  * the glTF validator (node script gltf_validate.js) reports no errors;
  * optionally, OpenFOAM on one case: constant/triSurface holds one binary
    STL per patch (wall.stl, inlet_right.stl, inlet_left.stl, outlet.stl,
    the header naming the patch, in metres) and snappyHexMeshDict names each as a geometry; then
    blockMesh, snappyHexMesh -overwrite, checkMesh says `Mesh OK.`, and
    constant/polyMesh/boundary holds the four patches with non-zero faces.
Prints one line of numbers per check; exits 1 when any check fails.
"""
import argparse
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import time

import numpy as np
import nrrd
import pymeshlab
from skimage.measure import marching_cubes

PATCHES = ["wall", "inlet_right", "inlet_left", "outlet"]
failures = []


def check(ok, what):
    print(("  ok    " if ok else "  FAIL  ") + what, flush=True)
    if not ok:
        failures.append(what)


def read_glb(path):
    data = open(path, "rb").read()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data), "not a GLB 2"
    jlen, jtype = struct.unpack_from("<II", data, 12)
    assert jtype == 0x4E4F534A
    doc = json.loads(data[20 : 20 + jlen])
    off = 20 + jlen
    blen, btype = struct.unpack_from("<II", data, off)
    assert btype == 0x004E4942
    return doc, data[off + 8 : off + 8 + blen]


def accessor(doc, blob, i):
    a = doc["accessors"][i]
    v = doc["bufferViews"][a["bufferView"]]
    start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
    dtype = {5126: np.float32, 5125: np.uint32}[a["componentType"]]
    n = {"VEC3": 3, "SCALAR": 1}[a["type"]]
    arr = np.frombuffer(blob, dtype=dtype, count=a["count"] * n, offset=start)
    return arr.reshape(-1, n) if n > 1 else arr


def node_meshes(doc, blob):
    out = {}
    for node in doc["nodes"]:
        prim = doc["meshes"][node["mesh"]]["primitives"][0]
        pos = accessor(doc, blob, prim["attributes"]["POSITION"]).astype(np.float64)
        idx = accessor(doc, blob, prim["indices"]).reshape(-1, 3)
        out[node.get("name")] = (pos, idx)
    return out


def read_stack(path):
    data, h = nrrd.read(path, index_order="F")
    dirs = np.array(h["space directions"], dtype=float)
    origin = np.array(h["space origin"], dtype=float)
    ams = float(h.get("rhinomorph_ams_choana_mm"))
    return data, dirs[0, 0], dirs[1, 1], origin, ams


def to_gltf_m(p_mm):
    """aligned (x, y, z) mm -> glTF (X, Y, Z) m = (x, z, -y)/1000."""
    return np.stack([p_mm[:, 0], p_mm[:, 2], -p_mm[:, 1]], axis=1) / 1000.0


def components_sides(sl, x0, pixel):
    """8-connected airway components of a slice [ix, iz]: list of (side, count)."""
    nx, nz = sl.shape
    comp = -np.ones(sl.shape, dtype=np.int64)
    out = []
    for start in zip(*np.nonzero(sl)):
        if comp[start] >= 0:
            continue
        cid = len(out)
        comp[start] = cid
        todo = [start]
        right = left = count = 0
        sx = 0.0
        while todo:
            x, z = todo.pop()
            c = sl[x, z]
            right += c == 1
            left += c == 2
            count += 1
            sx += x0 + x * pixel
            for dx in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    a, b = x + dx, z + dz
                    if 0 <= a < nx and 0 <= b < nz and sl[a, b] != 0 and comp[a, b] < 0:
                        comp[a, b] = cid
                        todo.append((a, b))
        side = ("right" if right > left else "left") if right != left else ("right" if sx / count <= 0 else "left")
        out.append((side, count))
    return out


def large_components(verts, faces, fraction=0.01):
    """The components whose |volume| is at least `fraction` of the largest's
    (the export removes the stack's stray voxel islands the same way:
    [surface] min_component_fraction = 0.01)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    n = len(verts)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, lab = connected_components(g, directed=False)
    fl = lab[faces[:, 0]]
    a, b, c = (verts[faces[:, i]] - verts.mean(axis=0) for i in range(3))
    vol = np.bincount(fl, weights=np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0)
    keep = np.abs(vol[fl]) >= fraction * np.abs(vol).max()
    used = np.unique(faces[keep])
    remap = -np.ones(n, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return verts[used], remap[faces[keep]]


def plane_fit(points):
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    return np.abs((points - c) @ vt[-1]).max()


def tri_area(pos, idx):
    a, b, c = pos[idx[:, 0]], pos[idx[:, 1]], pos[idx[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()


def check_case(name, glb, stack_path, validator, results):
    print(f"== {name}: {glb}", flush=True)
    t0 = time.time()
    doc, blob = read_glb(glb)
    extras = doc["asset"]["extras"]
    data, pixel, spacing, origin, ams = read_stack(stack_path)
    k = ams / 60.0
    caps = {c["patch"]: c for c in extras["caps"]}
    i_in, i_out = caps["inlet_right"]["slice"], caps["outlet"]["slice"]
    air = data != 0
    # Stack voxel volume between the planes (trapezoid), m^3.
    areas = air.sum(axis=(0, 2)).astype(float) * (pixel * k) ** 2
    w = np.ones(i_out - i_in + 1)
    w[0] = w[-1] = 0.5
    stack_vol = float((areas[i_in : i_out + 1] * w).sum() * spacing * k) * 1e-9
    r = {"name": name}

    names = [n.get("name") for n in doc["nodes"]]
    check(sorted(names) == sorted(PATCHES), f"nodes named {names}")

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(glb, load_in_a_single_layer=True)
    n_loaded = ms.current_mesh().vertex_number()
    ms.meshing_merge_close_vertices(threshold=pymeshlab.PureValue(1e-6))
    m = ms.current_mesh()
    topo = ms.get_topological_measures()
    r.update(vertices_loaded=n_loaded, vertices=m.vertex_number(), faces=m.face_number(),
             genus=topo.get("genus"), boundary_edges=topo["boundary_edges"],
             components=topo["connected_components_number"],
             two_manifold=bool(topo["is_mesh_two_manifold"]))
    check(topo["is_mesh_two_manifold"], f"two-manifold ({m.vertex_number()} vertices after welding {n_loaded}, {m.face_number()} faces, genus {topo.get('genus')})")
    check(topo["boundary_edges"] == 0, f"boundary edges {topo['boundary_edges']}")
    check(topo["connected_components_number"] == 1, f"connected components {topo['connected_components_number']}")
    ms.compute_selection_by_self_intersections_per_face()
    sel = ms.current_mesh().selected_face_number()
    r["self_intersecting_faces"] = sel
    check(sel == 0, f"self-intersecting faces {sel}")
    ms.set_selection_none()
    geo = ms.get_geometric_measures()
    vol = geo.get("mesh_volume", float("nan"))
    dv = vol / stack_vol - 1.0
    r.update(volume_m3=vol, stack_volume_m3=stack_vol, volume_vs_stack=dv)
    check(vol > 0 and abs(dv) <= 0.03, f"volume {vol * 1e6:.3f} mL vs stack {stack_vol * 1e6:.3f} mL ({100 * dv:+.2f} %)")
    lo, hi = m.bounding_box().min(), m.bounding_box().max()
    ext = hi - lo
    r["extent_m"] = ext.tolist()
    check(0.03 <= ext.max() <= 0.2 and ext.min() > 0.005, f"extent {np.round(ext, 4).tolist()} m")

    # Reference: unsmoothed marching cubes of the binary slab, zero-padded.
    slab = air[:, i_in : i_out + 1, :].astype(np.float32)
    slab = np.pad(slab, 1)
    verts, faces, _, _ = marching_cubes(slab, 0.5, spacing=(pixel * k, spacing * k, pixel * k))
    shift = np.array([origin[0] * k, (origin[1] + i_in * spacing) * k, origin[2] * k]) - np.array([pixel * k, spacing * k, pixel * k])
    # Export -> reference: every exported vertex near the stack's surface
    # (all of it); reference -> export: the stack's surface without the
    # islands the export removes (components < 1 % of the largest volume).
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=to_gltf_m(verts + shift), face_matrix=faces.astype(np.int32)), "reference_all")
    all_id = ms.current_mesh_id()
    kv, kf = large_components(verts, faces)
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=to_gltf_m(kv + shift), face_matrix=kf.astype(np.int32)), "reference_main")
    ref_id = ms.current_mesh_id()
    exp_id = 0
    nv_exp = ms.mesh(exp_id).vertex_number()
    nv_ref = ms.mesh(ref_id).vertex_number()
    h1 = ms.get_hausdorff_distance(sampledmesh=exp_id, targetmesh=all_id, samplevert=True, sampleedge=False, sampleface=False, samplenum=nv_exp)
    h2 = ms.get_hausdorff_distance(sampledmesh=ref_id, targetmesh=exp_id, samplevert=True, sampleedge=False, sampleface=False, samplenum=nv_ref)
    hmax = max(h1["max"], h2["max"])
    n1, n2 = h1.get("n_samples", nv_exp), h2.get("n_samples", nv_ref)
    hmean = (h1["mean"] * n1 + h2["mean"] * n2) / (n1 + n2)
    r.update(hausdorff_max_mm=hmax * 1e3, hausdorff_mean_mm=hmean * 1e3,
             hausdorff_export_to_ref=[h1["max"] * 1e3, h1["mean"] * 1e3],
             hausdorff_ref_to_export=[h2["max"] * 1e3, h2["mean"] * 1e3],
             slice_spacing_mm=spacing * k, pixel_mm=pixel * k)
    check(hmax <= spacing * k * 1e-3, f"Hausdorff max {hmax * 1e3:.3f} mm <= slice spacing {spacing * k:.3f} mm (export->ref {h1['max'] * 1e3:.3f}, ref->export {h2['max'] * 1e3:.3f})")
    check(hmean <= pixel * k * 1e-3, f"Hausdorff mean {hmean * 1e3:.4f} mm <= pixel {pixel * k:.4f} mm (export->ref {h1['mean'] * 1e3:.4f}, ref->export {h2['mean'] * 1e3:.4f})")

    # Caps.
    parts = node_meshes(doc, blob)
    r["caps"] = {}
    for side, sl_idx in (("inlet_right", i_in), ("inlet_left", i_in), ("outlet", i_out)):
        pos, idx = parts[side]
        used = pos[np.unique(idx)]
        flat = plane_fit(used)
        area = tri_area(pos, idx)
        sl = data[:, sl_idx, :]
        if side == "outlet":
            px = int((sl != 0).sum())
        else:
            want = side.split("_")[1]
            px = sum(c for s, c in components_sides(sl, origin[0], pixel) if s == want)
        stack_area = px * (pixel * k * 1e-3) ** 2
        da = area / stack_area - 1.0 if stack_area > 0 else float("inf")
        r["caps"][side] = {"planarity_mm": flat * 1e3, "area_mm2": area * 1e6, "stack_area_mm2": stack_area * 1e6, "area_vs_stack": da, "triangles": int(len(idx))}
        check(flat < 1e-4, f"{side}: planarity {flat * 1e3:.2e} mm < 0.1 mm")
        check(abs(da) <= 0.05, f"{side}: area {area * 1e6:.2f} mm² vs stack {stack_area * 1e6:.2f} mm² ({100 * da:+.2f} %)")

    if validator:
        out = subprocess.run(validator + [glb], capture_output=True, text=True)
        rep = json.loads(out.stdout.strip().splitlines()[-1]) if out.stdout.strip() else {}
        r["validator"] = {k2: rep.get(k2) for k2 in ("errors", "warnings", "infos")}
        check(out.returncode == 0 and rep.get("errors") == 0, f"glTF validator: {rep.get('errors')} errors, {rep.get('warnings')} warnings, {rep.get('infos')} infos {rep.get('messages', [])[:3]}")
    r["seconds"] = time.time() - t0
    print(f"  ({r['seconds']:.1f} s)", flush=True)
    results.append(r)


def run_openfoam(case, work, results):
    print(f"== OpenFOAM: {case}", flush=True)
    dst = os.path.join(work, "openfoam_" + os.path.basename(os.path.normpath(case)))
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(case, dst)
    env = dict(os.environ)
    r = {"case": case}
    tri = os.path.join(dst, "constant", "triSurface")
    stls = sorted(os.listdir(tri))
    check(stls == sorted(p + ".stl" for p in PATCHES), f"triSurface files {stls}")
    snappy = open(os.path.join(dst, "system", "snappyHexMeshDict")).read()
    for p in PATCHES:
        # Binary STL: 80-byte header naming the patch, count, 50 bytes per triangle.
        raw = open(os.path.join(tri, p + ".stl"), "rb").read()
        n = int(np.frombuffer(raw[80:84], "<u4")[0])
        title = raw[:80].decode("ascii", "replace").strip()
        ok_size = len(raw) == 84 + 50 * n and not raw.startswith(b"solid")
        rec = np.frombuffer(raw[84:84 + 50 * n], dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
        xyz = rec["v"].reshape(-1, 3).astype(float)
        r[p + "_stl_triangles"] = n
        check(ok_size and f"patch {p} (m)" in title and n > 0 and np.abs(xyz).max() < 1.0, f"{p}.stl: binary ({title!r}), {n} triangles, max |coordinate| {np.abs(xyz).max():.4f} m")
        check(re.search(re.escape(p) + r"\.stl\s*\{\s*type triSurfaceMesh;\s*name " + re.escape(p) + ";", snappy) is not None, f"snappyHexMeshDict geometry {p}.stl")
    for cmd in (["blockMesh"], ["snappyHexMesh", "-overwrite"], ["checkMesh"]):
        t0 = time.time()
        log = os.path.join(dst, "log." + cmd[0])
        with open(log, "w") as f:
            p = subprocess.run(cmd, cwd=dst, stdout=f, stderr=subprocess.STDOUT, env=env)
        dt = time.time() - t0
        r[cmd[0] + "_seconds"] = dt
        check(p.returncode == 0, f"{' '.join(cmd)} exit {p.returncode} in {dt:.1f} s")
        if p.returncode != 0:
            print(open(log).read()[-3000:])
            results.append(r)
            return
    text = open(os.path.join(dst, "log.checkMesh")).read()
    cells = re.search(r"cells:\s+(\d+)", text)
    r["cells"] = int(cells.group(1)) if cells else None
    check("Mesh OK." in text, f"checkMesh: {'Mesh OK.' if 'Mesh OK.' in text else 'problems'} ({r['cells']} cells)")
    if "Mesh OK." not in text:
        print(text[-3000:])
    boundary = open(os.path.join(dst, "constant", "polyMesh", "boundary")).read()
    faces = {}
    for name in PATCHES:
        mm = re.search(name + r"\s*\{[^}]*nFaces\s+(\d+);", boundary)
        faces[name] = int(mm.group(1)) if mm else 0
    r["patch_faces"] = faces
    check(all(v > 0 for v in faces.values()), f"boundary patches {faces}")
    results.append(r)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", action="append", default=[], metavar="NAME:GLB:STACK", help="a case to check")
    ap.add_argument("--validator", help="command running analyses/ci/gltf_validate.js (space separated)")
    ap.add_argument("--openfoam", help="an OpenFOAM case folder to mesh")
    ap.add_argument("--work", default="target/ci-surface-check")
    ap.add_argument("--json", help="write the measured numbers here")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    results = []
    validator = a.validator.split() if a.validator else None
    for c in a.case:
        name, glb, stack = c.split(":")
        check_case(name, glb, stack, validator, results)
    if a.openfoam:
        run_openfoam(a.openfoam, a.work, results)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1, default=float)
    if failures:
        print(f"{len(failures)} checks failed:")
        for f in failures:
            print("  " + f)
        sys.exit(1)
    print("all surface checks passed")


if __name__ == "__main__":
    main()
