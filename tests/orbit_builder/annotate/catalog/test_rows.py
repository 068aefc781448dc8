"""builder/annotate/catalog/rows.py: a catalogue's rows, checked before any work; a bad one names row and column."""

from __future__ import annotations

import json

import pytest

from orbit_builder.annotate.catalog.rows import CatalogueRowError, read_catalogue
from orbit_builder.annotate.config import AnnotateConfig
from orbit_dataset.errors import InvalidInputError

SYN = "synthetic://street?seed=7&w=512&h=256&fps=6&frames=24&tags=none"
HEADER = "video,sha256,start,end,license,attribution,camera_height,scale,mask,tags,name"


def _csv(tmp_path, *rows, header=HEADER):
    path = tmp_path / "cat.csv"
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


def test_a_good_csv_gives_each_row_its_options_and_empty_cells_the_defaults(tmp_path):
    (tmp_path / "walk.mp4").write_bytes(b"x")
    sha = "ab" * 32
    path = _csv(tmp_path, f'"{SYN}",,1.5,3,CC0-1.0,"A, Author",1.6,,,crowd ego,street',
                f"walk.mp4,{sha.upper()},,,,,,0.5,,,")
    a, b = read_catalogue(path, AnnotateConfig(face_size=128))
    assert (a.row, a.video, a.name, a.sha256, a.tags) == (1, SYN, "street", None, ("crowd", "ego"))
    cfg = a.config(AnnotateConfig(face_size=128))
    assert (cfg.start, cfg.end, cfg.camera_height, cfg.scale_factor, cfg.attribution, cfg.face_size) == (
        1.5, 3.0, 1.6, None, "A, Author", 128)
    assert b.video == str((tmp_path / "walk.mp4").resolve())  # relative to the catalogue's folder
    assert (b.name, b.sha256, b.config(AnnotateConfig()).scale_factor) == ("walk", sha, 0.5)
    d = AnnotateConfig()
    assert (b.config(d).start, b.config(d).end, b.config(d).license) == (d.start, d.end, d.license)


def test_the_same_catalogue_as_json(tmp_path):
    path = tmp_path / "cat.json"
    path.write_text(json.dumps({"videos": [{"video": SYN, "tags": ["speed"], "camera_height": 1.6, "end": None}]}))
    (row,) = read_catalogue(path)
    assert (row.name, row.tags, row.options["camera_height"]) == ("street", ("speed",), 1.6)
    assert "end" not in row.options


@pytest.mark.parametrize("rows, row, column", [
    ([f"{SYN},,,,,,,,,,ok", ",,,,CC0-1.0,,,,,,"], 2, "video"),  # an empty video cell
    ([f"{SYN},nothex"], 1, "sha256"),
    ([f"{SYN},,abc"], 1, "start"),
    ([f"{SYN},,5,2"], 1, "end"),  # end before start (AnnotateConfig's own check, named by column)
    ([f"{SYN},,,,,,1.6,0.5"], 1, "scale"),  # camera height and scale
    ([f"{SYN},,,,,,-1"], 1, "camera_height"),
    ([f"{SYN},,,,,,,,,rain"], 1, "tags"),
    ([f"{SYN},,,,,,,,,,Bad Name"], 1, "name"),
    ([f"{SYN},,,,,,,,nomask.png"], 1, "mask"),
    ([f"{SYN},,,,,,,,,,a", f"{SYN},,,,,,,,,,a"], 2, "name"),  # a duplicate name
    (["missing.mp4"], 1, "video"),
    (["synthetic://x?seed=1&w=100&h=40&fps=6&frames=3"], 1, "video"),  # a malformed synthetic spec
])
def test_a_bad_row_is_refused_naming_its_row_and_column(tmp_path, rows, row, column):
    with pytest.raises(CatalogueRowError) as e:
        read_catalogue(_csv(tmp_path, *rows))
    assert (e.value.row, e.value.column) == (row, column)
    assert f"row {row}" in str(e.value) and f"column {column}" in str(e.value)


def test_an_empty_line_is_no_row(tmp_path):
    assert [r.name for r in read_catalogue(_csv(tmp_path, f"{SYN},,,,,,,,,,a", "", f"{SYN},,,,,,,,,,b"))] == ["a", "b"]


@pytest.mark.parametrize("text", ["video,colour\nx,y\n", "name\nabc\n", "video\n"])
def test_a_catalogue_without_rows_or_with_unknown_columns_is_refused(tmp_path, text):
    path = tmp_path / "c.csv"
    path.write_text(text)
    with pytest.raises(InvalidInputError):
        read_catalogue(path)
