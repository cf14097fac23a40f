"""Child process of :mod:`zmpgait.render.video`: render one job file to MP4.

Usage: ``python -m zmpgait.render.worker JOB.npz OUT.mp4`` with ``MUJOCO_GL``
set. Exit code 0 on success; the last stderr line says what failed otherwise.
"""

from __future__ import annotations

import sys


def main(job_path: str, out_path: str) -> int:
    import imageio.v2 as imageio
    import mujoco
    import numpy as np

    job = np.load(job_path)
    model = mujoco.MjModel.from_xml_string(str(job["xml"]))
    data = mujoco.MjData(model)
    width, height = int(job["width"]), int(job["height"])
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # the backend's own error: missing library, no display
        print(f"cannot open an offscreen context: {exc}", file=sys.stderr)
        return 3
    camera = str(job["camera"])
    writer = imageio.get_writer(out_path, fps=float(job["fps"]), codec="libx264",
                                quality=7, macro_block_size=16)
    try:
        for q in job["qpos"]:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            writer.append_data(renderer.render())
    finally:
        writer.close()
        renderer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
