"""The documentation that is generated from the code is up to date."""

import importlib.util
import pathlib

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _make_api():
    spec = importlib.util.spec_from_file_location("make_api", ROOT / "docs" / "make_api.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_api_md_is_current():
    """docs/api.md is what docs/make_api.py writes from the docstrings now."""
    expected = _make_api().render()
    actual = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    assert actual == expected, "docs/api.md is out of date with the docstrings: run `python docs/make_api.py`"


#: The functions whose ``n_max`` sets the shape of the result and may be given by position
#: (docs/api.md, "Numerical options").
POSITIONAL_N_MAX = {
    "receptance_coefficients",
    "transfer_coefficients",
    "moving_receptance_coefficients",
    "moving_transfer_coefficients",
}
NUMERICAL_OPTIONS = {"n_harmonics", "n_max", "n_kappa", "n_nodes", "n_panels", "method", "solver"}


def test_numerical_options_are_keyword_only_as_documented():
    """docs/api.md: numerical options are keyword-only, but for ``n_max`` of the four coefficient
    functions.  Every public function's signature, read here."""
    import inspect

    import railvib_jax as rv

    positional = set()
    for name in rv.__all__:
        fn = getattr(rv, name)
        if not inspect.isfunction(inspect.unwrap(fn)) or name == "default_nodes":  # its one argument
            continue
        for p in inspect.signature(fn).parameters.values():
            if p.name in NUMERICAL_OPTIONS and p.kind is not p.KEYWORD_ONLY:
                positional.add((name, p.name))
    assert positional == {(name, "n_max") for name in POSITIONAL_N_MAX}
