"""The static site (``aero-bench site``): built from the repository and the shipped leaderboard JSON, every
internal link resolves, the leaderboard page holds the published numbers and the paper's; then the same
site in headless Chromium (Debian's package, driven by Playwright through the system browser): every policy
row with its numbers, sorting, the condition selector, the policy selector, no console errors, every link of
every page, and a screenshot of the leaderboard page saved to ``results/test-artifacts/site/leaderboard.png``
(or ``$AERO_SITE_ARTIFACTS``).  Without Playwright or a Chromium the browser tests are skipped, saying why."""

from __future__ import annotations

import html.parser
import json
import os
import re
import shutil
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

from aero_env.stats import format_interval

from aero_bench.cli import main as aero_bench
from aero_bench.leaderboard.paper import PAPER_TABLES, paper_row
from aero_bench.leaderboard.publish import latest_published
from aero_bench.site import build_site
from aero_bench.site.leaderboard_data import load_published, vehicle_summaries

from leaderboard_helpers import TINY, write_suite

ROOT = Path(__file__).resolve().parent.parent
ARTIFACTS = Path(os.environ.get("AERO_SITE_ARTIFACTS", ROOT / "results" / "test-artifacts" / "site"))


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    return build_site(out, repo=ROOT, log=lambda _: None)


class _Refs(html.parser.HTMLParser):
    """The ids and the URLs (a/href, img/src, link/href, script/src) of one page."""

    def __init__(self):
        super().__init__()
        self.ids, self.urls = set(), []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        key = {"a": "href", "img": "src", "link": "href", "script": "src"}.get(tag)
        if key and a.get(key):
            self.urls.append((tag, a[key]))


def _refs(path: Path) -> _Refs:
    r = _Refs()
    r.feed(path.read_text(encoding="utf-8"))
    return r


def _cell(value: float, fmt: str) -> str:
    """``value`` as the page prints it (no "-0.00" from round-off: ``aero_env.stats.format_interval``)."""
    return format_interval({"point": value, "n": 1}, fmt)


def _embedded(path: Path) -> dict:
    m = re.search(r'<script type="application/json" id="page-data">(.*?)</script>', path.read_text(encoding="utf-8"),
                  re.S)
    return json.loads(m.group(1))


# --- the build ------------------------------------------------------------------------------------

def test_the_site_reads_the_latest_published_leaderboard(site):
    assert site["results"] == latest_published(ROOT / "docs" / "results")
    for page in ("index.html", "leaderboard.html", "reference.html", "changelog.html", "examples/index.html",
                 "docs/model.html", "docs/model_notes.html", "docs/baselines.html", "docs/architecture.html",
                 "docs/full_car.html", "docs/leaderboard.html"):
        assert (site["out"] / page).is_file(), page
    assert not site["warnings"], site["warnings"]


def test_every_internal_link_resolves_and_nothing_is_fetched_from_outside(site):
    out = site["out"]
    pages = sorted(out.rglob("*.html"))
    refs = {p: _refs(p) for p in pages}
    broken, external = [], []
    for page, r in refs.items():
        for tag, url in r.urls:
            parts = urlsplit(url)
            if parts.scheme or url.startswith("//"):
                if tag != "a":
                    external.append(f"{page.relative_to(out)}: <{tag}> {url}")
                continue
            target = (page.parent / unquote(parts.path)).resolve() if parts.path else page
            if not target.is_file() or out.resolve() not in target.parents:
                broken.append(f"{page.relative_to(out)}: {url}")
            elif parts.fragment and target.suffix == ".html" and parts.fragment not in refs[target].ids:
                broken.append(f"{page.relative_to(out)}: {url} (no id {parts.fragment!r})")
    assert not broken, "broken links:\n" + "\n".join(broken)
    assert not external, "resources loaded from outside the site:\n" + "\n".join(external)
    n_links = sum(len(r.urls) for r in refs.values())
    assert n_links > 200 and len(pages) >= 20


def test_the_leaderboard_page_holds_the_published_numbers_and_the_papers(site):
    data = load_published(site["results"])
    view = _embedded(site["out"] / "leaderboard.html")
    assert view == json.loads(json.dumps(site["leaderboard"]))
    for (vid, env_id, summary), v in zip(vehicle_summaries(data), view["vehicles"], strict=True):
        assert v["id"] == vid and v["env_id"] == env_id
        assert {r["name"] for r in v["rows"]} == set(summary["policies"])
        for r in v["rows"]:
            s = summary["policies"][r["name"]]
            assert r["values"]["road_holding_improvement_pct"][0] == s["road_holding_improvement_pct"]["point"]
            assert r["values"]["score"] == [s["score"]["point"], s["score"]["lo"], s["score"]["hi"]]
            assert r["policy_id"] == data["provenance"]["policies"][r["name"]]["policy_id"]
        conds = {c["id"]: c for c in data["layout"][vid]["conditions"]}
        for t in v["tables"]:
            assert t["paper_table"] in PAPER_TABLES
            vary = PAPER_TABLES[t["paper_table"]]["vary"]
            for c in t["conditions"]:
                assert c["paper"] == list(paper_row(t["paper_table"], conds[c["id"]][vary]))
        assert v["figures"]["tradeoff"] and v["figures"]["score"]
    assert view["run"]["commit"] == data["provenance"]["commit"]


def test_the_shipped_json_and_report_are_one_run(site):
    """docs/results' published JSON and Markdown report come from the same run (neither edited by hand)."""
    data = load_published(site["results"])
    report = (site["results"].parent / data["files"]["markdown"]).read_text(encoding="utf-8")
    for _, _, summary in vehicle_summaries(data):
        for name, s in summary["policies"].items():
            cells = [format_interval(s[k], f) for k, f in (("road_holding_improvement_pct", "{:+.2f}"),
                                                             ("comfort_improvement_pct", "{:+.2f}"),
                                                             ("power_rms_w", "{:.1f}"))]
            assert " | ".join(cells) in report, f"{name}: {cells} not in the report"
    for name in data["files"]["figures"].values():
        assert (site["results"].parent / name).is_file()


def test_the_reference_is_generated_from_the_docstrings(site):
    import inspect

    from aero_env.config import make_config

    text = (site["out"] / "reference.html").read_text(encoding="utf-8")
    for env_id in ("AeroQuarterCar-v0", "AeroQuarterCarDamper-v0", "AeroFullCar-v0"):
        assert env_id in text
    for name in inspect.signature(make_config).parameters:
        if name != "unknown":
            assert f"<code>{name}</code>" in text, name
    for key in ("road_holding_improvement_pct", "damper_power_mean_w", "heave_accel_rms",
                "Box(-1.0, 1.0, (4,), float32)"):
        assert key in text, key
    assert "id=\"version-history\"" in text and "v0: initial version" in text
    assert "(undocumented)" not in text


def test_a_leaderboard_run_then_a_site_build_shows_the_new_numbers(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    suite = write_suite(tmp_path, TINY)
    assert aero_bench(["leaderboard", "--suite", str(suite), "--only", "--policy", "lqg", "--no-shipped",
                       "--out", "run", "--publish", "pub"]) == 0
    published = tmp_path / "pub" / "leaderboard_v900.json"
    assert latest_published(tmp_path / "pub") == published
    text = published.read_text(encoding="utf-8")
    assert str(tmp_path) not in text  # portable: no machine path
    assert aero_bench(["site", "--out", "site", "--repo", str(ROOT), "--results", str(published)]) == 0
    summary = json.loads(text)["summary"]
    view = _embedded(tmp_path / "site" / "leaderboard.html")
    (v,) = view["vehicles"]
    rows = {r["name"]: r for r in v["rows"]}
    assert set(rows) == {"passive", "lqg"}
    assert rows["lqg"]["values"]["road_holding_improvement_pct"][0] == \
        summary["policies"]["lqg"]["road_holding_improvement_pct"]["point"]
    assert view["suite"]["name"] == "tiny-test" and view["suite"]["version"] == 900
    assert v["headroom_reference"] is None and rows["lqg"]["values"]["headroom"] is None  # (no ceiling here)


def test_bad_inputs_are_refused_naming_the_option(tmp_path, capsys):
    assert aero_bench(["site", "--out", str(tmp_path / "s"), "--repo", str(ROOT), "--results",
                       str(tmp_path / "none.json")]) == 2
    assert "--results" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"provenance": {}, "summary": {}}))
    assert aero_bench(["site", "--out", str(tmp_path / "s"), "--repo", str(ROOT), "--results", str(bad)]) == 2
    assert "not a published leaderboard" in capsys.readouterr().err
    assert aero_bench(["site", "--out", str(tmp_path / "s"), "--repo", str(tmp_path)]) == 2
    assert "--repo" in capsys.readouterr().err


# --- in a real browser ----------------------------------------------------------------------------

def _chromium() -> str | None:
    env = os.environ.get("CHROMIUM")
    if env:
        return env
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("the browser tests need Playwright (pip install -c constraints.txt -e '.[test]')")
    exe = _chromium()
    if exe is None:
        pytest.skip("no Chromium found (apt-get install -y chromium; or set CHROMIUM to a Chromium executable)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, headless=True)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    pg = browser.new_page(viewport={"width": 1400, "height": 1000})
    errors: list[str] = []
    pg.on("console", lambda m: errors.append(f"console.{m.type}: {m.text}") if m.type in ("error", "warning") else None)
    pg.on("pageerror", lambda e: errors.append(f"page error: {e}"))
    pg.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    pg.errors = errors
    yield pg
    pg.close()


def _open_leaderboard(page, site):
    page.goto((site["out"] / "leaderboard.html").as_uri())
    page.wait_for_selector("body[data-ready='1']", timeout=10_000)


def _order(page, vid: str) -> list[str]:
    return page.eval_on_selector_all(f"#board-{vid} tbody tr", "rows => rows.map(r => r.dataset.policy)")


def test_browser_every_policy_row_is_shown_with_its_numbers(page, site):
    _open_leaderboard(page, site)
    data = load_published(site["results"])
    for vid, _, summary in vehicle_summaries(data):
        rows = page.eval_on_selector_all(f"#board-{vid} tbody tr", "rows => rows.map(r => r.innerText)")
        assert len(rows) == len(summary["policies"])
        for name, s in summary["policies"].items():
            row = next((t for t in rows if t.split("\t")[1].split()[0] == name), None)
            assert row is not None, f"{vid}: no row for {name}"
            for key, fmt in (("road_holding_improvement_pct", "{:+.2f}"), ("comfort_improvement_pct", "{:+.2f}"),
                             ("power_rms_w", "{:.1f}")):
                cell = _cell(s[key]["point"], fmt)
                assert cell in row, f"{vid} {name}: {key} {cell} not in {row!r}"
        assert page.is_visible(f"#vehicle-{vid} img[src*='tradeoff']")
    loaded = page.eval_on_selector_all("img", "imgs => imgs.map(i => i.complete && i.naturalWidth > 0)")
    assert loaded and all(loaded), "an image of the leaderboard page did not load"
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "leaderboard.png"), full_page=True)
    assert (ARTIFACTS / "leaderboard.png").stat().st_size > 10_000
    assert not page.errors, page.errors


def test_browser_sorting_by_a_column_changes_the_order(page, site):
    _open_leaderboard(page, site)
    v = site["leaderboard"]["vehicles"][0]
    ranked = _order(page, v["id"])
    assert ranked == [r["name"] for r in v["rows"]]
    head = f"#board-{v['id']} th[data-key='comfort_improvement_pct'] button"
    page.click(head)
    by_comfort = _order(page, v["id"])
    expect = sorted(v["rows"], key=lambda r: -r["values"]["comfort_improvement_pct"][0])
    assert by_comfort == [r["name"] for r in expect] and by_comfort != ranked
    assert page.get_attribute(f"#board-{v['id']} th[data-key='comfort_improvement_pct']", "aria-sort") == "descending"
    page.click(head)
    assert _order(page, v["id"]) == by_comfort[::-1] or _order(page, v["id"]) == [r["name"] for r in expect[::-1]]
    page.click(f"#board-{v['id']} th[data-key='name'] button")
    assert _order(page, v["id"]) == sorted(ranked, key=str)
    assert not page.errors, page.errors


def test_browser_choosing_a_condition_changes_what_is_shown(page, site):
    _open_leaderboard(page, site)
    for v in site["leaderboard"]["vehicles"]:
        sel, table = f"#cond-{v['id']}", f"#cond-table-{v['id']}"
        before = page.inner_text(table)
        t = v["tables"][-1]
        c = t["conditions"][-1]  # (another table's last condition than the first option)
        page.select_option(sel, f"{t['id']}/{c['id']}")
        after = page.inner_text(table)
        assert after != before
        assert c["label"] in after and t["title"] in after
        paper = page.inner_text(f"{table} tr.paper")
        assert f"{c['paper'][0]:+.2f}" in paper and f"{c['paper'][2]:.0f}" in paper
        for r in v["rows"]:
            rh = r["conditions"][c["id"]]["road_holding_improvement_pct"][0]
            assert _cell(rh, "{:+.2f}") in page.inner_text(f"{table} tr[data-policy='{r['name']}']")
        name = v["rows"][-1]["name"]
        page.select_option(f"#policy-{v['id']}", name)
        assert v["rows"][-1]["policy_id"] in page.inner_text(f"#policy-detail-{v['id']}")
    assert not page.errors, page.errors


def test_browser_every_link_of_every_page_resolves_without_console_errors(page, site):
    out = site["out"].resolve()
    pages = sorted(out.rglob("*.html"))
    ids: dict[Path, set[str]] = {}
    links: list[tuple[Path, str]] = []
    for p in pages:
        page.goto(p.as_uri())
        ids[p] = set(page.eval_on_selector_all("[id]", "els => els.map(e => e.id)"))
        links += [(p, u) for u in page.eval_on_selector_all("a[href], img[src]",
                                                             "els => els.map(e => e.href || e.src)")]
    broken = []
    for p, url in links:
        parts = urlsplit(url)
        if parts.scheme != "file":
            continue
        target = Path(unquote(parts.path))
        if not target.is_file() or out not in target.parents:
            broken.append(f"{p.relative_to(out)} -> {url}")
        elif parts.fragment and target.suffix == ".html" and unquote(parts.fragment) not in ids.get(target, set()):
            broken.append(f"{p.relative_to(out)} -> {url} (no such id)")
    assert not broken, "broken links:\n" + "\n".join(broken)
    assert len(links) > 200
    assert not page.errors, page.errors
