"""The dataset card (``README.md``) of a built folder, from ``cards/orbit_card.md``.

The YAML header is what ``datasets`` reads: ``configs`` (one per release, with its
``data_files`` per split) and ``dataset_info`` (the features of each config). The
config's ``description`` carries the render fingerprint: ``datasets`` hashes the
YAML's builder configs into its cache key, so a rebuild that changes anything
changes the key, and stale cached rows are never served. (Extra, unknown keys in a
config are ignored by ``datasets`` and would *not* enter the key.)

The template is plain :class:`string.Template` text (``$name`` placeholders).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from string import Template

import yaml

from orbit_dataset.dataset.rows import features
from orbit_dataset.errors import OrbitFileNotFoundError
from orbit_dataset.evaluation.scoring import clip_set_signature

#: Where the template is looked for: beside the package (an installed copy), then the source tree's cards/.
TEMPLATE_CANDIDATES = (Path(__file__).resolve().parents[1] / "cards" / "orbit_card.md",
                       Path(__file__).resolve().parents[2] / "cards" / "orbit_card.md")
TEMPLATE = next((p for p in TEMPLATE_CANDIDATES if p.is_file()), TEMPLATE_CANDIDATES[-1])


def release_info(release) -> dict:
    """The JSON-able facts about a release that the card needs (kept in the manifest, so the
    card of a folder holding several releases can be regenerated without loading them all)."""
    return {
        "name": release.name, "version": str(release.version), "schema_version": int(release.schema_version),
        "description": release.description or "", "citation": release.citation or "",
        "tag_vocabulary": list(release.tag_vocabulary), "n_clips": len(release.clips),
        "sources": {sid: {"license": s.license, "attribution": s.attribution, "url": s.url}
                    for sid, s in release.sources.items()},
    }


#: Row columns the card's statistics read (the manifest keeps these per clip).
CARD_COLUMNS = ("clip_id", "split", "n_frames", "fps", "width", "height", "rotation_mode", "noise_level",
                "source_id", "frames_dir")


@dataclass
class ConfigCard:
    """What the card says about one config (release) of the folder.

    Attributes:
        info: :func:`release_info` of the release.
        render_fingerprint: hex digest of everything built for it.
        data_files: {split: glob relative to the folder}.
        rows: per built clip, a dict with :data:`CARD_COLUMNS` and ``tags`` (list of names).
        unavailable: source id -> availability record (``status``, ``error``) of the sources
            the build could not use (their clips are missing from this folder).
    """

    info: dict
    render_fingerprint: str
    data_files: dict[str, str]
    rows: list[dict] = field(default_factory=list)
    unavailable: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.info["name"]


def config_description(cfg: ConfigCard) -> str:
    """The config's ``description`` in the YAML (it enters ``datasets``' cache key)."""
    r = cfg.info
    return f"ORBIT release {r['name']} {r['version']}, {len(cfg.rows)} clips; render fingerprint {cfg.render_fingerprint}"


def _yaml_header(folder_name: str, configs: list[ConfigCard]) -> str:
    licences = sorted({s["license"] for c in configs for s in _used_sources(c).values()})
    header = {
        "pretty_name": f"ORBIT ({folder_name}, rebuilt locally)",
        "license": "other",
        "license_name": "per-source",
        "license_details": "Derived from third-party 360° videos under these licences: " + ", ".join(licences),
        "tags": ["camera-pose-estimation", "structure-from-motion", "slam", "video", "360-video"],
        "configs": [
            {"config_name": c.name, "description": config_description(c),
             "data_files": [{"split": s, "path": p} for s, p in sorted(c.data_files.items())]}
            for c in configs
        ],
        "dataset_info": [],
    }
    for c in configs:
        info = {"config_name": c.name}
        info.update(_features_yaml(features(c.info["tag_vocabulary"])))
        header["dataset_info"].append(info)
    return yaml.safe_dump(header, sort_keys=False, allow_unicode=True, width=120).rstrip()


def _features_yaml(feats) -> dict:
    from datasets import DatasetInfo  # lazy: heavy optional dependency

    return DatasetInfo(features=feats)._to_yaml_dict()


def _used_sources(cfg: ConfigCard) -> dict:
    used = {r["source_id"] for r in cfg.rows}
    return {k: v for k, v in cfg.info["sources"].items() if k in used}


def _md(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _counter_line(counter: Counter) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counter.items())) or "-"


def _config_section(cfg: ConfigCard) -> str:
    r, rows = cfg.info, cfg.rows
    frames = sum(int(x["n_frames"]) for x in rows)
    seconds = sum(int(x["n_frames"]) / float(x["fps"]) for x in rows)
    tags = Counter(t for x in rows for t in x["tags"])
    lines = [
        f"### `{r['name']}` (release {r['version']}, schema {r['schema_version']})", "",
        _md(r["description"]), "",
        f"- render fingerprint: `{cfg.render_fingerprint}`",
        f"- clips built: {len(rows)} of {r['n_clips']} in the release "
        f"(splits: {_counter_line(Counter(x['split'] for x in rows))})",
        f"- frames: {frames} ({seconds / 60:.1f} min at the clips' frame rates)",
        f"- sources used: {len(_used_sources(cfg))}",
        f"- challenge tags (clips per tag): {_counter_line(tags)}",
        f"- rotation modes: {_counter_line(Counter(x['rotation_mode'] for x in rows))}",
        f"- noise levels: {_counter_line(Counter(x['noise_level'] for x in rows))}",
        f"- frame formats: {_counter_line(Counter(str(x['width']) + 'x' + str(x['height']) for x in rows))}",
        f"- with image folders: {sum(1 for x in rows if x.get('frames_dir'))}",
    ]
    test_ids = [x["clip_id"] for x in rows if x["split"] == "test" and "clip_id" in x]
    if test_ids:
        lines.append(f"- clip-set signature of the built test clips (what `orbit eval --data` reports): "
                     f"`{clip_set_signature(test_ids)}`")
    if cfg.unavailable:
        lines.append(f"- sources that could not be used when this folder was built ({len(cfg.unavailable)}; "
                     "their clips are missing; `orbit status` shows the current state):")
        for sid, rec in sorted(cfg.unavailable.items()):
            error = _md((rec.get("error") or "").splitlines()[0] if rec.get("error") else "")
            lines.append(f"  - `{sid}`: {rec.get('status')}: {error}")
    return "\n".join(lines)


def _sources_section(configs: list[ConfigCard]) -> str:
    lines = ["| config | source | licence | attribution | URL |", "|---|---|---|---|---|"]
    for c in configs:
        for sid, s in sorted(_used_sources(c).items()):
            lines.append(f"| {c.name} | `{sid}` | {_md(s['license'])} | {_md(s['attribution'])} | {_md(s['url'])} |")
    return "\n".join(lines)


def _citation(configs: list[ConfigCard]) -> str:
    seen = []
    for c in configs:
        text = (c.info["citation"] or "").strip()
        if text and text not in seen:
            seen.append(text)
    if not seen:
        return "See <https://orbit-sfm.github.io>."
    return "\n\n".join(f"```bibtex\n{t}\n```" for t in seen)


def render_card(folder_name: str, configs: list[ConfigCard], package_version: str,
                template: Path | None = None) -> str:
    """The full ``README.md`` text for a folder holding ``configs`` (sorted by name)."""
    path = Path(template) if template else TEMPLATE
    if not path.is_file():
        raise OrbitFileNotFoundError(f"dataset card template {path} not found; install orbit-dataset from its "
                                     "source tree (`pip install -e .`) or pass template=")
    configs = sorted(configs, key=lambda c: c.name)
    return Template(path.read_text(encoding="utf-8")).substitute(
        yaml=_yaml_header(folder_name, configs),
        package_version=package_version,
        folder_name=folder_name,
        first_config=configs[0].name if configs else "mini",
        configs_section="\n\n".join(_config_section(c) for c in configs),
        sources_section=_sources_section(configs),
        citation=_citation(configs),
    )
