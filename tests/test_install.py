"""The installed package holds every module and data file of the tree.

The tests import the working tree (setup.cfg's pythonpath), as the binaries
they start do, so a file the wheel leaves out would show only here.
"""

import fnmatch
import importlib.metadata
import os

import pytest

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_PACKAGES = ('hexapod_suite', 'agents')
# setup.cfg's package_data.
_DATA = ('hexapod_suite/assets/*.xml', 'agents/trained/*.npz')


def _tree_files() -> list[str]:
  files = []
  for package in _PACKAGES:
    for folder, subfolders, names in os.walk(os.path.join(_ROOT, package)):
      subfolders[:] = [s for s in subfolders if s != '__pycache__']
      for name in names:
        path = os.path.relpath(os.path.join(folder, name), _ROOT)
        if name.endswith('.py') or any(
            fnmatch.fnmatch(path, pattern) for pattern in _DATA
        ):
          files.append(path)
  return files


def _installed() -> importlib.metadata.Distribution:
  """The installed distribution, not the tree's own metadata (pip writes
  an egg-info into the tree as it builds)."""
  for distribution in importlib.metadata.distributions(name='hexapod_suite'):
    located = os.path.abspath(
        str(distribution.locate_file('hexapod_suite/__init__.py'))
    )
    if not located.startswith(_ROOT + os.sep) and os.path.exists(located):
      return distribution
  pytest.skip('hexapod_suite is not installed, or only as the tree')


def test_the_installed_package_holds_every_file_of_the_tree():
  distribution = _installed()
  tree = _tree_files()
  assert len(tree) > 100 and 'hexapod_suite/assets/hexapod.xml' in tree
  missing = [
      path
      for path in tree
      if not os.path.isfile(str(distribution.locate_file(path)))
  ]
  assert not missing, f'not installed: {missing}'
