"""The built wheel holds every module, installs into a fresh virtual environment and plans a scene;
the command line starts without loading the heavy dependencies.

The editable install that the tests run under would hide a module missing from the wheel, so the
wheel is built from this checkout, installed into a new venv (``--no-deps``: the dependencies are
taken from this environment's site-packages through a ``.pth`` line, which does not run this
environment's editable-install hook) and run from a folder outside the checkout.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    (whl,) = out.glob("mcdpr_ompl-*.whl")
    return whl


def test_wheel_holds_every_module(wheel):
    source = {p.relative_to(ROOT).as_posix() for p in (ROOT / "mcdpr_ompl").rglob("*.py")}
    assert "mcdpr_ompl/sampling/solve.py" in source            # a subpackage: the case a fixed list misses
    scenes = {p.relative_to(ROOT).as_posix() for p in (ROOT / "mcdpr_ompl" / "scenes").rglob("*.toml")}
    assert len(scenes) >= 5 and any("/hard/" in s for s in scenes)
    with zipfile.ZipFile(wheel) as z:
        packed = set(z.namelist())
    assert source - packed == set()
    assert scenes - packed == set()                             # the shipped scenes are package data


def test_wheel_installs_and_plans_a_scene(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q", str(wheel)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (Path(site) / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    code = ("import sys, mcdpr_ompl; from mcdpr_ompl import plan_scene, PlanOptions\n"
            f"assert mcdpr_ompl.__file__.startswith({str(env_dir)!r}), mcdpr_ompl.__file__\n"
            "from mcdpr_ompl.scenes import path\n"
            "p = plan_scene(path('open_floor'), PlanOptions(seed=0, timings=False))\n"
            "import mcdpr_ompl.sampling.solve\n"
            "print(len(p.samples), p.stats.validated)\n")
    r = subprocess.run([str(py), "-c", code], cwd=work, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    n, validated = r.stdout.split()
    assert int(n) > 100 and validated == "True"
    mcdpr = env_dir / "bin" / "mcdpr"
    out = work / "plan.json"
    r = subprocess.run([str(mcdpr), "plan", str(ROOT / "scenes" / "open_floor.toml"), "--planner", "ompl",
                        "--iterations", "500", "--plan-out", str(out), "--quiet"], cwd=work, env=env,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert out.is_file()


@pytest.mark.parametrize("argv", [["--help"], ["replay", "--help"], ["plan", "--help"], ["check", "--help"]])
def test_command_line_starts_without_heavy_imports(argv):
    code = ("import sys\nfrom mcdpr_ompl.cli import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'ompl', 'scipy', 'shapely', 'rerun', 'matplotlib', 'numba'}))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_only_the_kernels_module_imports_numba():
    importers = []
    for path in (ROOT / "mcdpr_ompl").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        if any(line.lstrip().startswith(("import numba", "from numba")) for line in text.splitlines()):
            importers.append(path.relative_to(ROOT / "mcdpr_ompl").as_posix())
    assert importers == ["_kernels.py"]


def test_only_the_sampling_package_imports_ompl():
    importers = []
    for path in (ROOT / "mcdpr_ompl").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        if any(line.lstrip().startswith(("import ompl", "from ompl")) for line in text.splitlines()):
            importers.append(path.relative_to(ROOT / "mcdpr_ompl").parts[0])
    assert importers and set(importers) == {"sampling"}


#: The layers of docs/CONTRACTS.md, bottom first: a module may import from earlier layers and from
#: modules before it in its own layer.
LAYERS = [
    ["errors", "robot", "_kernels", "motion", "scenes"],
    ["options"],
    ["statics", "scene", "geometry", "waypoints", "timing"],
    ["evaluator", "validation"],
    ["planfile", "plan", "task", "random_scene"],
    ["greedy", "platform_path", "placement", "smoothing", "optimise"],
    ["greedy_planner", "sampling"],
    ["pipeline"],
    ["recording", "plotting", "trajectory", "quality", "campaign", "compare"],
    ["cli", "__init__"],
]


def test_imports_point_down_the_layers():
    import ast
    rank = {m: (i, j) for i, layer in enumerate(LAYERS) for j, m in enumerate(layer)}
    pkg = ROOT / "mcdpr_ompl"
    modules = {p.relative_to(pkg).parts[0].removesuffix(".py") for p in pkg.glob("*")
               if p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists())}
    assert modules == set(rank), "a module is missing from LAYERS (and from docs/CONTRACTS.md)"
    wrong = []
    for path in pkg.rglob("*.py"):
        top = path.relative_to(pkg).parts[0].removesuffix(".py")
        depth = len(path.relative_to(pkg).parts) - 1          # 1 inside sampling/
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom) or node.level == 0:
                continue
            if node.level <= depth:                             # within the subpackage
                continue
            target = (node.module or "").split(".")[0]
            names = [target] if target else [a.name for a in node.names]
            for name in names:
                if name in rank and name != top and rank[name] >= rank[top] and top != "__init__":
                    wrong.append(f"{path.relative_to(ROOT)}: imports {name}")
    assert wrong == []


def test_the_readme_python_snippet_runs_from_any_folder(tmp_path):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## Python API"):text.index("## Layout")]
    blocks = section.split("```python")[1:]
    assert len(blocks) == 2
    code = "\n".join(b[:b.index("```")] for b in blocks)
    # the second block's verification: the plan passes with the clearance it records
    code += "\nassert rep.ok and c > 0 and plan.stats.extra['quality']['mu_min'] == plan.stats.mu_min\n"
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                       env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    for name in ("paper_fig4.json", "paper_fig4.csv", "paper_fig4.png", "paper_fig4.rrd"):
        assert (tmp_path / name).stat().st_size > 0, name
