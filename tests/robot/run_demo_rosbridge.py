"""``ergoglove demo --robot rosbridge://...`` against the test rosbridge server (the
simulated Baxter behind Baxter's topics, in its own process, its arm holding the box at
the demo scene's hold pose, as the first-run checklist asks of a real arm). Not a test:
it takes the demo's wall time (about a minute). ``make demo-rosbridge``.

    python tests/robot/run_demo_rosbridge.py OUT_DIR [demo options...]
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from rosbridge_sim_server import RosbridgeSimProcess  # noqa: E402

from ergoglove.demo import DEFAULT_SEED, _person_of  # noqa: E402
from ergoglove.experiment import SessionSpec, StudyConfig, build_session  # noqa: E402
from ergoglove.sim.study import full_tasks  # noqa: E402


def main() -> int:
    if len(sys.argv) < 2:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    out, extra = sys.argv[1], sys.argv[2:]
    height, sex = _person_of(DEFAULT_SEED)
    cfg = StudyConfig(participants=1, trials=1, seed=DEFAULT_SEED, tasks=full_tasks())
    scene = build_session(SessionSpec(0, 0, "robot_assisted", 0, height, sex), cfg)  # type: ignore[arg-type]
    server = RosbridgeSimProcess(scene.robot.limb.q)
    try:
        rc = subprocess.run([sys.executable, "-m", "ergoglove.cli", "demo", "--headless",
                             "--robot", server.url, "--out", out, *extra], check=False).returncode
        snap = server.snapshot()
        print(f"at the robot: {snap['commands']} joint commands, {len(snap['images'])} "
              f"head-screen images")
        return rc
    finally:
        server.close()


if __name__ == "__main__":
    sys.exit(main())
