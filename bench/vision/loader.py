"""Loads a Python file as a module: bench/vision/run has no .py to import it by."""
import importlib.machinery
import importlib.util


def load(name, path):
    """The Python file at path, executed as the module name."""
    loader = importlib.machinery.SourceFileLoader(name, path)
    module = importlib.util.module_from_spec(importlib.util.spec_from_loader(name, loader))
    loader.exec_module(module)
    return module
