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
        from training import study
        from training.data import labels
        from training.distributed import shards
        spec = json.loads(_core.default_distribution()); spec["duration_s"] = 1.0
        out = labels.generate("train", [0], distribution=spec, progress=False,
                             settings={"population": 4, "iterations": 1, "elite": 2, "futures": 1, "horizon": 3})
        assert len(out["alpha_star"]) > 0
        print("ok")
    """)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().endswith("ok")


def test_ray_flag_without_ray_names_the_extra(tmp_path: pathlib.Path) -> None:
    """``quadgain-label --ray`` / ``quadgain-study --ray`` fail before any work, naming ``quadgain[ray]``."""
    for module, args in (("training.cli.label", ["--out", str(tmp_path / "x.npz")]),
                         ("training.cli.study", ["--out", str(tmp_path / "study"), "--quick"])):
        res = run_without_ray(f"""
            import runpy, sys
            sys.argv = [{module!r}, *{args!r}, "--ray"]
            runpy.run_module({module!r}, run_name="__main__", alter_sys=True)
        """)
        assert res.returncode != 0
        assert "RayNotInstalledError" in res.stderr and "pip install 'quadgain[ray]'" in res.stderr, res.stderr
        assert not (tmp_path / "x.npz").exists()
