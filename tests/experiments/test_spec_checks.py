"""A spec file is checked whole when it is read: every mistake is one error naming the
file, the key and what is known, before any run starts (exit code 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ba2c.cli import main
from ba2c.errors import UsageError
from ba2c.experiments import load_spec_file
from ba2c.experiments.specs import get_spec

GOOD_VARIANT = '[[variants]]\nlabel = "a"\noverrides = { n_envs = 8 }\n'


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('name = "x"\nstep = 100\n' + GOOD_VARIANT, "unknown key 'step' (did you mean 'steps'?)"),
        ('name = "x"\nseed = 3\n' + GOOD_VARIANT, "unknown key 'seed' (did you mean 'seeds'?)"),
        (
            'name = "x"\n[[variants]]\nlabel = "a"\noverride = { gamma = 0.9 }\n',
            "variant 1: unknown key 'override' (did you mean 'overrides'?); the known keys "
            "are label, algorithm, overrides",
        ),
        (
            'name = "x"\n[[variants]]\nlabel = "a"\noverrides = { gama = 0.9 }\n',
            "variant 1 ('a'): unknown config field(s) ['gama']",
        ),
        (
            'name = "x"\n[[variants]]\nlabel = "a"\noverrides = { seed = 1 }\n',
            "overrides cannot set seed",
        ),
        ('name = "x"\nsteps = "many"\n' + GOOD_VARIANT, "steps='many': must be an integer >= 1"),
        ('name = "x"\nseeds = 0\n' + GOOD_VARIANT, "seeds=0: must be an integer >= 1"),
        (
            'name = "x"\nenvs = ["Pendulum-v9"]\n' + GOOD_VARIANT,
            "unknown environment 'Pendulum-v9'",
        ),
        (
            'name = "x"\nenvs = ["CartPole-v1"]\n' + GOOD_VARIANT,
            "CartPole-v1: BA2C cannot run it: BA2C and BOAC need a continuous action space",
        ),
        ('name = "x"\nenvs = "Pendulum-v1"\n' + GOOD_VARIANT, "envs must be a non-empty list"),
        ('name = "x"\n', "the spec has no variants, so it would run nothing"),
        ('title = "x"\n' + GOOD_VARIANT, "name: give the experiment a name"),
        ('name = "x"\n[[variants]]\nlabel = "a"\nalgorithm = "sac"\n', "algorithm 'sac'"),
        ('name = "x\n', "not a valid TOML file"),
    ],
)
def test_a_spec_mistake_is_one_error_naming_file_and_key(tmp_path, capsys, body, message):
    path = tmp_path / "mine.toml"
    path.write_text(body)
    with pytest.raises(UsageError, match=None) as caught:
        load_spec_file(path)
    assert str(caught.value).startswith(f"{path}: ") and message in str(caught.value)
    results = tmp_path / "results"
    assert main(["experiment", "run", str(path), "--results", str(results)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (results / "runs").exists()  # nothing ran


def test_a_json_spec_is_checked_the_same_way(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text('{"name": "x", "stpes": 5, "variants": [{"label": "a"}]}')
    with pytest.raises(UsageError, match="unknown key 'stpes' \\(did you mean 'steps'\\?\\)"):
        load_spec_file(path)


def test_a_good_spec_still_reads(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('name = "x"\nsteps = 64\nseeds = 2\nenvs = ["Pendulum-v1"]\n' + GOOD_VARIANT)
    spec = load_spec_file(path)
    assert (spec.steps, spec.seeds, spec.envs) == (64, 2, ("Pendulum-v1",))
    assert spec.variants[0].overrides == {"n_envs": 8}


def test_a_missing_spec_file_is_named_as_a_file(tmp_path):
    missing = tmp_path / "nowhere.toml"
    with pytest.raises(FileNotFoundError, match=f"spec file {missing}: no such file"):
        get_spec(str(missing))
    with pytest.raises(UsageError, match="unknown experiment 'fig99'"):
        get_spec("fig99")


def test_spec_file_of_the_readme_reads(tmp_path):
    """The spec example in the README is valid as written."""
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    if "```toml" not in readme:
        pytest.skip("the README shows no spec file")
    block = readme.split("```toml", 1)[1].split("```", 1)[0]
    path = tmp_path / "readme.toml"
    path.write_text(block)
    load_spec_file(path)
