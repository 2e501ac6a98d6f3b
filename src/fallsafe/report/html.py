"""One self-contained HTML page for a training run or an evaluation: `fallsafe report`.

The page reads what the folder holds and shows, in this order: the manifest (method, task,
seed, steps, wall time, versions, metrics, config); the learning curve (curve.json); a
stability region (region.json, overlaid with any baselines given) or several
(regions.json); a gait validation (gait.json and its plots); the videos (videos.json's
boundary pushes and any other .mp4); the remaining PNG figures. Figures and videos are
embedded as data URIs, so the file can be mailed or archived alone. When an evaluation
names a run folder or a shipped policy as its controller, that policy's manifest and
curve are shown as well.
"""

from __future__ import annotations

import base64
import html
import json
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from fallsafe.errors import FallsafeError
from fallsafe.files import read_json
from fallsafe.policies import CARDS, folder_of, metric_rows

#: larger videos are linked by their path, not embedded
MAX_EMBEDDED_VIDEO_BYTES = 20_000_000

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px;
       color: #222; line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ddd;
       padding-bottom: .2em; margin-top: 2em; }
table { border-collapse: collapse; margin: .5em 0; font-size: .9em; }
td, th { border: 1px solid #ccc; padding: .2em .6em; text-align: right; }
th { background: #f3f3f3; } td.key, th.key { text-align: left; }
img.figure { max-width: 100%; border: 1px solid #eee; }
.videos { display: flex; flex-wrap: wrap; gap: 1em; }
.videos figure { margin: 0; width: 320px; } video { width: 320px; }
figcaption { font-size: .8em; color: #555; }
pre { background: #f7f7f7; padding: .6em; overflow-x: auto; font-size: .8em; }
"""

# Marks the page once every figure has decoded and every embedded video has its first
# frame (or failed), so a headless browser can tell a complete page from a broken one.
_CHECK_SCRIPT = """
window.addEventListener("load", () => {
  const images = [...document.images];
  const broken = images.filter((i) => !(i.complete && i.naturalWidth > 0));
  const videos = [...document.querySelectorAll("video")];
  let pending = videos.length;
  const failed = [];
  const finish = () => {
    document.body.dataset.figures = String(images.length - broken.length);
    document.body.dataset.brokenFigures = String(broken.length);
    document.body.dataset.videos = String(videos.length - failed.length);
    document.body.dataset.brokenVideos = String(failed.length);
    document.body.dataset.ready = "yes";
  };
  if (pending === 0) { finish(); return; }
  for (const v of videos) {
    const done = (ok) => { if (!ok) failed.push(v); if (--pending === 0) finish(); };
    if (v.readyState >= 2) { done(true); continue; }
    v.addEventListener("loadeddata", () => done(true), { once: true });
    v.addEventListener("error", () => done(false), { once: true });
    v.load();
  }
});
"""


def _read_json(path: Path) -> Any:
    return read_json(path, "report")


def _png_uri(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode()


def _rendered(draw: Callable[[Path], object]) -> bytes | None:
    """The PNG that `draw(path)` writes, or None when it writes none."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "figure.png"
        draw(path)
        return path.read_bytes() if path.is_file() else None


def _figure(data: bytes | None, alt: str) -> str:
    if data is None:
        return ""
    return f'<p><img class="figure" alt="{html.escape(alt)}" src="{_png_uri(data)}"></p>'


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def cell(value: Any, tag: str, first: bool) -> str:
        if isinstance(value, float):
            value = f"{value:.0f}" if abs(value) >= 1e4 else f"{value:.4g}"
        key = ' class="key"' if first else ""
        return f"<{tag}{key}>{html.escape(str(value))}</{tag}>"

    head = "".join(cell(h, "th", i == 0) for i, h in enumerate(header))
    body = "".join(
        "<tr>" + "".join(cell(v, "td", i == 0) for i, v in enumerate(row)) + "</tr>" for row in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _is_region(value: Any) -> bool:
    return isinstance(value, dict) and {"directions_deg", "max_force_N"} <= set(value)


def _drawn_apart(key: str, value: Any) -> bool:
    """Regions and configs: drawn or shown apart from a metrics table."""
    return key == "config" or _is_region(value)


def _manifest_section(manifest: dict[str, Any], title: str, draw_regions: bool = True) -> str:
    keys = ("method", "task", "algorithm", "seed", "steps", "iterations", "wall_time_s")
    rows = [(k, manifest[k]) for k in keys if k in manifest]
    if manifest.get("resumed_at_iterations"):
        rows.append(("resumed at iterations", manifest["resumed_at_iterations"]))
    parts = [f"<h2>{html.escape(title)}</h2>", _table(("field", "value"), rows)]
    metrics = manifest.get("metrics") or {}
    if metrics:
        rows = metric_rows(metrics, _drawn_apart)
        parts += ["<h3>Metrics</h3>", _table(("metric", "value"), rows)]
    regions = {k: v for k, v in metrics.items() if _is_region(v) and "area_N2" in v}
    if regions and draw_regions:
        parts.append(_regions_section(regions, f"{title}: {', '.join(regions)}", level=3))
    if manifest.get("versions"):
        parts.append(_table(("package", "version"), list(manifest["versions"].items())))
    for key in ("task_kwargs", "config"):
        if manifest.get(key):
            text = html.escape(json.dumps(manifest[key], indent=2))
            parts.append(f"<details><summary>{key}</summary><pre>{text}</pre></details>")
    return "\n".join(parts)


def _curve_section(curve: list[dict[str, Any]], title: str) -> str:
    from fallsafe.report.curve_plot import plot_curve

    if not curve:
        return ""
    figure = _rendered(lambda p: plot_curve(curve, p, title))
    return f"<h2>Learning curve</h2>{_figure(figure, 'learning curve')}"


def _region_rows(regions: dict[str, dict[str, Any]]) -> str:
    names = list(regions)
    first = regions[names[0]]
    header = ["direction (deg)", *(f"{n} (N)" for n in names)]
    rows = []
    for i, angle in enumerate(first["directions_deg"]):
        row: list[Any] = [angle]
        for n in names:
            forces = regions[n]["max_force_N"]
            same = regions[n]["directions_deg"] == first["directions_deg"]
            row.append(forces[i] if same else "-")
        rows.append(row)
    rows.append(["area (N²)", *(regions[n]["area_N2"] for n in names)])
    return _table(header, rows)


def _regions_section(regions: dict[str, dict[str, Any]], title: str, level: int = 2) -> str:
    from fallsafe.report.region_plot import plot_overlay

    figure = _rendered(lambda p: plot_overlay(regions, p, title))
    heading = f"<h{level}>Stability region</h{level}>"
    return heading + _figure(figure, "stability regions") + _region_rows(regions)


def _regions_in(data: Any) -> dict[str, dict[str, Any]]:
    """Region-shaped entries of a results file (device.json's human_alone, with_device),
    at its top level or one level down, named by their keys."""
    if not isinstance(data, dict):
        return {}
    found = {}
    for key, value in data.items():
        if _is_region(value) and "area_N2" in value:
            found[key] = value
        elif isinstance(value, dict):
            found |= {f"{key}.{k}": v for k, v in value.items() if _is_region(v) and "area_N2" in v}
    return found


def _gait_section(gait: dict[str, Any], folder: Path) -> tuple[str, set[Path]]:
    rows = []
    for joint, m in gait.get("curve_metrics", {}).items():
        for against, v in m.items():
            rows.append((f"{joint} {against}", v.get("correlation"), v.get("rms_deg")))
    parts = ["<h2>Gait</h2>"]
    if rows:
        parts.append(_table(("curve (heel-strike cycles)", "r", "RMS (deg)"), rows))
    if gait.get("spatiotemporal"):
        reference = gait.get("reference_spatiotemporal") or {}
        parts.append(
            _table(
                ("measure", "policy", "reference"),
                [(k, v, reference.get(k, "-")) for k, v in gait["spatiotemporal"].items()],
            )
        )
    region = gait.get("region")
    if _is_region(region) and "area_N2" in region:
        parts.append(_regions_section({"human alone": region}, "the walker's region", level=3))
    shown = set()
    for name in ("curves.png", "hip_loop.png", "foot_placement.png"):
        if (folder / name).is_file():
            parts.append(_figure((folder / name).read_bytes(), name))
            shown.add(folder / name)
    return "\n".join(parts), shown


def _video(path: Path, caption: str) -> str:
    size = path.stat().st_size
    if size <= MAX_EMBEDDED_VIDEO_BYTES:
        src = "data:video/mp4;base64," + base64.b64encode(path.read_bytes()).decode()
    else:
        src = html.escape(path.resolve().as_uri())
    return (
        f'<figure><video controls muted preload="auto" src="{src}"></video>'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def _videos_section(folder: Path) -> str:
    listed = folder / "videos.json"
    items: list[tuple[Path, str]] = []
    if listed.is_file():
        for v in _read_json(listed).get("videos", []):
            caption = f"{v['label']}: {v['magnitude_N']:.0f} N at {v['direction_deg']:g} deg"
            items.append((folder / v["file"], caption))
    known = {p.resolve() for p, _ in items}
    items += [(p, p.name) for p in sorted(folder.rglob("*.mp4")) if p.resolve() not in known]
    items = [(p, c) for p, c in items if p.is_file() and not p.name.startswith(".")]
    if not items:
        return ""
    body = "".join(_video(p, c) for p, c in items)
    return f'<h2>Videos</h2><div class="videos">{body}</div>'


def _controller_folder(controller: str) -> Path | None:
    """The run folder or shipped policy an evaluation's controller names, if any."""
    path = folder_of(controller)
    folder = path if path.is_dir() else path.parent
    return folder if (folder / "manifest.json").is_file() else None


def _baseline(path: Path) -> tuple[str, dict[str, Any]]:
    file = path / "region.json" if path.is_dir() else path
    if not file.is_file():
        raise FallsafeError(f"--baseline '{path}': expected a region.json or its folder")
    return (file.parent.name or str(file)), _read_json(file)


def build_report(folder: str | Path, baselines: Sequence[str | Path] = ()) -> str:
    """The HTML page of the run or evaluation in `folder` (see the module's docstring);
    `baselines` are region.json files (or their folders) overlaid on its region."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FallsafeError(f"report: '{folder}' is not a folder of a run or an evaluation")
    sections: list[str] = []
    shown: set[Path] = set()
    title = folder.resolve().name
    # a training manifest, or a fall predictor's card
    card = next((folder / c for c in CARDS if (folder / c).is_file()), None)
    if card is not None:
        manifest = _read_json(card)
        task = manifest.get("task") or manifest.get("model")
        title = f"{manifest.get('method', 'run')}" + (f" on {task}" if task else "") + f": {title}"
        sections.append(_manifest_section(manifest, "Run"))
    if (folder / "curve.json").is_file():
        sections.append(_curve_section(_read_json(folder / "curve.json"), title))
        shown.add(folder / "curve.png")
    if (folder / "region.json").is_file():
        region = _read_json(folder / "region.json")
        config = region.get("config", {})
        agent = config.get("model") or config.get("task")
        name = f"{config.get('controller', 'this')}"
        regions = {name: region, **dict(_baseline(Path(b)) for b in baselines)}
        policy = _controller_folder(str(config.get("controller", "")))
        manifest = None
        if policy is not None and (policy / "manifest.json").is_file():
            manifest = _read_json(policy / "manifest.json")
            trained = (manifest.get("metrics") or {}).get("region")
            if _is_region(trained) and "area_N2" in trained:
                regions[f"{name}, as its training measured it"] = trained
        sections.append(_regions_section(regions, f"{agent}: {config.get('duration')} s pushes"))
        shown.add(folder / "region.png")
        if manifest is not None:
            sections.append(_manifest_section(manifest, "Policy", draw_regions=False))
            if (policy / "curve.json").is_file():
                sections.append(_curve_section(_read_json(policy / "curve.json"), "policy"))
    elif baselines:
        raise FallsafeError(f"--baseline: '{folder}' holds no region.json to compare with")
    if (folder / "regions.json").is_file():
        data = _read_json(folder / "regions.json")
        sections.append(_regions_section(data["regions"], title))
        shown.add(folder / "regions.png")
    known = {"manifest.json", "predictor.json", "curve.json", "region.json", "regions.json"}
    known |= {"gait.json", "videos.json"}
    for path in sorted(folder.glob("*.json")):
        found = {} if path.name in known else _regions_in(_read_json(path))
        if found:
            sections.append(_regions_section(found, f"{title}: {path.name}"))
    if (folder / "gait.json").is_file():
        text, gait_figures = _gait_section(_read_json(folder / "gait.json"), folder)
        sections.append(text)
        shown |= gait_figures
    sections.append(_videos_section(folder))
    others = [p for p in sorted(folder.glob("*.png")) if p not in shown]
    if others:
        sections.append(
            "<h2>Figures</h2>" + "".join(_figure(p.read_bytes(), p.name) for p in others)
        )
    if not any(sections):
        raise FallsafeError(
            f"report: '{folder}' holds none of manifest.json, curve.json, region.json, "
            "regions.json, gait.json, videos or figures"
        )
    files = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
    listing = "".join(f"<li>{html.escape(f)}</li>" for f in files)
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style>"
        f"<script>{_CHECK_SCRIPT}</script></head><body>"
        f"<h1>{html.escape(title)}</h1><p>fallsafe report of <code>{html.escape(str(folder))}"
        "</code></p>"
        + "\n".join(s for s in sections if s)
        + f"<h2>Files</h2><ul>{listing}</ul></body></html>\n"
    )


def write_report(folder: str | Path, out: str | Path, baselines: Sequence[str | Path] = ()) -> Path:
    """Write `build_report(folder, baselines)` to `out` (an .html file)."""
    from fallsafe.files import atomic_write_bytes

    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise FallsafeError(f"--out '{out}': expected an .html file")
    atomic_write_bytes(out, build_report(folder, baselines).encode())
    return out
