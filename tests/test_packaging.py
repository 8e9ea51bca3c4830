"""The training package as installed: its command lines resolve, and its light parts stay light.

``[project.scripts]`` (pyproject.toml) names each command's ``module:function``; every one must
import and print its help. ``make demo`` installs numpy and matplotlib only and runs
``python -m training.figures`` from the checkout, so ``training`` and ``training.figures`` must
import with torch, stable-baselines3, Ray and even ``quadgain`` absent. An editable install
(``maturin develop``) finds the package through the link ``envs/training``.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import subprocess
import sys
import textwrap
import tomllib

import pytest

from conftest import ROOT

SCRIPTS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]


@pytest.mark.parametrize("command", sorted(SCRIPTS))
def test_every_command_resolves_and_prints_its_help(command: str) -> None:
    module_name, _, function = SCRIPTS[command].partition(":")
    main = getattr(importlib.import_module(module_name), function)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    assert out.getvalue().startswith(f"usage: {command} "), out.getvalue()[:200]


def test_every_cli_module_is_a_command() -> None:
    """Each module of training/cli/ (but the shared arguments) is declared in [project.scripts]."""
    modules = {p.stem for p in (ROOT / "training" / "cli").glob("*.py")} - {"__init__", "args"}
    declared = {target.partition(":")[0] for target in SCRIPTS.values()}
    assert {f"training.cli.{m}" for m in modules} <= declared


def test_figures_need_neither_torch_nor_quadgain(tmp_path) -> None:
    """``make demo``'s path: the package and its figures import with only numpy + matplotlib."""
    code = textwrap.dedent("""
        import runpy, sys
        for name in ("torch", "stable_baselines3", "ray", "quadgain", "tqdm", "yaml", "safetensors"):
            sys.modules[name] = None  # `import name` now fails as if it were not installed
        import training, training.figures
        sys.argv = ["quadgain-figures", sys.argv[1]]
        runpy.run_module("training.figures", run_name="__main__", alter_sys=True)
    """)
    res = subprocess.run([sys.executable, "-c", code, str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    # no rows.json in an empty folder: the command's own error, not an ImportError
    assert res.returncode == 2, res.stderr
    assert "rows.json not found" in res.stderr and "Error" not in res.stderr, res.stderr


def test_editable_installs_find_the_package_through_envs() -> None:
    """maturin's editable install puts envs/ on sys.path; envs/training links to training/."""
    link = ROOT / "envs" / "training"
    assert link.is_symlink() and link.resolve() == (ROOT / "training").resolve()
