"""Where a run was measured (harness.reporting.provenance): the machine and the package versions."""

from importlib import metadata

from harness.reporting.provenance import PACKAGES, platform_line, run_platform


def test_run_platform_names_the_installed_versions():
    info = run_platform()
    assert set(info["packages"]) == set(PACKAGES)
    assert info["packages"]["numpy"] == metadata.version("numpy")
    assert info["packages"]["torch"] == metadata.version("torch")
    assert info["cpu_count"] >= 1 and info["cpu_model"]
    line = platform_line(info)
    assert f"numpy {metadata.version('numpy')}" in line and info["cpu_model"] in line


def test_a_run_made_before_it_has_no_platform_line():
    assert platform_line(None) == "" and platform_line({}) == ""


def test_a_package_not_installed_is_none(monkeypatch):
    monkeypatch.setattr("harness.reporting.provenance.PACKAGES", ("numpy", "no-such-package-xyz"))
    info = run_platform()
    assert info["packages"] == {"numpy": metadata.version("numpy"), "no-such-package-xyz": None}
    assert "no-such-package-xyz" not in platform_line(info)
