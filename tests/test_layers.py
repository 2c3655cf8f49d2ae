"""The suite's layer: hexapod_suite imports nothing of the agents."""

import ast
import glob
import os

import hexapod_suite


def _imported_modules(path):
  with open(path) as f:
    tree = ast.parse(f.read(), path)
  for node in ast.walk(tree):
    if isinstance(node, ast.Import):
      yield from (alias.name for alias in node.names)
    elif isinstance(node, ast.ImportFrom) and node.module:
      yield node.module


def test_the_suite_imports_nothing_of_the_agents():
  package = os.path.dirname(hexapod_suite.__file__)
  paths = glob.glob(os.path.join(package, '**', '*.py'), recursive=True)
  assert paths
  upward = {(os.path.relpath(path, package), name) for path in paths
            for name in _imported_modules(path)
            if name == 'agents' or name.startswith('agents.')}
  assert not upward
