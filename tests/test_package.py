"""The package's public names: every one importable, none hiding a module of the same name."""

import importlib
import types

import stt_env


def test_all_names_exist():
    missing = [n for n in stt_env.__all__ if not hasattr(stt_env, n)]
    assert missing == []


def test_no_public_function_shadows_a_module():
    for name in stt_env.__all__:
        try:
            module = importlib.import_module(f"stt_env.{name}")
        except ModuleNotFoundError:
            continue
        assert getattr(stt_env, name) is module, f"stt_env.{name} is not the module stt_env.{name}"


def test_modules_import_as_modules():
    for mod in ("environment", "evaluation", "verification"):
        m = importlib.import_module(f"stt_env.{mod}")
        assert isinstance(m, types.ModuleType)
    assert importlib.import_module("stt_env.verification").verify is stt_env.verify
    assert importlib.import_module("stt_env.evaluation").evaluate is stt_env.evaluate
    assert importlib.import_module("stt_env.environment").env is stt_env.env
