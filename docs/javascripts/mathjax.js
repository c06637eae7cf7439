// MathJax 3 configuration for pymdownx.arithmatex (generic mode), as recommended by mkdocs-material,
// and for the tutorials rendered by mkdocs-jupyter, whose Markdown cells keep $...$ and $$...$$.
//
// Which text is read as math: MathJax walks the page and, for each element, decides from its class:
// an element whose class matches processHtmlClass is processed, one whose class matches ignoreHtmlClass
// is skipped *with its descendants* (until a processHtmlClass element inside). ignoreHtmlClass ".+"
// matches every non-empty class, so the theme's containers (md-container, md-content, ...) are skipped,
// and math is found only inside .arithmatex spans and .jp-RenderedMarkdown cells. It must not match the
// empty class: the <p> and <li> inside a notebook's Markdown cell have none, and the former pattern
// ".*|" matched "" and so skipped them (the tutorials rendered no formula at all).
//
// MathJax itself (javascripts/mathjax/tex-chtml.js, listed after this file in mkdocs.yml) is served
// with the site, so formulas render offline; docs/_ext/hooks.py copies it in.
//
// Each formula is typeset once: one visible mjx-container per formula of the source. MathJax adds to it,
// hidden, the formula as MathML (mjx-assistive-mml), which screen readers read; that is kept. The site
// loads the TeX-only component (tex-chtml.js): the combined tex-mml-chtml.js also reads MathML, and the
// re-typeset below (which runs on the first load too) then typeset that hidden MathML again, so every
// formula held a second mjx-container. tests/test_site_browser.py counts them in headless Chromium.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"], ["$", "$"]],
    displayMath: [["\\[", "\\]"], ["$$", "$$"]],
    processEscapes: true,
    processEnvironments: true
  },
  options: {
    ignoreHtmlClass: ".+",
    processHtmlClass: "arithmatex|jp-RenderedMarkdown"
  },
  startup: {
    // Typeset once per page, here, not also on MathJax's own start-up: the theme's document$ emits the
    // page when it is loaded and again after each instant navigation (it replays its last page to a late
    // subscriber, so this also runs when MathJax starts after the page is ready). The former config let
    // MathJax typeset on start-up and then re-typeset on document$ after clearCache(): that emptied the
    // style sheet of the characters already drawn, and with nothing new to typeset every formula was left
    // invisible (zero width), which only the second copy typeset from the assistive MathML had hidden.
    typeset: false,
    ready() {
      MathJax.startup.defaultReady();
      // chained on startup.promise, as MathJax's docs advise, so that typesets never overlap (and a
      // test can await the last one)
      const typeset = () => {
        MathJax.startup.promise = MathJax.startup.promise.then(() => {
          MathJax.startup.output.clearCache();
          MathJax.typesetClear();
          MathJax.texReset();
          return MathJax.typesetPromise();
        });
        return MathJax.startup.promise;
      };
      if (typeof document$ !== "undefined") {
        document$.subscribe(typeset);
      } else {
        typeset();
      }
    }
  }
};
