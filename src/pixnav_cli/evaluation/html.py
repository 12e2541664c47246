"""An evaluation as a self-contained HTML folder: open `index.html` from disk, no server, no CDN.

The page shows the protocol, the aggregate table with 95 % intervals, and one row per episode (house,
level, start geodesic, outcome, steps, SPL, DTG) that sorts by any column and filters by outcome, with
the episode's video (VP9 WebM: first-person view with the goal pixel, the predicted track and distance,
beside the top-down map) and, for failures, a contact sheet. `compare_reports` pairs two reports on the
same episode set (`write_comparison` writes its page). Every script and style is inline.
"""

from __future__ import annotations

import html
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pixnav_cli.errors import InputError
from pixnav_cli.evaluation.metrics import mcnemar_exact
from pixnav_cli.interrupts import write_bytes_atomically, write_image

OUTCOMES = ("success", "stopped short", "never stopped", "not sampled")

_CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:24px;color:#222;max-width:1400px}
h1{font-size:20px;margin:0 0 4px} h2{font-size:16px;margin:24px 0 8px}
table{border-collapse:collapse} td,th{padding:3px 8px;border-bottom:1px solid #e3e3e3;text-align:right}
th{background:#f4f4f4;cursor:pointer;user-select:none} td:first-child,th:first-child{text-align:left}
.ci{color:#777;font-size:12px} .success{color:#1a7f37} .fail{color:#b42318}
#controls{margin:8px 0} video{max-width:560px;display:block} img.sheet{max-width:560px;display:block}
.protocol td{text-align:left} .media td{text-align:left} figure{margin:12px 0} figure img{max-width:100%}
"""

_JS = """
const rows=[...document.querySelectorAll('#episodes tbody tr.ep')];
function apply(){const f=document.getElementById('outcome').value;let n=0;
 for(const r of rows){const show=f==='all'||r.dataset.outcome===f||(f==='failure'&&r.dataset.outcome!=='success');
  r.style.display=show?'':'none';const m=document.getElementById('m'+r.dataset.key);if(m)m.style.display=show?'':'none';if(show)n++;}
 const shown=document.getElementById('shown');shown.textContent=n+' of '+rows.length+' '+shown.dataset.noun;}
document.getElementById('outcome').addEventListener('change',apply);
document.querySelectorAll('#episodes th').forEach((th,i)=>th.addEventListener('click',()=>{
 const tb=document.querySelector('#episodes tbody');const asc=th.dataset.asc!=='1';th.dataset.asc=asc?'1':'0';
 const val=r=>{const c=r.children[i];const v=c.dataset.v!==undefined?c.dataset.v:c.textContent;const x=parseFloat(v);return isNaN(x)?v:x;};
 rows.sort((a,b)=>{const x=val(a),y=val(b);return (x>y?1:x<y?-1:0)*(asc?1:-1);});
 for(const r of rows){tb.appendChild(r);const m=document.getElementById('m'+r.dataset.key);if(m)tb.appendChild(m);}}));
apply();
"""


def outcome(row: dict) -> str:
    """success | stopped short (a Stop away from the goal) | never stopped (steps ran out) | not sampled."""
    if not row.get("sampled", True):
        return "not sampled"
    if row.get("success"):
        return "success"
    return "stopped short" if row.get("stopped") and not row.get("forced_stop") else "never stopped"


def _fmt(v, spec: str = ".2f") -> str:
    return "-" if v is None or (isinstance(v, float) and v != v) else format(v, spec)


def _ci(ci, scale: float = 1.0, spec: str = ".1f") -> str:
    return f"<div class=ci>{_fmt(ci[0] * scale, spec)}-{_fmt(ci[1] * scale, spec)}</div>" if ci else ""


def _protocol_table(result: dict) -> str:
    p = result["protocol"]  # every setting the numbers depend on, as the report records it
    cells = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(json.dumps(v))}</td></tr>" for k, v in p.items())
    return f"<table class=protocol>{cells}</table>"


def _levels_table(levels: dict, label: str = "level", suffix: str = " m") -> str:
    """Summary rows (a level, a camera, a category: name -> the metrics every report shares)."""
    head = (f"<tr><th>{html.escape(label)}</th><th>n</th><th>SR %</th><th>SPL %</th><th>DTG m</th><th>steps</th>"
            "<th>bumps</th><th>stop %</th></tr>")
    body = ""
    for lv, s in levels.items():
        body += (f"<tr><td>{html.escape(str(lv))}{suffix}</td><td>{s['episodes']}</td>"
                 f"<td>{_fmt(s['sr'] * 100, '.1f')}{_ci(s.get('sr_ci95'), 100)}</td>"
                 f"<td>{_fmt(s['spl'] * 100, '.1f')}{_ci(s.get('spl_ci95'), 100)}</td>"
                 f"<td>{_fmt(s['dtg_m'])}{_ci(s.get('dtg_ci95'), 1.0, '.2f')}</td>"
                 f"<td>{_fmt(s.get('mean_steps'), '.1f')}</td><td>{_fmt(s.get('mean_collisions'), '.1f')}</td>"
                 f"<td>{_fmt(s['stop_rate'] * 100 if s.get('stop_rate') is not None else None, '.1f')}</td></tr>")
    return f"<table>{head}{body}</table>"


def contact_sheet(video: Path, out: Path, frames: int = 6) -> Path | None:
    """`frames` evenly spaced frames of a video in one row (PNG); None if the video cannot be read."""
    import cv2

    cap = cv2.VideoCapture(str(video))
    got = []
    ok, f = cap.read()
    while ok:
        got.append(f)
        ok, f = cap.read()
    cap.release()
    if not got:
        return None
    picks = np.unique(np.linspace(0, len(got) - 1, min(frames, len(got))).round().astype(int))
    sheet = np.concatenate([cv2.resize(got[i], None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA) for i in picks], axis=1)
    return write_image(out, sheet[..., ::-1])


#: the columns of a pixel-goal episode row: (header, value of a row)
PIXEL_COLUMNS = (("level", lambda r: r["level"]), ("#", lambda r: r["index"]), ("house", lambda r: r.get("house_index", "-")),
                 ("start geodesic m", lambda r: _fmt(r.get("geodesic_m"))))
OBJECTNAV_COLUMNS = (("#", lambda r: r["index"]), ("target", lambda r: r.get("target", "-")),
                     ("house", lambda r: r.get("house_index", "-")), ("start geodesic m", lambda r: _fmt(r.get("geodesic_m"))))


def _media(r: dict, out_dir: Path, failed: bool) -> str:
    """The row's video (copied into out_dir/videos) and, for a failure, its contact sheet."""
    if not r.get("video"):
        return ""
    video = Path(r["video"])
    local = out_dir / "videos" / video.name
    if not video.is_file():
        return ""
    if video.resolve() != local.resolve():
        local.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(video, local)
    sheet = contact_sheet(local, out_dir / "sheets" / f"{video.stem}.png") if failed else None
    return (f"<video controls muted preload=metadata src='videos/{html.escape(local.name)}'></video>"
            + (f"<img class=sheet alt='contact sheet' src='sheets/{html.escape(sheet.name)}'>" if sheet else ""))


def _episode_rows(rows: list[dict], out_dir: Path, columns=PIXEL_COLUMNS, prefix: str = "") -> str:
    """One sortable, filterable row per episode (`columns`, then outcome, steps, SPL, DTG, bumps) and,
    below it, its video and contact sheet."""
    body = ""
    for n, r in enumerate(rows):
        key = f"{prefix}{n}"
        oc = outcome(r)
        cls = "success" if oc == "success" else "fail"
        media = _media(r, out_dir, cls == "fail")
        cells = "".join(f"<td>{html.escape(str(fn(r)))}</td>" for _, fn in columns)
        body += (f"<tr class=ep data-key={key} data-outcome='{oc}'>{cells}"
                 f"<td class={cls} data-v='{oc}'>{oc}</td><td>{r.get('steps', '-')}</td><td>{_fmt(r.get('spl'))}</td>"
                 f"<td>{_fmt(r.get('dtg_m'))}</td><td>{r.get('collisions', '-')}</td><td>{'yes' if media else ''}</td></tr>")
        if media:
            body += f"<tr class=media id=m{key}><td colspan={len(columns) + 6}>{media}</td></tr>"
    head = "".join(f"<th>{html.escape(h)}</th>" for h, _ in columns)
    head += "<th>outcome</th><th>steps</th><th>SPL</th><th>DTG m</th><th>bumps</th><th>video</th>"
    return f"<table id=episodes><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _page(title: str, body: str) -> str:
    return (f"<!doctype html><html lang=en><head><meta charset=utf-8><title>{html.escape(title)}</title>"
            f"<style>{_CSS}</style></head><body>{body}<script>{_JS}</script></body></html>")


def _filter_controls(outcomes=("all", "failure", *OUTCOMES), noun: str = "episodes") -> str:
    opts = "".join(f"<option value='{o}'>{o}</option>" for o in outcomes)
    return f"<div id=controls>outcome <select id=outcome>{opts}</select> <span id=shown data-noun={noun}></span></div>"


def _header(title: str, result: dict) -> str:
    return (f"<h1>{html.escape(title)}</h1><div class=ci>pixnav {html.escape(str(result.get('pixnav_version', '')))}, "
            f"{html.escape(str(result.get('created_utc', '')))}</div><h2>Protocol</h2>{_protocol_table(result)}")


def _figure(img: Path, out_dir: Path, caption: str) -> str:
    local = out_dir / Path(img).name
    if Path(img).resolve() != local.resolve():
        shutil.copyfile(img, local)
    return f"<figure><img src='{html.escape(local.name)}' alt='{html.escape(caption)}'><figcaption>{html.escape(caption)}</figcaption></figure>"


def _write(out_dir: Path, title: str, body: str) -> Path:
    return write_bytes_atomically(out_dir / "index.html", _page(title, body), f"the page {out_dir / 'index.html'}")


def write_html_report(result: dict, out_dir: str | Path) -> Path:
    """Write `out_dir/index.html` (and videos/, sheets/) for a pixel-goal evaluation report; returns the page."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    title = f"pixnav eval: {result.get('policy', {}).get('name', '?')}"
    rows = sorted(result["episodes"], key=lambda r: (r["level"], r["index"]))
    body = (f"{_header(title, result)}<h2>Results (95 % intervals)</h2>{_levels_table(result['levels'])}"
            f"<h2>Episodes</h2>{_filter_controls()}{_episode_rows(rows, out_dir)}")
    return _write(out_dir, title, body)


def write_sweep_html(result: dict, out_dir: str | Path, plot: Path | None = None) -> Path:
    """The camera sweep: the plot, one summary table per level across cameras, and every camera's episodes."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    title = f"pixnav sweep-camera: {result.get('policy', {}).get('name', '?')}"
    cams = result["cameras"]
    tables = ""
    for lv in cams[0]["levels"]:
        per_cam = {c["label"] + (" (baseline)" if c["baseline"] else ""): c["levels"][lv] for c in cams}
        tables += f"<h3>{html.escape(lv)} m</h3>{_levels_table(per_cam, 'camera', '')}"
    rows = [dict(r, camera=c["label"]) for c in cams for r in sorted(c["episodes"], key=lambda r: (r["level"], r["index"]))]
    columns = (("camera", lambda r: r["camera"]), *PIXEL_COLUMNS)
    body = (f"{_header(title, result)}{_figure(plot, out_dir, 'SR, SPL and DTG per camera and level') if plot else ''}"
            f"<h2>Results per camera (95 % intervals)</h2>{tables}"
            f"<h2>Episodes</h2>{_filter_controls()}{_episode_rows(rows, out_dir, columns)}")
    return _write(out_dir, title, body)


def write_objectnav_html(result: dict, out_dir: str | Path) -> Path:
    """Object navigation: the summary, per-category results, and one row per episode with its video."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    agent = result.get("agent", {})
    title = f"pixnav objectnav: {agent.get('planner', agent.get('name', '?'))}"
    summary = {"all": result["summary"], **result.get("per_category", {})}
    body = (f"{_header(title, result)}<h2>Results (95 % intervals)</h2>{_levels_table(summary, 'category', '')}"
            f"<h2>Episodes</h2>{_filter_controls()}{_episode_rows(sorted(result['episodes'], key=lambda r: r['index']), out_dir, OBJECTNAV_COLUMNS)}")
    return _write(out_dir, title, body)


def write_planner_html(result: dict, out_dir: str | Path) -> Path:
    """The planner's room localization and clustering: a summary per baseline and one row per panorama
    (`success` where every baseline localized the robot's room and clustered the views right)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(result["summary"])
    head = ("<tr><th>baseline</th><th>localization %</th><th>clustering %</th><th>Rand index</th>"
            "<th>room count error</th><th>failed calls</th><th>calls / panorama</th></tr>")
    body = ""
    for name, sm in result["summary"].items():
        loc, clu = sm["localization"], sm["clustering"]
        body += (f"<tr><td>{html.escape(name)}</td><td>{_fmt(loc['rate'] * 100, '.1f')}{_ci(loc['ci95'], 100)}</td>"
                 f"<td>{_fmt(clu['rate'] * 100, '.1f')}{_ci(clu['ci95'], 100)}</td><td>{_fmt(sm['rand_index'])}</td>"
                 f"<td>{_fmt(sm['mean_abs_room_count_error'])}</td><td>{sm['failed_calls']}</td><td>{_fmt(sm['mean_calls'], '.1f')}</td></tr>")
    rows = ""
    for n, r in enumerate(result["panoramas"]):
        scored = [r["baselines"][b] for b in names]
        ok = all(sc["localized"] and sc["clustered"] for sc in scored)
        cells = "".join(f"<td class={'success' if sc['localized'] else 'fail'}>{'yes' if sc['localized'] else 'no'}</td>"
                        f"<td class={'success' if sc['clustered'] else 'fail'}>{'yes' if sc['clustered'] else 'no'}</td>"
                        f"<td>{_fmt(sc['rand_index'])}</td>" for sc in scored)
        rows += (f"<tr class=ep data-key=p{n} data-outcome='{'success' if ok else 'failure'}'><td>{r['index']}</td>"
                 f"<td>{r['house_index']}</td><td>{html.escape(str(r['robot_room']))}</td>"
                 f"<td>{_fmt(r['view_type_accuracy'])}</td>{cells}</tr>")
    cols = "".join(f"<th>{html.escape(b)} localized</th><th>{html.escape(b)} clustered</th><th>{html.escape(b)} Rand</th>"
                   for b in names)
    title = "pixnav eval --task planner"
    page_body = (f"{_header(title, result)}<h2>Results (95 % intervals)</h2><table>{head}{body}</table>"
                 f"<p>view room-type accuracy of the captions: {_fmt(result.get('view_type_accuracy'))}</p>"
                 f"<h2>Panoramas</h2>{_filter_controls(('all', 'failure', 'success'), 'panoramas')}"
                 f"<table id=episodes><thead><tr><th>#</th><th>house</th><th>robot's room</th><th>view type acc</th>{cols}"
                 f"</tr></thead><tbody>{rows}</tbody></table>")
    return _write(out_dir, title, page_body)


@dataclass(frozen=True)
class Comparison:
    """Two reports paired episode by episode: the page's title and body, the count of each outcome pair, and
    the exact McNemar p-value of the pairs where exactly one succeeded."""

    title: str
    body: str
    counts: dict[str, int]
    p_value: float


#: the protocol fields that make two reports' episodes the same ones (pixel-goal and ObjectNav reports alike)
PAIRING_KEYS = ("split", "seed", "episodes_per_level", "levels", "episodes", "houses", "targets", "success_distance_m",
                "stop_required", "max_steps")


def compare_reports(a: dict, b: dict, names: tuple[str, str] = ("A", "B")) -> Comparison:
    """Paired outcomes of two reports on the same episode set: where one succeeds and the other fails.
    Reports of different kinds, episodes or protocols are refused here, before anything is written."""
    for r in (a, b):
        if "episodes" not in r:
            raise InputError(f"a {r.get('format')} report has no episode successes to pair: compare two reports of "
                             "`pixnav eval --task pixelnav` or `--task objectnav`")
    if a.get("format") != b.get("format"):
        raise InputError(f"a {a.get('format', 'pixel-goal')} report cannot be paired with a {b.get('format', 'pixel-goal')} "
                         "report: compare two evaluations of the same task")
    diff = [k for k in PAIRING_KEYS if a["protocol"].get(k) != b["protocol"].get(k)]
    if diff:
        raise InputError(f"the two reports are not on the same episodes and protocol (they differ in {', '.join(diff)}): "
                         "compare evaluations run with the same eval settings")
    rows_a = {(r.get("level", "all"), r["index"]): r for r in a["episodes"]}  # ObjectNav episodes have no level
    rows_b = {(r.get("level", "all"), r["index"]): r for r in b["episodes"]}
    both = sorted(set(rows_a) & set(rows_b))
    counts = {"both succeed": 0, f"only {names[0]}": 0, f"only {names[1]}": 0, "both fail": 0}
    body_rows = ""
    for k in both:
        sa, sb = bool(rows_a[k].get("success")), bool(rows_b[k].get("success"))
        label = "both succeed" if sa and sb else f"only {names[0]}" if sa else f"only {names[1]}" if sb else "both fail"
        counts[label] += 1
        if sa != sb:
            ra = rows_a[k]
            body_rows += (f"<tr class=ep data-key={k[0].replace('-', '_')}_{k[1]} data-outcome='{label}'><td>{k[0]}</td>"
                          f"<td>{k[1]}</td><td>{ra.get('house_index', '-')}</td><td>{_fmt(ra.get('geodesic_m'))}</td>"
                          f"<td>{label}</td><td>{outcome(ra)}</td><td>{outcome(rows_b[k])}</td></tr>")
    p_value = mcnemar_exact(counts[f"only {names[0]}"], counts[f"only {names[1]}"])
    opts = "".join(f"<option value='{o}'>{o}</option>" for o in ("all", f"only {names[0]}", f"only {names[1]}"))
    summary = "".join(f"<tr><td>{html.escape(k)}</td><td>{v}</td></tr>" for k, v in counts.items())
    summary += f"<tr><td>exact McNemar p (two-sided)</td><td>{p_value:.3g}</td></tr>"
    body = (f"<h1>{html.escape(names[0])} vs {html.escape(names[1])}</h1><h2>Protocol</h2>{_protocol_table(a)}"
            f"<h2>Paired outcomes ({len(both)} episodes)</h2><table>{summary}</table>"
            f"<h2>Episodes where exactly one succeeds</h2><div id=controls>show <select id=outcome>{opts}</select> "
            f"<span id=shown data-noun=episodes></span></div><table id=episodes><thead><tr><th>level</th><th>#</th><th>house</th>"
            f"<th>start geodesic m</th><th>who succeeds</th><th>{html.escape(names[0])}</th><th>{html.escape(names[1])}</th>"
            f"</tr></thead><tbody>{body_rows}</tbody></table>")
    return Comparison(f"{names[0]} vs {names[1]}", body, counts, p_value)


def write_comparison(comparison: Comparison, out_dir: str | Path) -> Path:
    """Write `out_dir/index.html` of a comparison (the folder must exist); returns the page."""
    return _write(Path(out_dir), comparison.title, comparison.body)
