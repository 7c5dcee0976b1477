import pytest

from walkswap.errors import PluginError
from walkswap.plugins import (describe_plugins, list_plugins, load_plugin,
                              parse_option_strings)

GOOD = """
import numpy as np

class FakeBackground:
    name = "fake-bg"
    api_version = 1
    options = {}
    def __init__(self, **options):
        self.frames = []
    def update(self, frame):
        self.frames.append(frame)
    def background(self):
        return np.mean(self.frames, axis=0).astype("float32")
"""

BROKEN_IMPORT = """
raise RuntimeError("this plugin is broken on purpose")
"""

BAD_PROTOCOL = """
class NoFit:
    name = "no-fit"
    api_version = 1
"""

NEWER_API = """
class Future:
    name = "future"
    api_version = 99
    def fit(self, problem):
        pass
"""


def test_builtins_are_listed_without_import():
    names = {(p.kind, p.name) for p in list_plugins()}
    assert ("background", "histogram-mode") in names
    assert ("background", "median") in names
    assert ("matcher", "stepwise") in names
    for p in list_plugins():
        assert p.obj is None  # nothing imported by listing
        if p.name in ("histogram-mode", "median"):
            assert p.distribution == "walkswap"


def test_fake_plugin_is_discovered_and_loaded(fake_plugins):
    fake_plugins("fakeplug-good", "1.2.3",
                 {"walkswap.background_models": {"fake-bg": "fakeplug_good:FakeBackground"}},
                 "fakeplug_good", GOOD)
    info = {p.name: p for p in list_plugins("background")}["fake-bg"]
    assert info.distribution == "fakeplug-good"
    assert info.version == "1.2.3"
    cls = load_plugin("background", "fake-bg")
    assert cls.name == "fake-bg"


def test_broken_plugin_reported_not_fatal(fake_plugins):
    fake_plugins("fakeplug-broken", "0.1",
                 {"walkswap.background_models": {"broken-bg": "fakeplug_broken:X"}},
                 "fakeplug_broken", BROKEN_IMPORT)
    infos = {p.name: p for p in describe_plugins("background")}
    assert "broken on purpose" in infos["broken-bg"].error
    assert infos["histogram-mode"].error is None  # others unaffected
    with pytest.raises(PluginError) as exc:
        load_plugin("background", "broken-bg")
    assert "broken-bg" in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("source,cls,message", [
    (BAD_PROTOCOL, "NoFit", "fit()"),
    (NEWER_API, "Future", "API version 99"),
])
def test_protocol_violations_named(fake_plugins, source, cls, message):
    fake_plugins("fakeplug-bad", "0.1",
                 {"walkswap.matchers": {"bad-matcher": f"fakeplug_bad:{cls}"}},
                 "fakeplug_bad", source)
    with pytest.raises(PluginError) as exc:
        load_plugin("matcher", "bad-matcher")
    assert message in str(exc.value)
    assert "bad-matcher" in str(exc.value)


def test_unknown_name_lists_available():
    with pytest.raises(PluginError) as exc:
        load_plugin("background", "histogram-mod")
    text = str(exc.value)
    assert "did you mean 'histogram-mode'" in text
    assert "median" in text


def test_parse_option_strings():
    assert parse_option_strings(["bins=32", "name=foo", "on=true", "x=0.5"]) == \
        {"bins": 32, "name": "foo", "on": True, "x": 0.5}
    with pytest.raises(PluginError):
        parse_option_strings(["novalue"])


def test_duplicate_name_is_reported_as_shadowed(fake_plugins):
    fake_plugins("fakeplug-dup", "0.2",
                 {"walkswap.background_models": {"median": "fakeplug_dup:X"}},
                 "fakeplug_dup", "X = 1\n")
    infos = [p for p in describe_plugins("background") if p.name == "median"]
    assert any(p.error is None and p.distribution == "walkswap" for p in infos)
    assert any(p.error and "shadowed" in p.error and p.distribution == "fakeplug-dup"
               for p in infos)
    assert load_plugin("background", "median").__module__.startswith("walkswap")
