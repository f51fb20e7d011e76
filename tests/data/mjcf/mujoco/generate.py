# Random MJCF models within the subset dircol loads, for comparing the loader with MuJoCo.
# Usage: python3 generate.py SEED COUNT OUTDIR. The random_*.xml beside this file came from
# seed 21 (models picked to cover fromto, fullinertia, classes, euler sequences, flags, ...).
import random, sys, os
r = random.Random(int(sys.argv[1])); n = int(sys.argv[2]); out = sys.argv[3]
os.makedirs(out, exist_ok=True)
def num(lo=-1, hi=1): return f"{r.uniform(lo, hi):.4g}"
def vec(k, lo=-1, hi=1): return " ".join(num(lo, hi) for _ in range(k))
def pos_(): return f'pos="{vec(3)}"'
def orient(deg):
    c = r.randrange(7)
    a = 180 if deg else 3.14
    if c == 0: return f'quat="{vec(4)}"'
    if c == 1: return f'axisangle="{vec(3)} {num(-a, a)}"'
    if c == 2: return f'xyaxes="{vec(6)}"'
    if c == 3: return f'zaxis="{vec(3)}"'
    if c == 4: return f'euler="{vec(3, -a, a)}"'
    return ""
def maybe(p, s): return s if r.random() < p else ""
GEOMS = ["sphere", "capsule", "cylinder", "box", "ellipsoid"]
def geom(deg, cls):
    t = r.choice(GEOMS)
    attrs = [f'type="{t}"'] if t != "sphere" or r.random() < 0.5 else []
    if r.random() < 0.3 and t != "sphere":
        attrs.append(f'fromto="{vec(6)}"'); attrs.append(f'size="{num(0.05, 0.3)}"')
    else:
        attrs.append(f'size="{vec(3, 0.05, 0.4)}"'); attrs.append(maybe(0.7, pos_())); attrs.append(maybe(0.7, orient(deg)))
    attrs.append(r.choice(["", "", "", f'mass="{num(0, 3)}"', f'density="{num(100, 3000)}"', 'mass="0"', 'density="0"']))
    attrs.append(maybe(0.15, f'group="{r.randrange(8)}"'))
    attrs.append(maybe(0.2, f'class="{r.choice(cls)}"'))
    attrs.append(maybe(0.2, 'rgba="1 0 0 1" contype="0" conaffinity="0"'))
    return "<geom " + " ".join(a for a in attrs if a) + "/>"
def joint(deg, cls, k):
    attrs = [f'name="j{k}"']
    attrs.append(r.choice(["", 'type="hinge"', 'type="slide"']))
    attrs.append(maybe(0.6, f'axis="{vec(3)}"')); attrs.append(maybe(0.4, pos_()))
    lim = r.choice(["", 'limited="true"', 'limited="false"', 'limited="auto"'])
    attrs.append(lim)
    if lim == 'limited="true"' or r.random() < 0.4:
        lo = r.uniform(-90, 0); attrs.append(f'range="{lo:.4g} {r.uniform(1, 90):.4g}"')
    for a in ["ref", "springref", "damping", "stiffness", "armature"]:
        attrs.append(maybe(0.3, f'{a}="{num(0, 2)}"'))
    attrs.append(maybe(0.25, f'class="{r.choice(cls)}"'))
    return "<joint " + " ".join(a for a in attrs if a) + "/>"
def site(deg, cls, k):
    attrs = [f'name="s{k}"']
    if r.random() < 0.2:
        attrs.append(f'type="{r.choice(["capsule", "box", "cylinder", "ellipsoid"])}" fromto="{vec(6)}"')
    else:
        attrs.append(maybe(0.7, pos_())); attrs.append(maybe(0.5, orient(deg)))
    attrs.append(maybe(0.3, f'class="{r.choice(cls)}"'))
    return "<site " + " ".join(a for a in attrs if a) + "/>"
def inertial(deg):
    if r.random() < 0.3:
        d = [r.uniform(0.1, 1) for _ in range(3)]
        return f'<inertial pos="{vec(3)}" mass="{num(0.1, 3)}" fullinertia="{d[0]+2:.4g} {d[1]+2:.4g} {d[2]+2:.4g} {num(-0.3,0.3)} {num(-0.3,0.3)} {num(-0.3,0.3)}"/>'
    a, b = r.uniform(0.1, 1), r.uniform(0.1, 1); c = r.uniform(abs(a - b) + 0.01, a + b)
    return f'<inertial pos="{vec(3)}" mass="{num(0.1, 3)}" diaginertia="{a:.4g} {b:.4g} {c:.4g}" {orient(deg)}/>'
counter = {"j": 0, "s": 0, "b": 0}
def body(deg, cls, depth):
    counter["b"] += 1
    attrs = [f'name="b{counter["b"]}"', maybe(0.8, pos_()), maybe(0.6, orient(deg)), maybe(0.2, f'childclass="{r.choice(cls)}"')]
    lines = ["<body " + " ".join(a for a in attrs if a) + ">"]
    items = []
    for _ in range(r.choice([0, 1, 1, 1, 2])):
        counter["j"] += 1; items.append(joint(deg, cls, counter["j"]))
    if r.random() < 0.5: items.append(inertial(deg))
    for _ in range(r.choice([1, 1, 2, 3])): items.append(geom(deg, cls))
    for _ in range(r.choice([0, 0, 1, 2])):
        counter["s"] += 1; items.append(site(deg, cls, counter["s"]))
    r.shuffle(items)
    lines += items
    if depth < 4:
        for _ in range(r.choice([0, 1, 1, 2])): lines += body(deg, cls, depth + 1)
    lines.append("</body>")
    return lines
def defaults(deg):
    names = ["main"]
    def klass(depth):
        out = []
        out.append(maybe(0.5, f'<joint damping="{num(0, 1)}" {maybe(0.5, "armature=" + chr(34) + num(0, 0.1) + chr(34))} {maybe(0.3, "type=" + chr(34) + "slide" + chr(34))}/>'))
        out.append(maybe(0.5, f'<geom {maybe(0.5, "density=" + chr(34) + num(200, 2000) + chr(34))} {maybe(0.5, "size=" + chr(34) + vec(3, 0.05, 0.3) + chr(34))} {maybe(0.3, orient(deg))}/>'))
        out.append(maybe(0.4, f'<site {maybe(0.5, orient(deg))}/>'))
        out.append(maybe(0.4, f'<{r.choice(["motor", "motor", "general", "position", "velocity"])} gear="{num(0.5, 5)}" {maybe(0.5, "ctrlrange=" + chr(34) + "-1 " + num(0.5, 3) + chr(34))}/>'))
        if depth < 3:
            for _ in range(r.choice([0, 1, 2])):
                name = f"c{len(names)}"; names.append(name)
                out.append(f'<default class="{name}">'); out += klass(depth + 1); out.append("</default>")
        return [o for o in out if o]
    body_ = klass(0)
    return ["<default>"] + body_ + ["</default>"], names
for i in range(n):
    counter.update(j=0, s=0, b=0)
    deg = r.random() < 0.5
    comp = [f'angle="{"degree" if deg else "radian"}"' if r.random() < 0.8 else "",
            maybe(0.3, f'eulerseq="{"".join(r.choice("xyzXYZ") for _ in range(3))}"'),
            maybe(0.3, f'inertiafromgeom="{r.choice(["true", "true", "false", "auto"])}"'),
            maybe(0.1, 'autolimits="false"'), maybe(0.2, f'inertiagrouprange="{r.randrange(3)} {r.randrange(3, 8)}"')]
    lines = [f'<mujoco model="m{i}">', "<compiler " + " ".join(c for c in comp if c) + "/>"]
    d, cls = defaults(deg)
    lines += d + ["<worldbody>", maybe(0.3, '<geom type="plane" size="1 1 0.1"/>')]
    for _ in range(r.choice([1, 2])): lines += body(deg, cls, 0)
    lines += [maybe(0.3, '<site name="ws" pos="1 2 3"/>'), "</worldbody>"]
    if r.random() < 0.3:
        lines += ["<worldbody>", '<site name="ws2" euler="1 2 3"/>'] + body(deg, cls, 2) + ["</worldbody>"]
    if r.random() < 0.3:
        lines.append(f'<option timestep="{num(0.001, 0.05)}" gravity="{vec(3, -10, 10)}"><flag {r.choice(["gravity", "limit", "spring", "damper", "constraint"])}="disable"/></option>')
    lines += ["<actuator>"]
    for k in range(1, counter["j"] + 1):
        if r.random() < 0.6:
            lines.append(f'<motor {r.choice(["joint", "joint", "jointinparent"])}="j{k}" {maybe(0.4, "gear=" + chr(34) + num(0.1, 4) + chr(34))} {maybe(0.3, "ctrlrange=" + chr(34) + "-2 2" + chr(34))} {maybe(0.2, "ctrllimited=" + chr(34) + r.choice(["true","false"]) + chr(34))} {maybe(0.3, "class=" + chr(34) + r.choice(cls) + chr(34))}/>')
    lines += ["</actuator>", "</mujoco>"]
    open(f"{out}/m{i:04d}.xml", "w").write("\n".join(l for l in lines if l) + "\n")
