"""Helpers shared by the tests, imported as `tests.support.<module>`.

pytest's `--import-mode=importlib` (pyproject) names every test file after its path under the
rootdir (`tests.service.advisory.test_service`), so `tests.support` resolves from there without
any change to `sys.path`. Only the standard library and `zenoh` here, no project code, so the
black-box tests (tests/service/activemap/test_cli.py) may use it too.
"""
