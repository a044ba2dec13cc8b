"""What a command imports before it needs it (behaviour, not time: the modules in `sys.modules`).

Every `cosim` process paid for the whole stack up front: `import cosim.scenario.loader` built the
schema, whose limits came from the bridge core, which imported scipy.linalg (0.25 s, with the
numpy submodules scipy's array-API layer pulls in); `cosim run missing.toml` took 0.7 s of CPU
to say the file is missing. Now the file is read before the schema is imported, the schema does
not import scipy or numba, and `cosim check` reports a document's errors before the master and
the FMU cores are imported. Each check runs in a fresh interpreter.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

HEAVY = (
    "pydantic",
    "numpy",
    "scipy",
    "scipy.linalg",
    "scipy.sparse",
    "numba",
    "fmpy",
    "cosim.master",
    "cosim.fmu",
)


def _imported(code: str, cwd) -> tuple[dict, str]:
    """Run `code` in a new interpreter; which of HEAVY it imported, and its stderr."""
    script = textwrap.dedent(code) + textwrap.dedent(
        f"""
        import json, sys
        print(json.dumps({{m: m in sys.modules for m in {HEAVY!r}}}))
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], cwd=cwd, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stderr


def _cli(args: list[str]) -> str:
    return f"""
        from cosim.cli import main
        try:
            main({args!r})
        except SystemExit as exc:
            assert exc.code == 2, exc.code
        """


def _loaded(found: dict) -> list[str]:
    return [name for name, present in found.items() if present]


def test_the_loader_imports_neither_pydantic_nor_numpy(tmp_path):
    found, _ = _imported("import cosim.scenario.loader\nimport cosim.scenario\n", tmp_path)
    assert _loaded(found) == []


def test_the_schema_imports_no_scipy_and_no_numba(tmp_path):
    found, _ = _imported("import cosim.scenario.schema\nimport vbi_fmus.bridge.vbi_bridge\n", tmp_path)
    assert found["pydantic"] and found["numpy"]  # the schema itself: validation and the cores' limits
    assert not any(found[m] for m in ("scipy", "scipy.linalg", "scipy.sparse", "numba", "fmpy"))


def test_help_imports_nothing_heavy(tmp_path):
    found, _ = _imported(
        "from cosim.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n", tmp_path
    )
    assert _loaded(found) == []


def test_a_missing_scenario_file_is_reported_before_the_schema_is_imported(tmp_path):
    found, stderr = _imported(_cli(["run", "missing.toml"]), tmp_path)
    assert stderr.strip() == "error: missing.toml: scenario file not found"
    assert _loaded(found) == []


@pytest.mark.parametrize("command", ["check", "run"])
def test_a_document_error_is_reported_before_the_master_and_the_fmu_cores(tmp_path, command):
    (tmp_path / "bad.toml").write_text("schema_version = 1\n[simulation]\ndt = -1.0\n")
    found, stderr = _imported(_cli([command, "bad.toml"]), tmp_path)
    assert stderr.startswith("error: bad.toml: ") and "simulation.dt: expected a number > 0" in stderr
    assert not any(
        found[m] for m in ("scipy", "scipy.linalg", "scipy.sparse", "numba", "fmpy", "cosim.master")
    )


def test_reading_results_loads_no_fmu_code(tmp_path):
    found, _ = _imported("import cosim.results\n", tmp_path)
    assert not any(found[m] for m in ("fmpy", "cosim.fmu", "cosim.master", "scipy", "numba", "pydantic"))
