"""Layers only import downwards, and no module imports itself back.

Every import of every module under hexapod_suite/ and agents/ counts,
those inside functions too (a deferred import is still a dependency).
`python tests/test_layering.py --print` prints the package-level graph.
"""

import ast
import os
import sys
from typing import Iterator

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_PACKAGES = ('hexapod_suite', 'agents')
# Lowest first: a module may import its own layer's and those below.
_LAYERS = (
    ('hexapod_suite',),
    ('agents.backends',),
    ('agents.ars',),
    ('agents.recording',),
    ('agents.measuring',),
    ('agents.studies', 'agents.ppo'),
    ('agents',),  # The binaries, agents/cli among them.
)


def module_names() -> dict[str, str]:
  """Every module of the packages: dotted name -> file."""
  names = {}
  for package in _PACKAGES:
    for folder, _, files in os.walk(os.path.join(_ROOT, package)):
      for file in files:
        if file.endswith('.py'):
          path = os.path.join(folder, file)
          parts = os.path.relpath(path, _ROOT)[:-3].split(os.sep)
          if parts[-1] == '__init__':
            parts.pop()
          names['.'.join(parts)] = path
  return names


def _imported(tree: ast.AST, known) -> Iterator[str]:
  """The project's modules that `tree` imports, anywhere in it."""
  for node in ast.walk(tree):
    if isinstance(node, ast.Import):
      for alias in node.names:
        yield alias.name
    elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
      for alias in node.names:
        name = f'{node.module}.{alias.name}'
        yield name if name in known else node.module


def import_edges() -> set[tuple[str, str]]:
  """(importer, imported) for every import between the project's modules."""
  names = module_names()
  edges = set()
  for name, path in names.items():
    with open(path, encoding='utf-8') as file:
      tree = ast.parse(file.read(), path)
    for imported in _imported(tree, names):
      if imported in names and imported != name:
        edges.add((name, imported))
  return edges


def layer(module: str) -> int:
  """The index in `_LAYERS` of the longest prefix that holds `module`."""
  best, length = None, -1
  for index, prefixes in enumerate(_LAYERS):
    for prefix in prefixes:
      if (module == prefix or module.startswith(prefix + '.')) and len(
          prefix
      ) > length:
        best, length = index, len(prefix)
  return best


def package(module: str) -> str:
  """The layer prefix that holds `module` (a binary: `agents.<name>`;
  agents/cli counts as one)."""
  for prefixes in _LAYERS[:-1]:
    for prefix in prefixes:
      if module == prefix or module.startswith(prefix + '.'):
        return prefix
  return module if not module.startswith('agents.cli') else 'agents.cli'


def upward(edges) -> list[tuple[str, str]]:
  return sorted((a, b) for a, b in edges if layer(b) > layer(a))


def cycles(edges) -> list[list[str]]:
  """The strongly connected components of more than one module."""
  graph = {}
  for a, b in edges:
    graph.setdefault(a, set()).add(b)
    graph.setdefault(b, set())
  index, low, stack, on_stack, found = {}, {}, [], set(), []

  def visit(node):  # Tarjan's algorithm.
    index[node] = low[node] = len(index)
    stack.append(node)
    on_stack.add(node)
    for after in sorted(graph[node]):
      if after not in index:
        visit(after)
        low[node] = min(low[node], low[after])
      elif after in on_stack:
        low[node] = min(low[node], index[after])
    if low[node] == index[node]:
      component = []
      while True:
        member = stack.pop()
        on_stack.discard(member)
        component.append(member)
        if member == node:
          break
      if len(component) > 1:
        found.append(sorted(component))

  for node in sorted(graph):
    if node not in index:
      visit(node)
  return found


def package_graph(edges) -> dict[str, set[str]]:
  graph = {}
  for a, b in edges:
    if package(a) != package(b):
      graph.setdefault(package(a), set()).add(package(b))
  return graph


def test_every_module_has_a_layer():
  assert [m for m in module_names() if layer(m) is None] == []


def test_no_import_points_up_a_layer():
  offending = upward(import_edges())
  assert not offending, 'Imports up a layer:\n' + '\n'.join(
      f'  {a} -> {b}' for a, b in offending
  )


def test_no_modules_import_each_other_in_a_circle():
  found = cycles(import_edges())
  assert not found, 'Import cycles:\n' + '\n'.join(
      '  ' + ' <-> '.join(c) for c in found
  )


def test_an_upward_import_and_a_circle_are_found():
  edges = {
      ('agents.ars.training', 'agents.recording.rerun_log'),
      ('agents.backends.lanes', 'agents.backends.local'),
      ('agents.backends.local', 'agents.backends.lanes'),
  }
  assert upward(edges) == [
      ('agents.ars.training', 'agents.recording.rerun_log')
  ]
  assert cycles(edges) == [['agents.backends.lanes', 'agents.backends.local']]


def test_imports_inside_functions_count():
  tree = ast.parse('def f():\n  from agents.ars import training\n')
  assert list(_imported(tree, {'agents.ars.training'})) == [
      'agents.ars.training'
  ]


def test_the_suite_imports_nothing_of_the_agents():
  assert [
      (a, b)
      for a, b in import_edges()
      if a.startswith('hexapod_suite') and b.startswith('agents')
  ] == []


def _print() -> None:
  edges = import_edges()
  graph = package_graph(edges)
  order = sorted(
      graph.keys() | {b for bs in graph.values() for b in bs},
      key=lambda p: (layer(p), p),
  )
  for name in order:
    below = sorted(graph.get(name, ()), key=lambda p: (layer(p), p))
    print(f'{name} -> {", ".join(below) or "(nothing)"}')
  for a, b in upward(edges):
    print(f'UP: {a} -> {b}')
  for component in cycles(edges):
    print('CYCLE: ' + ' <-> '.join(component))


if __name__ == '__main__':
  if sys.argv[1:] != ['--print']:
    sys.exit(f'usage: {sys.argv[0]} --print')
  _print()
