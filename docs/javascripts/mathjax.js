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
  }
};

// Re-typeset after instant navigation (mkdocs-material's document$ observable).
if (typeof document$ !== "undefined") {
  document$.subscribe(() => {
    MathJax.startup.output.clearCache();
    MathJax.typesetClear();
    MathJax.texReset();
    MathJax.typesetPromise();
  });
}
