"""Ray is optional: without it everything but ``--ray`` works, and ``--ray`` names the extra.

Ray is hidden from a subprocess (``sys.modules["ray"] = None`` makes ``import ray`` fail as if it
were not installed), so these run whether or not Ray is installed here.
"""

from __future__ import annotations

import pathlib
import subprocess
import sys
import textwrap

ROOT = pathlib.Path(__file__).resolve().parent.parent


def run_without_ray(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter where ``import ray`` fails."""
    prelude = "import sys\nsys.modules['ray'] = None\n"
    return subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_label_and_study_work_without_ray() -> None:
    """The training modules import and label in one process with Ray absent."""
    res = run_without_ray("""
        import json
        from quadgain import _core
        from training import distributed, label, study
        spec = json.loads(_core.default_distribution()); spec["duration_s"] = 1.0
        out = label.generate("train", [0], distribution=spec, progress=False,
                             settings={"population": 4, "iterations": 1, "elite": 2, "futures": 1, "horizon": 3})
        assert len(out["alpha_star"]) > 0
        print("ok")
    """)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().endswith("ok")


def test_ray_flag_without_ray_names_the_extra(tmp_path: pathlib.Path) -> None:
    """``label.py --ray`` / ``study.py --ray`` fail before any work, naming ``quadgain[ray]``."""
    for script, args in (("training/label.py", ["--out", str(tmp_path / "x.npz")]),
                         ("training/study.py", ["--out", str(tmp_path / "study"), "--quick"])):
        res = run_without_ray(f"""
            import runpy, sys
            sys.argv = [{script!r}, *{args!r}, "--ray"]
            runpy.run_path({script!r}, run_name="__main__")
        """)
        assert res.returncode != 0
        assert "RayNotInstalledError" in res.stderr and "pip install 'quadgain[ray]'" in res.stderr, res.stderr
        assert not (tmp_path / "x.npz").exists()
