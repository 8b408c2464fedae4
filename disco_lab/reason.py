"""`disco reason "<instruction>" --scene <seed>`: reason keyframes on a simulated scene, print them,
and write a PNG of the front/left/top views with the key points marked."""
from __future__ import annotations


def render_marked(scene_input, keyframes, path: str, title: str = "") -> str:
    """Side-by-side ROI crops of the three views with each keyframe projected and marked."""
    import os

    import cv2
    import numpy as np

    tiles = []
    for name in ("front", "left", "top"):
        v = scene_input.views.get(name)
        if v is None or v.rgb is None:
            continue
        img = np.ascontiguousarray(v.rgb.copy())
        x0, y0, w, h = v.roi
        for k, kf in enumerate(keyframes):
            uv, z = v.point_to_norm(np.asarray(kf.position)[None])
            if z[0] <= 0:
                continue
            col, row = v.norm_to_pixel(uv[0])
            c = (int(round(col)), int(round(row)))
            cv2.circle(img, c, 9, (255, 255, 0), 2)
            cv2.drawMarker(img, c, (255, 0, 255), cv2.MARKER_CROSS, 14, 2)
            cv2.putText(img, f"{k + 1}:{kf.part} ({uv[0, 0]:.2f},{uv[0, 1]:.2f})", (c[0] + 10, c[1] - 10),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
        cv2.rectangle(img, (x0, y0), (x0 + w - 1, y0 + h - 1), (0, 255, 0), 1)
        cv2.putText(img, f"{name} view (ROI: bottom-left 0, top-right 1)", (8, 20), cv2.FONT_HERSHEY_SIMPLEX,
                    0.5, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(cv2.resize(img, (480, int(480 * img.shape[0] / img.shape[1]))))
    if not tiles:
        raise ValueError("no view images to draw")
    hmax = max(t.shape[0] for t in tiles)
    tiles = [np.pad(t, ((0, hmax - t.shape[0]), (0, 0), (0, 0))) for t in tiles]
    out = np.concatenate(tiles, axis=1)
    if title:
        band = np.zeros((28, out.shape[1], 3), np.uint8)
        cv2.putText(band, title[:140], (8, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
        out = np.concatenate([band, out], axis=0)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    cv2.imwrite(path, cv2.cvtColor(out, cv2.COLOR_RGB2BGR))
    return path


def run(args) -> int:
    import os

    from sim_bridge import SceneSpec

    from disco_lab.evals import reasoner_scoring as C

    n = args.objects if args.objects else 1 + args.scene % 3
    spec = SceneSpec(families=args.families, num_objects=n, colors=args.colors)
    try:
        spec.validate()
        si, gt, res = C.sim_scene_input(args.scene, spec, noise=not args.no_noise)
    except (ValueError, RuntimeError) as e:
        print(f"error: scene: {e}")
        return 2
    if args.backend == "offline":
        from disco_core.reasoning.offline import OfflineReasoner

        reasoner = OfflineReasoner()
        reasoner.label_objects(si)
    else:
        from disco_core.reasoning.offline import OfflineReasoner
        from disco_core.reasoning.openai_backend import OpenAIConfig, OpenAIReasoner

        OfflineReasoner.label_objects(si)
        reasoner = OpenAIReasoner(OpenAIConfig(base_url=args.base_url, model=args.model))
    print(f"scene {args.scene}: table at z={si.table_height:+.4f} m; objects: "
          + ", ".join(o.describe() for o in si.objects))
    r = reasoner.reason(args.instruction, si)
    print(f"backend: {r.backend}  result: {r.error_code}  {r.message}")
    for i, why in r.excluded.items():
        print(f"excluded #{i}: {why}")
    if r.reasoning:
        print("reasoning:\n" + "\n".join("  " + line for line in r.reasoning.splitlines()))
    for k, kf in enumerate(r.keyframes):
        p = kf.position
        print(f"keyframe {k + 1}: part={kf.part!r} position=({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m "
              f"axis_mask={list(kf.axis_mask)} type=POSITION  [{kf.description}]")
    if r.ok:
        print(f"confidence: {r.confidence:.2f}")
    path = args.png or f"out/reason_{args.scene}.png"
    render_marked(si, r.keyframes, path, f"{args.instruction!r}: {r.error_code} {r.message}")
    print(f"wrote {path}")
    return 0 if r.ok else 1
