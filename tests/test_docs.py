"""The documents' links: every relative link and image names a file that
exists, and every #anchor a heading of its page (GitHub's slug rule)."""

import glob
import os
import re
import tempfile

from absl.testing import absltest

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_FENCED = re.compile(r'```.*?```', re.S)
_LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)\)')
_HEADING = re.compile(r'^#{1,6}\s+(.*)$', re.M)


def _pages() -> list[str]:
  return sorted(
      glob.glob(os.path.join(_ROOT, '*.md'))
      + glob.glob(os.path.join(_ROOT, 'docs', '**', '*.md'), recursive=True)
  )


def _text(path: str) -> str:
  with open(path, encoding='utf-8') as f:
    return _FENCED.sub('', f.read())


def slug(heading: str) -> str:
  """GitHub's anchor of a heading: lower case, spaces to hyphens, and only
  letters, digits, hyphens and underscores kept."""
  kept = (c for c in heading.strip().lower() if c.isalnum() or c in '-_ ')
  return ''.join(kept).replace(' ', '-')


def broken_links(path: str) -> list[str]:
  broken = []
  for link in _LINK.findall(_text(path)):
    if re.match(r'[a-z]+:', link):
      continue  # A URL or mailto: outside the repository.
    target, _, anchor = link.partition('#')
    resolved = (
        os.path.normpath(os.path.join(os.path.dirname(path), target))
        if target
        else path
    )
    if not os.path.exists(resolved):
      broken.append(link)
    elif anchor and anchor not in {
        slug(h) for h in _HEADING.findall(_text(resolved))
    }:
      broken.append(link)
  return broken


class DocsTest(absltest.TestCase):

  def test_the_readme_and_the_pages_are_found(self):
    names = {os.path.relpath(p, _ROOT) for p in _pages()}
    self.assertContainsSubset(
        {'README.md', 'WORKSPACE.md', 'docs/decisions/README.md'}, names
    )

  def test_every_link_resolves(self):
    broken = {os.path.relpath(p, _ROOT): broken_links(p) for p in _pages()}
    self.assertEqual({k: v for k, v in broken.items() if v}, {})

  def test_a_missing_page_or_heading_is_found_broken(self):
    with tempfile.TemporaryDirectory() as directory:
      path = os.path.join(directory, 'page.md')
      with open(path, 'w', encoding='utf-8') as f:
        f.write(
            '# A heading\n[a](page.md#a-heading) [b](gone.md) '
            '[c](#no-such-heading) [d](https://example.com)\n'
        )
      self.assertEqual(broken_links(path), ['gone.md', '#no-such-heading'])


if __name__ == '__main__':
  absltest.main()
