"""Hand world: holding each object, the realised object stiffness, turning the bulb with a constant stiffness.

- **hold**: for every object and seed, the object is placed off its nominal place by a seeded draw
  (offset uniform in ±3 mm per axis, yaw uniform in ±10 deg, from ``SeedSequence(seed)``), the grasp
  is closed (:meth:`HandWorld.close_grasp`) and held for 2 s under gravity with :func:`grasp_gains`:
  the object's displacement and rotation over the hold, the largest friction ratio |f_t| / f_n of
  the three pads, and wall-clock seconds per simulated second (closing included).
- **stiffness**: the glass with K = diag(100, 400, 300) N/m and with x and y swapped; a 0.3 N push
  at the virtual frame's origin along each reference axis for 0.4 s; realised stiffness = push /
  displacement of the virtual frame.
- **bulb**: the reference turned 60 deg about the socket axis over 1 s (then held 0.3 s) with the
  paper's k_ry = 0.057 N m/rad and no other object stiffness, from several task progresses phi.

Run: ``python -m bench.hand_bench --out reports/bench/hand.md`` (default seeds 0-4); ``--figure
docs/figures/hand-grasps.png`` also renders every object's grasp after 0.5 s of holding (``MUJOCO_GL=egl``).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from bench.common import machine, table, write_report


def _hold(name: str, seed: int) -> dict[str, float]:
    from scipy.spatial.transform import Rotation

    from lfdpipe.sim.hand.controller import ObjectImpedanceController, grasp_gains
    from lfdpipe.sim.hand.world import HandWorld

    rng = np.random.default_rng(np.random.SeedSequence(seed))
    offset = rng.uniform(-0.003, 0.003, size=3)
    yaw = math.radians(rng.uniform(-10.0, 10.0))
    start = time.perf_counter()
    w = HandWorld(name, offset=offset, yaw=yaw)
    c = ObjectImpedanceController(w.model, w.index, grasp_gains(name))
    w.close_grasp(c)
    p0, r0 = w.object_pose()
    first = w.step_count
    w.run(c, 2.0)
    wall = time.perf_counter() - start
    p, r = w.object_pose()
    tr = w.trace()
    held = tr.t >= first * w.dt
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.linalg.norm(tr.tip_tangential_force[held, :3], axis=2) / tr.tip_normal_force[held, :3]
    return {"disp_mm": 1e3 * float(np.linalg.norm(p - p0)),
            "rot_deg": math.degrees(float(np.linalg.norm(Rotation.from_matrix(r @ r0.T).as_rotvec()))),
            "ratio": float(np.nanmax(ratio)), "contact": float(tr.tip_contact[held, :3].all(axis=1).mean()),
            "wall_per_sim": wall / w.time}


def _stiffness(k_trans, push_n: float = 0.3) -> np.ndarray:
    """The realised stiffness per reference axis, N/m: the push over its static displacement."""
    from lfdpipe.sim.hand.world import push_displacements

    return push_n / push_displacements("glass", k_trans, push_n)


def _turn(phi: float, k_rot: float = 0.057, target_deg: float = 60.0) -> tuple[float, float]:
    import mujoco

    from lfdpipe.sim.hand.controller import ObjectImpedanceController, grasp_gains
    from lfdpipe.sim.hand.objects import BULB_TURN
    from lfdpipe.sim.hand.world import HandWorld

    w = HandWorld("bulb")
    w.data.qpos[w.index.bulb_turn_qpos] = phi * BULB_TURN
    mujoco.mj_forward(w.model, w.data)
    c = ObjectImpedanceController(w.model, w.index, grasp_gains(
        "bulb", k_trans=(0.0, 0.0, 0.0), d_trans=(1.0, 1.0, 1.0), k_rot=(0.0, 0.0, k_rot), d_rot=(0.0, 0.0, 0.004)))
    w.close_grasp(c)
    a0, q0 = w.bulb_angle, c.ref_quat.copy()
    n = round(1.0 / w.dt)
    ratio = 0.0
    for i in range(n + round(0.3 / w.dt)):
        th = math.radians(target_deg) * min(1.0, (i + 1) / n)
        mujoco.mju_mulQuat(c.ref_quat, np.array([math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)]), q0)
        w.step(c)
        ratio = max(ratio, float(np.nanmax(w.contacts.friction_ratio()[:3])))
    return math.degrees(w.bulb_angle - a0), ratio


def render_grasps(path: str) -> None:
    """One picture of every object held 0.5 s after SetGrasp, side by side (360 x 360 each)."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    from PIL import Image

    from lfdpipe.sim.hand.controller import ObjectImpedanceController, grasp_gains
    from lfdpipe.sim.hand.objects import OBJECTS
    from lfdpipe.sim.hand.world import HandWorld

    imgs = []
    for name in OBJECTS:
        w = HandWorld(name)
        c = ObjectImpedanceController(w.model, w.index, grasp_gains(name))
        w.close_grasp(c)
        w.run(c, 0.5)
        r = mujoco.Renderer(w.model, 360, 360)
        cam = mujoco.MjvCamera()
        cam.lookat[:] = (0.0, 0.0, -0.11)
        cam.distance, cam.azimuth, cam.elevation = 0.42, 150.0, -15.0
        r.update_scene(w.data, cam)
        imgs.append(r.render().copy())
        r.close()
    Image.fromarray(np.concatenate(imgs, axis=1)).save(path)
    print(f"wrote {path}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--out", default="reports/bench/hand.md")
    ap.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2, 3, 4])
    ap.add_argument("--figure", default=None, help="also render the grasps to this PNG")
    args = ap.parse_args(argv)
    if args.figure:
        render_grasps(args.figure)
    from lfdpipe.sim.hand.objects import BULB_TURN, OBJECTS, bulb_resisting_torque

    rows = []
    for name in OBJECTS:
        runs = [_hold(name, s) for s in args.seeds]
        cell = {k: np.array([r[k] for r in runs]) for k in runs[0]}
        rows.append([name, len(runs)] + [f"{cell[k].mean():.3f} ± {cell[k].std(ddof=1):.3f}" if len(runs) > 1
                                         else f"{cell[k].mean():.3f}" for k in
                                         ("disp_mm", "rot_deg", "ratio", "wall_per_sim")]
                    + [f"{cell['contact'].min():.3f}"])
    hold = table(["object", "seeds", "displacement over 2 s, mm", "rotation over 2 s, deg",
                  "max f_t / f_n", "wall s per simulated s", "min share of samples with 3 contacts"], rows)
    srows = []
    for k in ((100.0, 400.0, 300.0), (400.0, 100.0, 300.0), (300.0, 300.0, 300.0)):
        real = _stiffness(k)
        srows.append([str(k), " / ".join(f"{v:.0f}" for v in real), " / ".join(f"{v / c:.2f}" for v, c in zip(real, k))])
    stiff = table(["commanded k_x / k_y / k_z, N/m", "realised, N/m", "realised / commanded"], srows)
    brows = []
    for phi in (0.1, 0.5, 0.85, 0.9, 0.95, 0.97):
        deg, ratio = _turn(phi)
        brows.append([phi, f"{bulb_resisting_torque(phi * BULB_TURN):.4f}", f"{deg:.1f}", f"{ratio:.2f}"])
    bulb = table(["phi at start", "resisting torque, N m", "turned (reference 60 deg), deg", "max f_t / f_n"], brows)
    text = "\n\n".join([
        "# Hand world benchmark", machine(["mujoco", "numpy"]),
        "## Holding each object (2 s under gravity, seeded placements)", hold,
        "## Realised object stiffness of the glass (0.3 N pushes at the virtual frame)", stiff,
        "## Turning the bulb with a constant k_ry = 0.057 N m/rad", bulb]) + "\n"
    write_report(args.out, text)


if __name__ == "__main__":
    main()
