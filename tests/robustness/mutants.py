"""A small mutation check: deliberate faults that the tests of ``make test`` must catch.

    python tests/robustness/mutants.py [--only NAME] [--no-readme] [--keep]

Each mutant is one textual change to one source file (C or Python), the kind of slip the
suites exist for: a COBS 254-byte run decoded wrongly, a wrong CRC table entry, a CRC
checked on its low byte only, no CRC check, a response with the wrong sign, the stale-
data limit gone, the t_us wrap forgotten. The tracked tree is copied to a scratch
directory (the worktree is never edited), the unmutated copy must pass every subset
first, then each mutant is applied in the copy and its subset of the tests run: a FAST
targeted part of ``make test`` (a few test files, or one cmocka executable built under
ASan/UBSan). A mutant is caught when that subset fails. The table (mutant, where, what
caught it, caught or not, catch rate) goes between the MUTANTS markers of README.md.
``make mutants``; not part of ``make test``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
from common import replace_readme_block  # noqa: E402

BEGIN, END = "<!-- MUTANTS:BEGIN -->", "<!-- MUTANTS:END -->"
PY = sys.executable
PYTEST = [PY, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-p", "no:randomly"]


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str  # relative to the repository
    old: str  # must occur exactly once
    new: str
    tests: tuple[str, ...]  # pytest paths/node ids, or "c:<cmocka test executable>"


MUTANTS: tuple[Mutant, ...] = (
    Mutant("COBS: a 254-byte run followed by a zero (C decoder)", "firmware/core/eg_cobs.c",
           "if (code < 0xFF && i < len) {", "if (i < len) {",
           ("c:test_vectors",)),
    Mutant("CRC: one entry of the C table wrong", "firmware/core/eg_crc.c",
           "0x0000u, 0x1021u, 0x2042u,", "0x0000u, 0x1020u, 0x2042u,",
           ("c:test_vectors",)),
    Mutant("CRC: low byte only checked (C receiver)", "firmware/core/eg_frame.c",
           "if (eg_crc16(EG_CRC16_INIT, rx->buf, flen - 2) != want) {",
           "if ((eg_crc16(EG_CRC16_INIT, rx->buf, flen - 2) & 0xFFu) != (want & 0xFFu)) {",
           ("c:test_vectors", "c:test_glove")),
    Mutant("CRC: low byte only checked (host receiver)", "host/ergoglove/protocol/framing.py",
           "if crc_hqx(fr[:-2], 0xFFFF) != fr[-2] | (fr[-1] << 8):  # rule 4",
           "if (crc_hqx(fr[:-2], 0xFFFF) & 0xFF) != fr[-2]:  # rule 4",
           ("tests/protocol/test_vectors.py", "tests/robustness/test_fuzz_decoders.py")),
    Mutant("CRC: no check at all (host receiver)", "host/ergoglove/protocol/framing.py",
           "if crc_hqx(fr[:-2], 0xFFFF) != fr[-2] | (fr[-1] << 8):  # rule 4",
           "if False:  # rule 4",
           ("tests/protocol/test_vectors.py", "tests/robustness/test_fuzz_decoders.py")),
    Mutant("response: upper-arm sagittal move towards the worker",
           "host/ergoglove/assistant/causes.py",
           "translation_m=(0.0, -a * math.sin(al), -a * (1 - math.cos(al)))",
           "translation_m=(0.0, a * math.sin(al), -a * (1 - math.cos(al)))",
           ("tests/ergonomics/test_assistant.py",)),
    Mutant("robot: stale-data limit not applied", "host/ergoglove/robot/safety.py",
           "if age > config.max_data_age_s:", "if age > 1e9 * config.max_data_age_s:",
           ("tests/robot/test_safety.py",)),
    Mutant("stream: t_us wrap at 2^32 not unwrapped", "host/ergoglove/stream/tracker.py",
           "self._t_base += T_MOD", "self._t_base += 0",
           ("tests/host/test_stream.py",)),
)


def copy_tree(dst: Path) -> None:
    """The tracked files as they are in the worktree now (edits included), nothing built."""
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z", "--cached", "--others",
                            "--exclude-standard"], check=True, capture_output=True).stdout
    for rel in filter(None, files.decode().split("\0")):
        src = ROOT / rel
        if not src.is_file():
            continue  # deleted in the worktree
        out = dst / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, out)


# The venv's editable install (scikit-build-core) puts a finder in front of sys.path that
# maps ``ergoglove`` to the checkout it was installed from, so PYTHONPATH alone imported the
# unmutated package (check_imports_copy caught it on a fresh venv). This sitecustomize, first
# on the copy's PYTHONPATH, drops that finder in every process the tests start.
SITECUSTOMIZE = """import sys
sys.meta_path[:] = [f for f in sys.meta_path
                    if type(f).__name__ != "ScikitBuildRedirectingFinder"]
"""


class Runner:
    def __init__(self, tree: Path, site: Path) -> None:
        self.tree = tree
        self.build = tree / "build" / "mutants"
        site.mkdir(parents=True, exist_ok=True)
        (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
        self.env = dict(os.environ, PYTHONPATH=os.pathsep.join((str(site), str(tree / "host"))),
                        PYTHONDONTWRITEBYTECODE="1")
        self.configured = False

    def _c(self, exe: str) -> bool:
        if not self.configured:
            subprocess.run(["cmake", "-S", str(self.tree / "firmware"), "-B", str(self.build),
                            "-DCMAKE_BUILD_TYPE=Debug", "-DEG_SANITIZE=ON"],
                           check=True, capture_output=True)
            self.configured = True
        b = subprocess.run(["cmake", "--build", str(self.build), "-j2", "--target", exe],
                           capture_output=True)
        if b.returncode != 0:
            return False  # a mutant that does not compile counts as caught (-Werror)
        r = subprocess.run([str(self.build / exe)], capture_output=True, cwd=self.build)
        return r.returncode == 0

    def passes(self, tests: tuple[str, ...]) -> bool:
        py = [t for t in tests if not t.startswith("c:")]
        ok = all(self._c(t[2:]) for t in tests if t.startswith("c:"))
        if ok and py:
            r = subprocess.run(PYTEST + py, cwd=self.tree, env=self.env, capture_output=True)
            ok = r.returncode == 0
        return ok

    def check_imports_copy(self) -> None:
        r = subprocess.run([PY, "-c", "import ergoglove; print(ergoglove.__file__)"],
                           cwd=self.tree, env=self.env, capture_output=True, text=True,
                           check=True)
        if not r.stdout.strip().startswith(str(self.tree)):
            raise SystemExit(f"mutants: the copy's package is not the one imported: {r.stdout}")


def run(mutants: tuple[Mutant, ...], keep: bool) -> list[tuple[Mutant, bool, float]]:
    tmp = Path(tempfile.mkdtemp(prefix="ergoglove-mutants-"))
    results: list[tuple[Mutant, bool, float]] = []
    try:
        tree = tmp / "tree"
        copy_tree(tree)
        r = Runner(tree, tmp / "site")
        r.check_imports_copy()
        for m in mutants:  # each mutation must apply to today's code, exactly once
            n = (tree / m.path).read_text().count(m.old)
            if n != 1:
                raise SystemExit(f"mutants: {m.name}: the text to mutate occurs {n} times "
                                 f"in {m.path} (update the mutant)")
        subsets = sorted({m.tests for m in mutants})
        for s in subsets:  # a mutant is only caught if the same tests pass without it
            if not r.passes(s):
                raise SystemExit(f"mutants: the unmutated tree fails {' '.join(s)}")
        for m in mutants:
            f = tree / m.path
            original = f.read_text()
            f.write_text(original.replace(m.old, m.new))
            t0 = time.monotonic()
            caught = not r.passes(m.tests)
            dt = time.monotonic() - t0
            f.write_text(original)
            print(f"{'caught' if caught else 'SURVIVED'}: {m.name} ({dt:.0f} s)", flush=True)
            results.append((m, caught, dt))
    finally:
        if keep:
            print(f"mutants: scratch tree kept in {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    return results


def table(results: list[tuple[Mutant, bool, float]]) -> str:
    caught = sum(c for _, c, _ in results)
    lines = ["## Mutation check", "",
             f"Deliberate faults that `make test` must catch: **{caught} of {len(results)} "
             f"caught** ({100 * caught / max(len(results), 1):.0f} %). Produced by "
             "`make mutants` (`tests/robustness/mutants.py`), which applies each fault to a "
             "copy of the tree and runs the fast subset of `make test` named here.", "",
             "| fault | file | caught by | result |", "|---|---|---|---|"]
    for m, c, _ in results:
        by = ", ".join(f"`{t[2:]}` (cmocka, ASan+UBSan)" if t.startswith("c:") else f"`{t}`"
                       for t in m.tests)
        lines.append(f"| {m.name} | `{m.path}` | {by} | {'caught' if c else '**survived**'} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="run the mutants whose name contains this")
    ap.add_argument("--no-readme", action="store_true")
    ap.add_argument("--keep", action="store_true", help="keep the scratch tree")
    a = ap.parse_args()
    chosen = tuple(m for m in MUTANTS if not a.only or a.only.lower() in m.name.lower())
    if not chosen:
        print(f"mutants: none matches {a.only!r}", file=sys.stderr)
        return 2
    results = run(chosen, a.keep)
    t = table(results)
    print(t)
    if not a.no_readme and not a.only:
        replace_readme_block(BEGIN, END, t)
    return 0 if all(c for _, c, _ in results) else 1


if __name__ == "__main__":
    sys.exit(main())
