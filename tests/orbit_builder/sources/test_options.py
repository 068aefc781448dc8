"""FetchOptions and its nested downloader options: typed, validated when built, JSON only at the boundary."""

from __future__ import annotations

import json

import pytest

from orbit_builder.sources.http import HttpOptions
from orbit_builder.sources.options import FetchOptions, dict_from_options, options_from_dict
from orbit_builder.sources.ytdlp import YtdlpOptions
from orbit_dataset.dataset.render_keys import RenderSettings
from orbit_dataset.errors import InvalidInputError


def test_a_mistyped_downloader_option_is_refused_when_the_options_are_built():
    with pytest.raises(InvalidInputError) as err:
        FetchOptions(http={"retires": 2})
    assert "retires" in str(err.value) and isinstance(err.value, ValueError)
    with pytest.raises(InvalidInputError) as err:
        FetchOptions(ytdlp={"cookie": "c.txt"})
    assert "cookie" in str(err.value)
    with pytest.raises(InvalidInputError):
        FetchOptions(allowed_kinds=("https", "ftp"))
    with pytest.raises(InvalidInputError):
        FetchOptions(max_offset_frames=-1)
    with pytest.raises(InvalidInputError):
        RenderSettings(crf="20")


def test_dicts_become_typed_options_and_cookies_live_in_one_place():
    opts = FetchOptions(http={"retries": 2, "plain_http_hosts": ["127.0.0.1"]}, ytdlp={"cookies": "c.txt"})
    assert isinstance(opts.http, HttpOptions) and opts.http.retries == 2
    assert opts.http.plain_http_hosts == ("127.0.0.1",)
    assert isinstance(opts.ytdlp, YtdlpOptions) and opts.cookies == "c.txt" == opts.ytdlp.cookies
    assert "cookies" not in {f for f in FetchOptions.__dataclass_fields__}


def test_options_survive_the_process_boundary_unchanged():
    opts = FetchOptions(allowed_kinds=["https", "synthetic"], keep_sources=True, http=HttpOptions(ca_bundle="x.pem"),
                        ytdlp=YtdlpOptions(js_runtimes=("node",), rate_limit=1000), max_offset_frames=3)
    assert opts.allowed_kinds == ("https", "synthetic")
    back = options_from_dict(FetchOptions, json.loads(json.dumps(dict_from_options(opts))))
    assert back == opts
    settings = RenderSettings(crf=12, antialias=False)
    assert options_from_dict(RenderSettings, json.loads(json.dumps(dict_from_options(settings)))) == settings
