"""Set 2's deposition, one friction, with its settings changed: where the steps go, and A and h/w at p0.

    python benchmarks/polyhedra/deposition_variants.py [n=300] [mu=0.1] [sf=0.25] [col=None|1.5] [damp=0.7]
                                                       [wr=0.1] [now=0|1]

col=None: grainlab 0.5's cloud (a 2 x 2 x 6 box, bounding spheres at sf); col=X: a cloud as wide as a column
of height X times its width at the target porosity would be, bounding spheres at sf; now=1: the cloud of
grainlab.lab.preparation._deposition_cloud. damp: local damping while settling (0.7 again for the
consolidation); wr: the column's weight over p0 that the enhanced gravity is scaled on. One JSON line: the
settling and consolidation steps, n_b, A (Eq. 13 about z), h/w at p0, Z. Figures: docs/polyhedra.md.
"""
import sys, time, json, numpy as np
from grainlab.experiments import config
from grainlab.experiments.inputs import grains_of, law_of
from grainlab.lab import packing
from grainlab.lab import preparation
from grainlab.engine.simulation import Simulation
from grainlab.engine.walls import box
from grainlab.engine.law import ContactLaw
from grainlab.engine import measure
a = dict(n=300, mu=0.1, sf=0.25, col=None, damp=0.7, wr=0.1, porosity=0.41, max_steps=600_000, now=0)
for kv in sys.argv[1:]:
    k, v = kv.split("="); a[k] = None if v == "None" else float(v)
n = int(a["n"])
cfg = config.complete({"preset": "paper-polyhedra-set2", "n": n, "porosity": a["porosity"], "p0": 200e3, "seed": 1})
radius, law = grains_of(cfg), law_of(cfg)
p0 = 200e3
t0 = time.perf_counter()
if a["col"] is None or a["now"]:
    aspect = (2.0, 2.0, 6.0)
else:
    # settled column W x W x col*W at the target porosity; the cloud's height follows from its solid fraction
    vb = float((4/3*np.pi*packing.bounding_radii(radius)**3).sum()) / a["sf"]
    vs = float((4/3*np.pi*packing.volume_radii(radius)**3).sum())
    W = (vs / ((1 - a["porosity"]) * a["col"])) ** (1/3)
    aspect = (1.0, 1.0, vb / W**3)
if a["now"]:
    parts, lo, hi, hset = preparation._deposition_cloud(radius, 1)
else:
    parts, lo, hi = packing.random_cloud(radius, aspect=aspect, solid_fraction=a["sf"], seed=1)
walls = box(lo, hi, mu=0.0, mu_r=0.0)
density = float(parts.mass[0] / parts.volume()[0])
vs = float(parts.volume().sum())
h_settled = vs / ((1 - a["porosity"]) * (hi[0]-lo[0]) * (hi[1]-lo[1]))
height = hset if a["now"] else (0.3 * (hi[2] - lo[2]) if a["col"] is None else h_settled)
g = a["wr"] * p0 / (density * height)
sim = Simulation(parts, walls, ContactLaw(emod=law.emod, kn_ks=law.kn_ks, mu=a["mu"], mu_r=0.0),
                 gravity=(0.0, 0.0, -g), shapes=packing.table_of(radius), damping=a["damp"])
settle_speed = 1e-2 * np.sqrt(g * 2.0 * float(parts.size.mean()))
t1 = time.perf_counter()
vmax_seen = 0.0
while sim.step_count < a["max_steps"]:
    sim.run(500)
    v = np.sqrt((parts.vel**2).sum(axis=1))
    vmax_seen = max(vmax_seen, float(v.max()))
    if v.mean() < settle_speed: break
s_settle = sim.step_count; t_settle = time.perf_counter() - t1
top = walls.index("z+")
walls.point[top, 2] = float((parts.pos[:, 2] + parts.radius).max())
sim.gravity = np.zeros(3); sim.damping = 0.7; sim.rebuild()
t2 = time.perf_counter()
steps = packing.equilibrate(sim, p0, 0.01, 0.01, max_steps=400_000)
t_eq = time.perf_counter() - t2
ext = measure.box_extent(sim.walls)
F = measure.fabric_tensor(sim)
print(json.dumps({**{k: a[k] for k in ("n", "mu", "sf", "col", "damp", "wr", "now")}, "g": round(g), "cloud_h_over_w": round((hi[2]-lo[2])/(hi[0]-lo[0]), 2),
                  "settle_steps": s_settle, "vmax": round(vmax_seen, 2), "equilibrate_steps": steps,
                  "wall_s": round(t_settle + t_eq, 1), "porosity": round(measure.porosity(sim.particles, measure.box_volume(sim.walls)), 4),
                  "A": round(measure.fabric_anisotropy(F), 3), "h_over_w": round(ext[2] / ext[0], 3),
                  "Z": round(measure.coordination(sim), 2)}), flush=True)
