# Second opinion from Mitsuba 3 (Jakob et al., https://mitsuba-renderer.org) on two of the
# closed-form cases of tests/integration/transport.rs: a diffuse sphere (analytic and the 528-triangle
# flat-shaded mesh) under a constant sky at one bounce, and a diffuse plane under sky and sun.
# Not part of CI. Run with:  python3 -m venv v && v/bin/pip install mitsuba numpy &&
#                           v/bin/python mitsuba_second_opinion.py
# It writes a PLY into the system temp directory and prints Mitsuba's means with standard errors
# next to the closed forms (which Patina's tests assert).
import os
import tempfile
import math
import numpy as np
import mitsuba as mi
mi.set_variant('scalar_rgb')

def uv_sphere_ply(path, slices=24, stacks=12, r=1.0):
    # Same 528-triangle flat-shaded sphere as patina-ref-tracer/tests/integration/shapes.rs (per-face vertices).
    def pt(i, j):
        th = math.pi * j / stacks; ph = 2 * math.pi * i / slices
        return (r*math.sin(th)*math.cos(ph), r*math.cos(th), -r*math.sin(th)*math.sin(ph))
    tris = []
    for j in range(stacks):
        for i in range(slices):
            a, b, c, d = pt(i, j), pt(i, j+1), pt(i+1, j+1), pt(i+1, j)
            if j != 0: tris.append((a, b, d))
            if j != stacks-1: tris.append((b, c, d))
    with open(path, 'w') as f:
        f.write("ply\nformat ascii 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\n" % (3*len(tris)))
        f.write("element face %d\nproperty list uchar int vertex_indices\nend_header\n" % len(tris))
        for t in tris:
            for p in t: f.write("%f %f %f\n" % p)
        for k in range(len(tris)): f.write("3 %d %d %d\n" % (3*k, 3*k+1, 3*k+2))
    return len(tris)

PLY = os.path.join(tempfile.gettempdir(), 'patina_sphere528.ply')
n = uv_sphere_ply(PLY)
sky = [0.6, 0.9, 1.2]
a = 0.8
res = 64
for name, shape in [("analytic sphere", {'type': 'sphere', 'radius': 1.0}),
                    ("%d-triangle sphere" % n, {'type': 'ply', 'filename': PLY, 'face_normals': True})]:
    shape = dict(shape)
    shape['bsdf'] = {'type': 'diffuse', 'reflectance': {'type': 'rgb', 'value': [a, a, a]}}
    scene = mi.load_dict({
        'type': 'scene',
        # max_depth 2 = camera ray + one scattering event (Patina's max_depth 1).
        'integrator': {'type': 'path', 'max_depth': 2},
        'sensor': {'type': 'perspective', 'fov': 40, 'fov_axis': 'y',
                   'to_world': mi.ScalarTransform4f().look_at(origin=[0, 1.5, 4], target=[0, 0, 0], up=[0, 1, 0]),
                   'film': {'type': 'hdrfilm', 'width': res, 'height': res, 'rfilter': {'type': 'box'}},
                   'sampler': {'type': 'independent', 'sample_count': 64}},
        'sky': {'type': 'constant', 'radiance': {'type': 'rgb', 'value': sky}},
        'obj': shape,
    })
    img = np.array(mi.render(scene, seed=1))
    c = img[24:40, 24:40, :3]   # central 16x16 px, all on the sphere
    m = c.reshape(-1, 3).mean(0); se = c.reshape(-1, 3).std(0) / math.sqrt(c.shape[0]*c.shape[1])
    print("Mitsuba one bounce, %s: mean %s (se %s); closed form %s" % (name, np.round(m, 4), np.round(se, 4), [round(a*s, 4) for s in sky]))

# Plane under sky and sun.
a = 0.7; sky = [0.5, 0.7, 0.9]; E = [3.0, 2.0, 1.0]
for theta_deg in [0.0, 60.0]:
    th = math.radians(theta_deg)
    towards = np.array([math.sin(th), math.cos(th), 0.3*math.sin(th)]); towards /= np.linalg.norm(towards)
    for gname, ground in [("rectangle 200x200", {'type': 'rectangle', 'to_world': mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(100)})]:
        ground = dict(ground)
        ground['bsdf'] = {'type': 'diffuse', 'reflectance': {'type': 'rgb', 'value': [a, a, a]}}
        scene = mi.load_dict({
            'type': 'scene',
            'integrator': {'type': 'path', 'max_depth': 4},
            'sensor': {'type': 'perspective', 'fov': 30, 'fov_axis': 'y',
                       'to_world': mi.ScalarTransform4f().look_at(origin=[0, 2, 0], target=[0, 0, 0], up=[0, 0, 1]),
                       'film': {'type': 'hdrfilm', 'width': 16, 'height': 16, 'rfilter': {'type': 'box'}},
                       'sampler': {'type': 'independent', 'sample_count': 256}},
            'sky': {'type': 'constant', 'radiance': {'type': 'rgb', 'value': sky}},
            'sun': {'type': 'directional', 'direction': (-towards).tolist(), 'irradiance': {'type': 'rgb', 'value': E}},
            'ground': ground,
        })
        img = np.array(mi.render(scene, seed=2))[:, :, :3].reshape(-1, 3)
        m = img.mean(0); se = img.std(0) / math.sqrt(img.shape[0])
        cf = [a*(s + e*max(towards[1], 0)/math.pi) for s, e in zip(sky, E)]
        print("Mitsuba plane, sun at %g deg: mean %s (se %s); closed form %s" % (theta_deg, np.round(m, 4), np.round(se, 4), np.round(cf, 4)))
