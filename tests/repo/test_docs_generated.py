"""Generated reference pages are current, and every link of the documentation resolves.

docs/cli.md and docs/observation.md are written by tools/regenerate/gen_docs.py from the
argument parser and the observation structure; regenerating them must give the committed text. Every
image and relative link in README.md and docs/*.md must name a file (or folder) in git, so
that nothing the documentation shows is a broken image on a fresh clone.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
from pathlib import Path

import pytest

from capsule_gym import ENV_ID

ROOT = Path(__file__).resolve().parents[2]


def _gen():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(
        "gen_docs", ROOT / "tools" / "regenerate" / "gen_docs.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("page", ["docs/cli.md", "docs/observation.md", "README.md"])
def test_generated_page_is_current(page: str) -> None:
    text = _gen().PAGES[page]()
    assert (ROOT / page).read_text() == text, \
        f"{page} is out of date: run python tools/regenerate/gen_docs.py"


def test_cli_page_has_every_command_and_option() -> None:
    """Independent of the generator's own loop: every sub-command name and every visible
    option string of the parser appears in the page."""
    import argparse

    from capsule_gym.cli import build_parser

    text = (ROOT / "docs" / "cli.md").read_text()
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, sp in sub.choices.items():
        assert f"## capsule-gym {name}\n" in text
        for a in sp._actions:
            if a.help != argparse.SUPPRESS:
                for opt in a.option_strings:
                    assert opt in text, (name, opt)


def test_observation_page_matches_the_env() -> None:
    """The sizes the page states are the env's observation space (an env built, not the
    structure the page is generated from)."""
    import gymnasium as gym

    import capsule_gym  # noqa: F401

    text = (ROOT / "docs" / "observation.md").read_text()
    for mode in ("full", "sensors", "full_preview", "sensors_preview"):
        env = gym.make(ENV_ID, observation=mode, duration_s=0.1)
        n = env.observation_space.shape[0]
        env.close()
        assert f"## `{mode}` ({n} values)" in text


_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def _tracked() -> set[str]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.splitlines()
    files = set(out)
    dirs = {str(Path(f).parents[i]) for f in out for i in range(len(Path(f).parents) - 1)}
    return files | dirs


def relative_links(md: Path) -> list[str]:
    """Targets of the Markdown links and images in ``md`` that are relative paths (no
    scheme, no pure #anchor), resolved from ``md``'s folder, relative to the repository."""
    out = []
    for target in _LINK.findall(md.read_text()):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        path = (md.parent / target.split("#")[0]).resolve()
        try:
            out.append(str(path.relative_to(ROOT)))
        except ValueError:
            out.append(str(path))  # points outside the repository: reported as missing
    return out


def test_link_finder_sees_images_links_and_skips_urls(tmp_path: Path) -> None:
    md = ROOT / "docs" / "_probe.md"
    md.write_text("![a](../results/x.png) [b](cli.md#top) [c](https://x.org/y) [d](#here)\n")
    try:
        assert relative_links(md) == ["results/x.png", "docs/cli.md"]
    finally:
        md.unlink()


@pytest.mark.parametrize("page", ["README.md", *sorted(
    str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))])
def test_every_relative_link_is_in_git(page: str) -> None:
    tracked = _tracked()
    missing = [t for t in relative_links(ROOT / page) if t not in tracked]
    assert not missing, f"{page} links to files not in git: {missing}"


def test_readme_counts_the_claims_that_hold() -> None:
    """The README's "N of its 8 claims hold (...) and M do not (...)" is the count of
    results/reproduction/summary.json, the file `capsule-gym reproduce` writes."""
    import json
    import re

    claims = json.loads((ROOT / "results" / "reproduction" / "summary.json").read_text())[
        "claims"]
    held = [c["claim"] for c in claims if c["holds"]]
    missed = [c["claim"] for c in claims if not c["holds"]]
    text = " ".join((ROOT / "README.md").read_text().split())
    m = re.search(r"(\d+) of its (\d+) claims hold \(([^)]*)\) and (\d+) do not \(([^)]*)\)",
                  text)
    assert m is not None
    assert (int(m[1]), int(m[2]), int(m[4])) == (len(held), len(claims), len(missed))
    assert m[5] == ", ".join(missed)
