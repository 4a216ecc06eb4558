# Writes small valid seed inputs for every fuzz target into fuzz/seeds/<target>/
# (a selector byte first where the target takes one). Run: python3 fuzz/make_seeds.py
import os, struct, gzip, base64, json
root = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'seeds')
def put(t, name, data):
    d = os.path.join(root, t); os.makedirs(d, exist_ok=True)
    open(os.path.join(d, name), 'wb').write(data)
hdr = "NRRD0004\ntype: {t}\ndimension: 3\nsizes: 3 2 2\nspace: left-posterior-superior\nspace directions: (1,0,0) (0,1,0) (0,0,1.5)\nspace origin: (0,0,0)\nendian: little\nencoding: {e}\n\n"
raw = bytes([0,3,4,5,0,3,4,0,5,5,3,4])
put('nrrd','raw_u8.nrrd', hdr.format(t='uint8', e='raw').encode()+raw)
put('nrrd','gz_u8.nrrd', hdr.format(t='uint8', e='gzip').encode()+gzip.compress(raw))
put('nrrd','raw_i16.nrrd', hdr.format(t='int16', e='raw').encode()+struct.pack('<12h', *[-1000,3,4,5,0,3,4,0,5,5,3,4]))
put('nrrd','f32.nrrd', hdr.format(t='float', e='raw').encode()+struct.pack('<12f', *[float(x) for x in raw]))
def nifti(dt, bitpix, data, gz=False):
    h = bytearray(348)
    struct.pack_into('<i', h, 0, 348)
    struct.pack_into('<8h', h, 40, 3, 3, 2, 2, 1, 1, 1, 1)
    struct.pack_into('<hh', h, 70, dt, bitpix)
    struct.pack_into('<8f', h, 76, 1, 1, 1, 1.5, 1, 1, 1, 1)
    struct.pack_into('<f', h, 108, 352.0)
    struct.pack_into('<f', h, 112, 1.0)  # scl_slope
    struct.pack_into('<hh', h, 252, 1, 1)  # qform, sform
    struct.pack_into('<4f', h, 280, -1, 0, 0, 0)
    struct.pack_into('<4f', h, 296, 0, -1, 0, 0)
    struct.pack_into('<4f', h, 312, 0, 0, 1.5, 0)
    h[344:348] = b'n+1\0'
    b = bytes(h) + b'\0\0\0\0' + data
    return gzip.compress(b) if gz else b
put('nifti','u8.nii', nifti(2, 8, raw))
put('nifti','i16.nii', nifti(4, 16, struct.pack('<12h', *raw)))
put('nifti','f32.nii.gz', nifti(16, 32, struct.pack('<12f', *[float(x) for x in raw]), gz=True))
put('pbm','p1.pbm', b"P1\n# c\n4 3\n1 0 1 1\n0 1 0 0\n1 1 1 0\n")
put('pbm','p4.pbm', b"P4\n8 2\n\xa5\x5a")
put('landmarks','csv', b"\x00label,x,y,z\nAMS,0,0,0\nchoana,0,60,0\n")
put('landmarks','mrk', b"\x01" + json.dumps({"markups":[{"type":"Fiducial","coordinateSystem":"LPS","controlPoints":[{"label":"AMS","position":[0,0,0]},{"label":"choana","position":[0,60,0]}]}]}).encode())
put('landmarks','fcsv', b"\x02# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\nvtkMRMLMarkupsFiducialNode_0,0,0,0,0,0,0,1,1,1,0,AMS,,\nvtkMRMLMarkupsFiducialNode_1,0,60,0,0,0,0,1,1,1,0,choana,,\n")
tet_v = [(0,0,0),(10,0,0),(0,10,0),(0,0,10)]
tet_f = [(0,2,1),(0,1,3),(0,3,2),(1,2,3)]
def stl_ascii():
    s = "solid t\n"
    for f in tet_f:
        s += " facet normal 0 0 0\n  outer loop\n" + "".join("   vertex %g %g %g\n" % tet_v[i] for i in f) + "  endloop\n endfacet\n"
    return (s + "endsolid t\n").encode()
def stl_bin():
    b = b'\0'*80 + struct.pack('<I', 4)
    for f in tet_f:
        b += struct.pack('<3f', 0,0,0) + b''.join(struct.pack('<3f', *tet_v[i]) for i in f) + b'\0\0'
    return b
put('stl','ascii.stl', stl_ascii()); put('stl','bin.stl', stl_bin())
obj = "".join("v %g %g %g\n" % v for v in tet_v) + "".join("f %d %d %d\n" % tuple(i+1 for i in f) for f in tet_f)
put('obj','tet.obj', obj.encode())
ply = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n" + "".join("%g %g %g\n" % v for v in tet_v) + "".join("3 %d %d %d\n" % f for f in tet_f)
put('ply','a.ply', b"\x00" + ply.encode()); put('ply','b.ply', b"\x01" + ply.encode())
pos = b''.join(struct.pack('<3f', *v) for v in tet_v); idx = b''.join(struct.pack('<3H', *f) for f in tet_f) + b'\0\0'
buf = pos + idx
doc = {"asset":{"version":"2.0"},"buffers":[{"byteLength":len(buf),"uri":"data:application/octet-stream;base64,"+base64.b64encode(buf).decode()}],
 "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":len(pos)},{"buffer":0,"byteOffset":len(pos),"byteLength":24}],
 "accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[10,10,10]},{"bufferView":1,"componentType":5123,"count":12,"type":"SCALAR"}],
 "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0}
put('gltf','a.gltf', b"\x00" + json.dumps(doc).encode())
doc2 = dict(doc); doc2["buffers"] = [{"byteLength": len(buf)}]
j = json.dumps(doc2).encode(); j += b' ' * ((4 - len(j) % 4) % 4)
glb = b'glTF' + struct.pack('<II', 2, 12 + 8 + len(j) + 8 + len(buf)) + struct.pack('<I', len(j)) + b'JSON' + j + struct.pack('<I', len(buf)) + b'BIN\0' + buf
put('gltf','b.glb', b"\x01" + glb)
put('study','mini.toml', b'name = "s"\nseed = 1\n[input]\nkind = "labels"\nlabels = [3, 4, 5, 1, 2]\n[register]\nlambda = 10.0\n[[subjects]]\nfile = "data/P001_seg.nrrd"\ngroup = "A"\n')
