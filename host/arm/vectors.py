"""Shared test vectors: the Python mirror's answers, for the firmware's C++ tests to match.

``python -m uavarm.host.arm.vectors`` writes ``tests/vectors/arm_vectors.json`` (full double
precision) and renders it as ``tests/cpp/arm_vectors.inc`` (compiled into the C++ tests: the
Cortex-M3 build cannot read files). ``--check`` only reports whether both files are current.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from uavarm.config import ArmParams
from uavarm.host.arm.dynamics import (
    GRAVITY_M_S2,
    JointState,
    arm_inertia_b,
    arm_wrench,
    combine_with_uav,
)
from uavarm.host.arm.kinematics import IkError, forward_kinematics_m, inverse_kinematics_m
from uavarm.host.arm.thesis import thesis_wrench
from uavarm.paths import work_dir

REPO_ROOT = work_dir()  # the checkout the vectors are written into
JSON_PATH = Path("tests/vectors/arm_vectors.json")
INC_PATH = Path("tests/cpp/arm_vectors.inc")

#: The firmware's IkStatus values (firmware/core/arm/kinematics.hpp).
IK_STATUS_CODES = {"ok": 0, "not_finite": 1, "off_sphere": 2, "upper_hemisphere": 3}

UAV_MASS_KG = 2.5
UAV_INERTIA_B = (0.030, 0.035, 0.050, 0.001, 0.0, 0.0)  # xx yy zz xy xz yz
SEED = 20240604

JsonDict = dict[str, Any]


def param_sets() -> list[ArmParams]:
    """Return the defaults and a variant (sphere payload, thick link, other lengths)."""
    base = ArmParams()
    variant = replace(
        base,
        l1_m=0.08,
        l2_m=0.3,
        m1_kg=0.2,
        m2_kg=0.09,
        m3_kg=0.3,
        payload_radius_m=0.04,
        link_radius_m=0.015,
        base_width_m=0.06,
        base_depth_m=0.05,
        base_height_m=0.01,
        joint1=replace(base.joint1, min_rad=-2.0, max_rad=2.5),
    )
    return [base, variant]


def _params_json(arm: ArmParams) -> JsonDict:
    return {
        "l1_m": arm.l1_m,
        "l2_m": arm.l2_m,
        "m1_kg": arm.m1_kg,
        "m2_kg": arm.m2_kg,
        "m3_kg": arm.m3_kg,
        "payload_radius_m": arm.payload_radius_m,
        "link_radius_m": arm.link_radius_m,
        "base_size_m": [arm.base_width_m, arm.base_depth_m, arm.base_height_m],
        "joint1_rad": [arm.joint1.min_rad, arm.joint1.max_rad],
        "joint2_rad": [arm.joint2.min_rad, arm.joint2.max_rad],
    }


def _sym6(m: np.ndarray[Any, Any]) -> list[float]:
    return [
        float(m[0, 0]),
        float(m[1, 1]),
        float(m[2, 2]),
        float(m[0, 1]),
        float(m[0, 2]),
        float(m[1, 2]),
    ]


def _ik_case(index: int, arm: ArmParams, point: list[float], hint: float) -> JsonDict:
    case: JsonDict = {"params": index, "point_m": point, "hint_rad": hint}
    try:
        ik = inverse_kinematics_m(arm, point, theta1_hint_rad=hint)
    except IkError as exc:
        case.update(
            status=exc.status,
            singular=False,
            theta_rad=[[0.0, 0.0], [0.0, 0.0]],
            within_limits=[False, False],
        )
        return case
    case.update(
        status="ok",
        singular=ik.singular,
        theta_rad=[list(s.theta_rad) for s in ik.solutions],
        within_limits=[s.within_limits for s in ik.solutions],
    )
    return case


def _clear_of_edges(arm: ArmParams, theta: tuple[float, float]) -> bool:
    """Angles whose IK is well away from +-pi wraps and joint limits (float == double there)."""
    margin = 2e-3
    ik = inverse_kinematics_m(arm, forward_kinematics_m(arm, theta))
    for sol in ik.solutions:
        t1, t2 = sol.theta_rad
        if abs(abs(t1) - math.pi) < margin:
            return False
        for value, joint in ((t1, arm.joint1), (t2, arm.joint2)):
            if min(abs(value - joint.min_rad), abs(value - joint.max_rad)) < margin:
                return False
    return True


def build() -> JsonDict:
    """Compute every vector from the Python mirror (deterministic: fixed seed)."""
    rng = np.random.default_rng(SEED)
    sets = param_sets()
    uav_j = np.array(
        [
            [UAV_INERTIA_B[0], UAV_INERTIA_B[3], UAV_INERTIA_B[4]],
            [UAV_INERTIA_B[3], UAV_INERTIA_B[1], UAV_INERTIA_B[5]],
            [UAV_INERTIA_B[4], UAV_INERTIA_B[5], UAV_INERTIA_B[2]],
        ]
    )
    fk: list[JsonDict] = []
    ik: list[JsonDict] = []
    wrench: list[JsonDict] = []
    inertia: list[JsonDict] = []
    for index, arm in enumerate(sets):
        l2 = arm.l2_m
        for _ in range(12):
            theta = (float(rng.uniform(-7.0, 7.0)), float(rng.uniform(-7.0, 7.0)))
            fk.append(
                {
                    "params": index,
                    "theta_rad": list(theta),
                    "point_m": forward_kinematics_m(arm, theta).tolist(),
                }
            )
        count = 0
        while count < 16:
            theta = (
                float(rng.uniform(-math.pi, math.pi)),
                float(rng.uniform(0.5 * math.pi, 1.5 * math.pi)),
            )
            if not _clear_of_edges(arm, theta):
                continue
            ik.append(_ik_case(index, arm, forward_kinematics_m(arm, theta).tolist(), 0.0))
            count += 1
        for point, hint in (
            ([0.0, 0.0, -l2], 0.7),  # on the axis: the hint is kept
            ([2e-6, -3e-6, -l2], -0.4),
            ([0.0, 0.0, -0.5 * l2], 0.0),  # inside the sphere
            ([0.6 * l2, 0.0, -1.2 * l2], 0.0),  # outside
            ([0.6 * l2, 0.0, 0.8 * l2], 0.0),  # upper hemisphere
            ([l2, 0.0, 0.0005], 0.0),  # just above the equator, inside the tolerance
        ):
            ik.append(_ik_case(index, arm, point, hint))
        states = [
            ((0.0, math.pi), (0.0, 0.0), (0.0, 0.0)),  # hanging at rest
            ((0.3, math.pi), (1.5, 0.0), (0.0, 6.0)),  # on the axis, moving
        ]
        for _ in range(14):
            states.append(
                (
                    (
                        float(rng.uniform(arm.joint1.min_rad, arm.joint1.max_rad)),
                        float(rng.uniform(arm.joint2.min_rad, arm.joint2.max_rad)),
                    ),
                    (float(rng.uniform(-3.0, 3.0)), float(rng.uniform(-2.0, 2.0))),
                    (float(rng.uniform(-8.0, 8.0)), float(rng.uniform(-6.0, 6.0))),
                )
            )
        for q, dq, ddq in states:
            s = JointState(q, dq, ddq)
            w = arm_wrench(arm, s)
            t = thesis_wrench(arm, s, UAV_MASS_KG)
            wrench.append(
                {
                    "params": index,
                    "theta_rad": list(q),
                    "dtheta_rad_s": list(dq),
                    "ddtheta_rad_s2": list(ddq),
                    "force_b_n": w.force_b_n.tolist(),
                    "torque_b_nm": w.torque_b_nm.tolist(),
                    "com_b_m": w.com_b_m.tolist(),
                    "mass_kg": w.mass_kg,
                    "thesis_force_b_n": t.force_b_n.tolist(),
                    "thesis_torque_c_nm": t.torque_c_nm.tolist(),
                    "thesis_com_b_m": t.com_b_m.tolist(),
                }
            )
        for q, _, _ in states[:8]:
            c = combine_with_uav(arm, q[0], q[1], UAV_MASS_KG, uav_j)
            inertia.append(
                {
                    "params": index,
                    "theta_rad": list(q),
                    "inertia_b_kgm2": _sym6(arm_inertia_b(arm, q[0], q[1])),
                    "combined_com_b_m": c.com_b_m.tolist(),
                    "combined_inertia_c_kgm2": _sym6(c.inertia_c_kgm2),
                    "combined_mass_kg": c.mass_kg,
                }
            )
    return {
        "generator": "python -m uavarm.host.arm.vectors",
        "gravity_m_s2": GRAVITY_M_S2,
        "uav_mass_kg": UAV_MASS_KG,
        "uav_inertia_b_kgm2": list(UAV_INERTIA_B),
        "params": [_params_json(a) for a in sets],
        "fk": fk,
        "ik": ik,
        "wrench": wrench,
        "inertia": inertia,
    }


def _f(v: float) -> str:
    if not math.isfinite(v):
        return "NAN"
    text = f"{v:.9g}"
    return (text if ("." in text or "e" in text) else text + ".0") + "f"


def _fl(values: list[float]) -> str:
    return "{" + ", ".join(_f(v) for v in values) + "}"


def _b(v: bool) -> str:
    return "true" if v else "false"


def render_inc(data: JsonDict) -> str:
    """Render the JSON vectors as C++ (pure formatting: the same JSON gives the same text)."""
    out = [
        f"// Generated by `{data['generator']}` from {JSON_PATH}: do not edit.",
        "// Expected values from the Python mirror (double), checked in float by",
        "// tests/cpp/test_arm_vectors.cpp.",
        "#pragma once",
        "",
        "namespace arm_vectors {",
        "",
        "struct Params { float l1, l2, m1, m2, m3, rs, rl, base[3], j1[2], j2[2]; };",
        "struct Fk { int params; float theta[2]; float point[3]; };",
        "struct Ik { int params; float point[3]; float hint; int status; bool singular;",
        "            float theta[2][2]; bool within[2]; };",
        "struct Wrench { int params; float theta[2], dtheta[2], ddtheta[2]; float force[3],",
        "                torque[3], com[3], mass; float th_force[3], th_torque[3], th_com[3]; };",
        "struct Inertia { int params; float theta[2]; float j_b[6]; float com_c[3];",
        "                 float j_c[6]; float mass_c; };",
        "",
        f"constexpr float kGravity = {_f(data['gravity_m_s2'])};",
        f"constexpr float kUavMass = {_f(data['uav_mass_kg'])};",
        f"constexpr float kUavInertia[6] = {_fl(data['uav_inertia_b_kgm2'])};",
        "",
        "static const Params kParams[] = {",
    ]
    for p in data["params"]:
        out.append(
            f"    {{{_f(p['l1_m'])}, {_f(p['l2_m'])}, {_f(p['m1_kg'])}, {_f(p['m2_kg'])}, "
            f"{_f(p['m3_kg'])}, {_f(p['payload_radius_m'])}, {_f(p['link_radius_m'])}, "
            f"{_fl(p['base_size_m'])}, {_fl(p['joint1_rad'])}, {_fl(p['joint2_rad'])}}},"
        )
    out += ["};", "", "static const Fk kFk[] = {"]
    for c in data["fk"]:
        out.append(f"    {{{c['params']}, {_fl(c['theta_rad'])}, {_fl(c['point_m'])}}},")
    out += ["};", "", "static const Ik kIk[] = {"]
    for c in data["ik"]:
        th = "{" + ", ".join(_fl(t) for t in c["theta_rad"]) + "}"
        wl = "{" + ", ".join(_b(v) for v in c["within_limits"]) + "}"
        out.append(
            f"    {{{c['params']}, {_fl(c['point_m'])}, {_f(c['hint_rad'])}, "
            f"{IK_STATUS_CODES[c['status']]}, {_b(c['singular'])}, {th}, {wl}}},"
        )
    out += ["};", "", "static const Wrench kWrench[] = {"]
    for c in data["wrench"]:
        out.append(
            f"    {{{c['params']}, {_fl(c['theta_rad'])}, {_fl(c['dtheta_rad_s'])}, "
            f"{_fl(c['ddtheta_rad_s2'])},\n     {_fl(c['force_b_n'])}, {_fl(c['torque_b_nm'])}, "
            f"{_fl(c['com_b_m'])}, {_f(c['mass_kg'])},\n     {_fl(c['thesis_force_b_n'])}, "
            f"{_fl(c['thesis_torque_c_nm'])}, {_fl(c['thesis_com_b_m'])}}},"
        )
    out += ["};", "", "static const Inertia kInertia[] = {"]
    for c in data["inertia"]:
        out.append(
            f"    {{{c['params']}, {_fl(c['theta_rad'])}, {_fl(c['inertia_b_kgm2'])},\n     "
            f"{_fl(c['combined_com_b_m'])}, {_fl(c['combined_inertia_c_kgm2'])}, "
            f"{_f(c['combined_mass_kg'])}}},"
        )
    out += ["};", "", "}  // namespace arm_vectors", ""]
    return "\n".join(out)


def render_json(data: JsonDict) -> str:
    """Render the JSON file's text: one case per line, so diffs stay readable."""
    parts = []
    for key, value in data.items():
        if isinstance(value, list) and value and isinstance(value[0], dict):
            rows = ",\n".join("  " + json.dumps(v) for v in value)
            parts.append(f" {json.dumps(key)}: [\n{rows}\n ]")
        else:
            parts.append(f" {json.dumps(key)}: {json.dumps(value)}")
    return "{\n" + ",\n".join(parts) + "\n}\n"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` verify) the vector files; returns the exit code."""
    parser = argparse.ArgumentParser(prog="python -m uavarm.host.arm.vectors")
    parser.add_argument("--root", type=Path, default=REPO_ROOT, help="repository root")
    parser.add_argument("--check", action="store_true", help="only verify the files are current")
    args = parser.parse_args(argv)
    data = build()
    texts = {args.root / JSON_PATH: render_json(data), args.root / INC_PATH: render_inc(data)}
    if args.check:
        stale = [str(p) for p, t in texts.items() if not p.exists() or p.read_text() != t]
        for p in stale:
            print(f"stale: {p} (run python -m uavarm.host.arm.vectors)", file=sys.stderr)
        return 1 if stale else 0
    for path, text in texts.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
