"""The benchmark's static site: ``aero-bench site --out DIR``.

Built from the repository's own files and the latest published leaderboard JSON
(``docs/results/leaderboard_v<N>.json``, written by ``aero-bench leaderboard --publish docs/results``);
every page is generated, none is edited by hand.  The site is plain files with relative links and its
data embedded in the pages, so it works opened from disk (``file://``) and from any static host.

=========================  ===========================================================================
:mod:`.build`              what comes from where (:func:`build_site`)
:mod:`.markup`             Markdown and docstrings to HTML, links pointed into the site
:mod:`.reference`          the environment reference, generated from the docstrings and the live envs
:mod:`.leaderboard_data`   a published leaderboard JSON as the page's data (the paper's numbers beside)
:mod:`.leaderboard_page`   the leaderboard page's HTML (``static/leaderboard.js`` draws its tables)
:mod:`.examples`           the examples section (``examples/*.py``)
:mod:`.layout`             the frame of every page
:mod:`.command`            the subcommand's options
=========================  ===========================================================================
"""

from aero_bench.site.build import SiteError, build_site

__all__ = ["SiteError", "build_site"]
