
"""The config reference and the JSON Schema are generated from the loader's schema and cannot
drift: the committed files equal the generated text, every key is documented, and the JSON Schema
agrees with the loader on the shipped configs and on bad ones."""

from __future__ import annotations

import json
import re
from pathlib import Path

import jsonschema
import pytest
import yaml

from safesync.cli import app
from safesync.exceptions import ConfigError
from safesync.settings import load_experiment
from safesync.settings import schema as config_schema

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "docs" / "config_reference.md"
SCHEMA_FILE = ROOT / "configs" / "experiment.schema.json"
REGENERATE = ("regenerate with: safesync schema --markdown > docs/config_reference.md && "
              "safesync schema > src/safesync/shipped/configs/experiment.schema.json")
# Shipped experiments (configs/studies/ holds study files for `safesync report`, not experiments)
CONFIGS = sorted(p for p in (ROOT / "configs").glob("**/*.yaml") if "studies" not in p.parts)


def test_config_reference_is_the_generated_text():
    assert REFERENCE.read_text() == config_schema.markdown_reference(), REGENERATE


def test_shipped_json_schema_is_the_generated_one():
    assert SCHEMA_FILE.read_text() == config_schema.json_schema_text(), REGENERATE


def test_every_key_has_a_meaning_in_its_dataclass_docstring():
    missing = []
    for path, section in config_schema.sections():
        if not isinstance(section.cls, type) or section.cls is dict:
            continue
        docs = config_schema.field_docs(section.cls)
        missing += [f"{path}.{f.name}" for f in section.fields if not docs.get(f.name)]
    assert missing == [], "document these keys in the Attributes: of their dataclass"


def test_every_key_of_the_schema_is_in_the_reference():
    text = REFERENCE.read_text()
    for path, section in config_schema.sections():
        assert f"## `{path or 'top level'}`" in text
        for f in section.fields:
            assert f"| `{f.name}` |" in text


def test_schema_command_prints_it(capsys):
    assert app.main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out) == config_schema.json_schema()
    assert app.main(["schema", "--markdown"]) == 0
    assert capsys.readouterr().out == config_schema.markdown_reference()


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_configs_point_to_the_schema_and_satisfy_it(path):
    first = path.read_text().splitlines()[0]
    assert first.startswith("# yaml-language-server: $schema=")
    target = (path.parent / first.split("$schema=", 1)[1].strip()).resolve()
    assert target == SCHEMA_FILE.resolve()
    jsonschema.validate(yaml.safe_load(path.read_text()), json.loads(SCHEMA_FILE.read_text()))


@pytest.mark.parametrize(("override", "schema_says"), [
    ("controller.k_r=-1", r"^-1 is less than or equal to the minimum of 0"),  # bound
    ("delay.T=[1]", r"^\[1\] is not of type 'number'"),  # type
    ("plant.integrator=rk45", r"^'rk45' is not one of"),  # option
    ("output.figure_format=[gif]", r"^'gif' is not one of"),  # option in a list
    ("icl.stack_size=0", r"^0 is less than the minimum of 1"),  # integer bound
    ("safety.nonsense=1", r"'nonsense' was unexpected"),  # unknown key in an optional section
    ("name=a/b", r"^'a/b' does not match"),  # not a folder name (issue 16)
    ("name=" + "x" * 300, r"^'x{300}' is too long"),  # longer than the loader's 200 bytes
    ("sweep.grid={delay.T: []}", r"^\[\] should be non-empty"),  # an empty grid list (issue 16)
])
def test_json_schema_refuses_what_the_loader_refuses(override, schema_says):
    """The loader (independently) refuses each edit; the JSON Schema must refuse it too."""
    base = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
    with pytest.raises(ConfigError, match=re.escape(f"--set {override}: ")):
        load_experiment(base, [override])
    data = yaml.safe_load(base.read_text())
    key, value = override.split("=", 1)
    node = data
    *parents, last = key.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = yaml.safe_load(value)
    with pytest.raises(jsonschema.ValidationError, match=schema_says):

        jsonschema.validate(data, config_schema.json_schema())
