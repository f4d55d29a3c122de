"""The documentation is a set of files that link to each other: every relative markdown link in
README.md, CONTRIBUTING.md, bench/README.md and docs/*.md points at a file that exists, and the
README stays an entrance (at most 250 lines) with the rest in docs/."""
import re

import helpers

ROOT = helpers.ROOT
README_MAX_LINES = 250
# [text](target) and ![alt](target); a target ends at whitespace or ')' (an optional "title" follows)
LINK = re.compile(r'!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
FENCE = re.compile(r'^(```|~~~).*?^\1', re.S | re.M)


def doc_files():
    """The documentation files whose links are checked."""
    files = [ROOT / 'README.md', ROOT / 'CONTRIBUTING.md', ROOT / 'bench' / 'README.md']
    return files + sorted((ROOT / 'docs').glob('*.md'))


def relative_links(text):
    """The relative link targets of a markdown text, without their #anchor; code blocks and inline
    code are left out (a command's `[x](y)` is not a link)."""
    text = FENCE.sub('', text)
    text = re.sub(r'`[^`\n]*`', '', text)
    for target in LINK.findall(text):
        if re.match(r'^[a-z][a-z0-9+.-]*:', target, re.I) or target.startswith('#'):
            continue   # a URL (https:, mailto:) or an anchor in the same file
        yield target.split('#', 1)[0]


def test_the_link_finder_sees_links_and_skips_urls_anchors_and_code():
    text = ('see [a](docs/A.md) and ![fig](x/f.png "t") and [b](B.md#part), not [u](https://x.org)\n'
            'nor [c](#here) nor `[d](D.md)`\n```bash\necho [e](E.md)\n```\n')
    assert list(relative_links(text)) == ['docs/A.md', 'x/f.png', 'B.md']


def test_the_documentation_files_exist():
    for name in ('README.md', 'CONTRIBUTING.md', 'bench/README.md', 'docs/ROS.md', 'docs/INTERFACES.md',
                 'docs/OPERATIONS.md', 'docs/DESIGN.md', 'docs/SPEC.md'):
        assert (ROOT / name).is_file(), name


def test_every_relative_link_points_at_an_existing_file():
    broken = []
    for path in doc_files():
        for target in relative_links(path.read_text()):
            if not (path.parent / target).exists():
                broken.append(f'{path.relative_to(ROOT)}: {target}')
    assert not broken, 'links to no file:\n' + '\n'.join(broken)


def test_the_readme_is_an_entrance_of_at_most_250_lines():
    lines = (ROOT / 'README.md').read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, f'README.md has {len(lines)} lines, at most {README_MAX_LINES}'


def test_the_readme_links_every_docs_file():
    """A docs/ file that the entrance does not name is a file nobody finds."""
    links = set(relative_links((ROOT / 'README.md').read_text()))
    for path in sorted((ROOT / 'docs').glob('*.md')):
        assert f'docs/{path.name}' in links, f'README.md does not link docs/{path.name}'
