"""Missing shared data: a skip on a developer's machine, a failure in CI (env ``CI`` set)."""
import pytest


def test_missing_data_skips_locally_and_fails_in_ci(require_data, tmp_path, monkeypatch):
    nowhere = tmp_path / "no-such-shoot"
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="no-such-shoot"):
        require_data(nowhere, "a shoot")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI is set"):
        require_data(nowhere, "a shoot")
    assert require_data(tmp_path, "a folder") == tmp_path            # present: handed back
