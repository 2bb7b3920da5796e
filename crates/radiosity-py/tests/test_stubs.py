"""The typed settings stub is what the option table makes now, and the docstrings cover it."""

from pathlib import Path

import radiosity
from radiosity import _stubgen

STUB = Path(radiosity.__file__).with_name("settings.pyi")
SOURCE_STUB = Path(__file__).resolve().parents[1] / "python" / "radiosity" / "settings.pyi"


def test_the_settings_stub_is_generated_from_the_option_table():
    expected = _stubgen.source()
    committed = SOURCE_STUB.read_text()
    assert committed == expected, (
        "settings.pyi is stale: run `python -m radiosity._stubgen > "
        "crates/radiosity-py/python/radiosity/settings.pyi`"
    )


def test_every_option_is_typed_and_documented():
    text = _stubgen.source()
    doc = radiosity.Scene.solve.__doc__
    for key, _stage, help_text in radiosity.options():
        assert f"    {key}: " in text, key
        assert key in doc and help_text[:40] in doc, key


def test_the_stubs_are_installed_with_the_package():
    assert STUB.is_file()
    assert Path(radiosity.__file__).with_name("py.typed").is_file()
