"""Issue #28: the docs site (``make docs``, ``mkdocs.yml``) builds in strict mode, strict mode
really fails on a broken link, anchor or reference, and every public module, class and
function of standoff_mj is on some page of the API reference (so a new one cannot be
forgotten)."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "standoff_mj"
CONFIG = ROOT / "mkdocs.yml"
# The pages that render modules with mkdocstrings (``::: standoff_mj.x``).
API_PAGES = [*sorted((ROOT / "docs" / "api").glob("*.md")), ROOT / "docs" / "contracts.md"]
_DIRECTIVE = re.compile(r"^::: *(\S+)", re.MULTILINE)


def _mkdocs_build(config: Path, site_dir: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config),
         "--site-dir", str(site_dir)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def _public_modules() -> dict[str, Path]:
    """Every module of the package by dotted name, leaving out any whose path has a part
    starting with ``_`` (``_gl``, ``__main__``); a package is its ``__init__.py``."""
    out = {}
    for f in sorted(PACKAGE.rglob("*.py")):
        parts = list(f.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if not any(p.startswith("_") for p in parts):
            out[".".join(parts)] = f
    return out


def _public_definitions(path: Path) -> list[str]:
    """The classes and functions a module defines at top level (not imports), public by
    name: what the reference must show (the handler's filter is ``!^_``)."""
    tree = ast.parse(path.read_text())
    kinds = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
    return [n.name for n in tree.body if isinstance(n, kinds) and not n.name.startswith("_")]


def _documented_modules() -> set[str]:
    return {m for page in API_PAGES for m in _DIRECTIVE.findall(page.read_text())}


def test_every_public_module_is_on_an_api_page():
    modules = set(_public_modules())
    documented = _documented_modules()
    missing = sorted(modules - documented)
    assert not missing, f"add to a docs/api/*.md page (a `::: name` line): {missing}"
    unknown = sorted(documented - modules)
    assert not unknown, f"docs/api pages render modules that are not public ones: {unknown}"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    p = _mkdocs_build(CONFIG, out)
    assert p.returncode == 0, f"mkdocs build --strict failed:\n{p.stderr[-6000:]}"
    return out


def test_the_site_builds_in_strict_mode(site):
    for page in ("index.html", "getting-started/index.html", "scenario-keys/index.html",
                 "contracts/index.html", "api/sim/index.html"):  # fmt: skip
        assert (site / page).is_file(), page
    assert "guidance.radius" in (site / "scenario-keys" / "index.html").read_text()


def test_every_public_class_and_function_is_in_the_reference(site):
    """Read from the site's inventory (``objects.inv``): what was actually rendered."""
    from mkdocstrings import Inventory

    with open(site / "objects.inv", "rb") as f:
        rendered = set(Inventory.parse_sphinx(f))
    missing = [
        f"{name}.{obj}" if obj else name
        for name, path in _public_modules().items()
        for obj in ["", *_public_definitions(path)]
        if (f"{name}.{obj}" if obj else name) not in rendered
    ]
    assert not missing, f"not in the API reference: {missing}"


_GOOD = {
    "index.md": "# Home\n\n[Other](other.md), [its section](other.md#a-section), "
    "[atomic][standoff_mj.atomic].\n",
    "other.md": "# Other\n\n## A section\n\n::: standoff_mj.atomic\n",
}


@pytest.mark.parametrize(
    ("broken", "named"),
    [
        (None, None),  # the control: the same small site with nothing broken builds
        ("[missing page](missing.md)", "missing.md"),
        ("[missing anchor](other.md#no-such-section)", "#no-such-section"),
        ("[missing reference][standoff_mj.no_such_name]", "standoff_mj.no_such_name"),
        ("[outside the docs](../README.md)", "../README.md"),
    ],
)
def test_strict_mode_fails_on_a_broken_link(tmp_path, broken, named):
    """mkdocs.yml's settings (strict, validation, plugins) on a two-page site: a broken
    link, anchor, cross-reference or a link out of the docs folder fails the build."""
    config = yaml.safe_load(CONFIG.read_text())
    docs = tmp_path / "docs"
    docs.mkdir()
    for name, text in _GOOD.items():
        (docs / name).write_text(text)
    if broken is not None:
        with open(docs / "index.md", "a") as f:
            f.write(f"\n{broken}\n")
    config.pop("nav", None)
    config["docs_dir"] = str(docs)
    (plugin,) = [p for p in config["plugins"] if isinstance(p, dict) and "mkdocstrings" in p]
    plugin["mkdocstrings"]["handlers"]["python"]["paths"] = [str(ROOT)]
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(config))
    p = _mkdocs_build(tmp_path / "mkdocs.yml", tmp_path / "site")
    if broken is None:
        assert p.returncode == 0, p.stderr[-4000:]
    else:
        assert p.returncode != 0, f"strict mode let {broken!r} through:\n{p.stderr[-4000:]}"
        warnings = [line for line in p.stderr.splitlines() if line.startswith("WARNING")]
        assert any(named in w for w in warnings), p.stderr[-4000:]
