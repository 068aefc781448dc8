"""``orbit show``: the CLI writes the recording of a clip (with predictions) and of an annotation
folder, and refuses a folder that is neither with what to do."""

from __future__ import annotations

import pytest

from orbit_dataset.cli import main
from tests.support.clip_videos import built_with_videos
from tests.support.rerun_read import chunks


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    _rel, data, preds = built_with_videos(tmp_path_factory.mktemp("cli-show"))
    return data, preds


def test_show_a_clip_with_predictions(built, tmp_path, capsys):
    data, preds = built
    out = tmp_path / "c1.rrd"
    assert main(["show", str(data), "c1", "--pred", str(preds["good"]), "--pred", f"d={preds['drift']}",
                 "--pred", str(preds["broken"]), "--every", "5", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out}: 30 frames, 6 frustums" in text
    assert "good: ok" in text and "d: failed (ate>0.4)" in text and "broken: failed (unreadable_prediction)" in text
    found = chunks(out)
    assert "/world/predictions/good/camera" in found and "/world/predictions/d/camera" in found
    assert len([e for e in found if e.startswith("/world/ground_truth/frustums/") and e.endswith("/image")]) == 6


def test_show_an_annotation(annotated, tmp_path, capsys):
    out = tmp_path / "review.rrd"
    assert main(["show", str(annotated.out), "-o", str(out)]) == 0
    assert "3 cross-validation crop(s)" in capsys.readouterr().out
    assert "/world/points" in chunks(out)


def test_show_refuses_what_it_cannot_show(built, tmp_path, capsys):
    data, _ = built
    assert main(["show", str(data)]) == 1
    assert "not an `orbit annotate` folder" in capsys.readouterr().err
    assert main(["show", str(data), "nope", "-o", str(tmp_path / "x.rrd")]) == 1
    assert "nope" in capsys.readouterr().err and not (tmp_path / "x.rrd").exists()
