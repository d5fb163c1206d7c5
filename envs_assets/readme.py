"""The README of a generated body: DOF table, groups, muscle table, how it was built."""
from __future__ import annotations

import mujoco

from envs_assets.schema import Muscle, Skeleton

__all__ = ["readme_text"]


def readme_text(skel: Skeleton, links: list, muscles: list[Muscle], model: mujoco.MjModel, *,
                sweep_samples: int, sweep_seed: int, margin: float) -> str:
    """``README.md`` of a body from its skeleton, resolved links, muscles and compiled model;
    ``sweep_samples``/``sweep_seed``/``margin`` describe how the length ranges were set."""
    mass = float(model.body_subtreemass[0])
    lines = [
        f"# {skel.title}",
        "",
        skel.description.strip(),
        "",
        f"**Generated** by `envs_assets/build.py` from the skeleton table `{skel.name.upper()}` in "
        f"`envs_assets/skeletons.py` and the muscle table `muscles.csv` in this folder. Do not edit the "
        f"XML: change a table and run `python -m envs_assets.build {skel.name}`; "
        "`python -m envs_assets.build --check` (and `tests/test_bodies.py`) verify that the committed "
        "files are exactly what the tables produce.",
        "",
        "| file | content |",
        "|---|---|",
        f"| `{skel.name}.xml` | the body: links, hinges, muscles (spatial tendons + MuJoCo muscle actuators), keyframes |",
        "| `scene.xml` | includes the body; floor, light, sky |",
        "| `groups.json` | ground truth: `groups` (group → muscles), `links` and `joints` of each group, muscle → groups, polyarticular muscles |",
        "| `muscles.csv` | the muscle table (source) |",
        "",
        "## Summary",
        "",
        f"- {model.njnt} hinge joints in {len([l for l in links if l.group])} groups, "
        f"{len(muscles)} muscles ({sum(m.polyarticular for m in muscles)} polyarticular), "
        f"total mass {mass:.1f} kg, fixed base.",
        f"- Timestep {skel.timestep} s, implicitfast integrator, joint damping {skel.damping} N·m·s/rad, "
        f"armature {skel.armature} kg·m².",
        "- Muscles: `ctrlrange 0 1`, activation time constants "
        f"{skel.muscle_timeconst[0]}/{skel.muscle_timeconst[1]} s; `lengthrange` set at build time from "
        f"{sweep_samples} random postures within joint ranges (seed {sweep_seed}, "
        f"±{int(margin * 100)} % margin); `<lengthrange mode=\"none\"/>`, so compiling never simulates.",
        "- A muscle's path (sites `<muscle>_origin`, `_via<k>`, `_insertion`, and wrapping geoms with "
        "side sites) lies only on the links whose relative pose its joints change: a monoarticular "
        "muscle goes from a link to its child, a polyarticular one across two joint groups.",
        "- Geoms collide with the floor only (no self-collision); wrapping geoms are massless and "
        "contact-free (geom group 3), muscle sites are in site group 4.",
        "- Keyframes: " + ", ".join(f"`{k}`" for k, _ in skel.keyframes) + ".",
        "",
        "## Joints (degrees of freedom)",
        "",
        "| group | link | joint | axis (link frame) | range (deg) |",
        "|---|---|---|---|---|",
    ]
    for l in links:
        for jname, axis, (lo, hi) in l.joints:
            ax = " ".join(f"{v:g}" for v in axis)
            lines.append(f"| {l.group} | {l.name} | `{jname}` | {ax} | {lo:g} .. {hi:g} |")
    lines += ["", "## Groups", "", "| group | joints | muscles (mono + poly) |", "|---|---|---|"]
    for l in links:
        if not l.group:
            continue
        mono = sum(1 for m in muscles if m.groups == (l.group,))
        poly = sum(1 for m in muscles if l.group in m.groups and m.polyarticular)
        lines.append(f"| `{l.group}` | {', '.join(j[0] for j in l.joints)} | {mono} + {poly} |")
    lines += ["", "## Muscles", "", "| muscle | groups | force (N) | lengthrange (m) | path |", "|---|---|---|---|---|"]
    lr = {model.actuator(k).name: model.actuator_lengthrange[k] for k in range(model.nu)}
    for m in muscles:
        path = " → ".join(it[1] if it[0] == "site" else f"({it[1]})" for it in m.path)
        a, b = lr[m.name]
        lines.append(f"| `{m.name}` | {' + '.join(m.groups)} | {m.force:g} | {a:.4f} .. {b:.4f} | {path} |")
    lines += [
        "",
        "## Regenerate",
        "",
        "```bash",
        f"python -m envs_assets.build {skel.name}      # rewrite this folder",
        "python -m envs_assets.build --check    # fail if committed files differ",
        "```",
        "",
    ]
    return "\n".join(lines)
