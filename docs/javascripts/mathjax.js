// MathJax 3 typesets only what is maths: the spans pymdownx.arithmatex makes of the pages' and docstrings'
// $...$ (as \(...\) and \[...\]), and the Markdown cells of the notebook pages (mkdocs-jupyter leaves their
// $...$ as written; its own MathJax 2 loader is empty). Everything else is left alone: an element with a class
// is ignored with all it holds unless its class is one of those (the theme gives every container a class),
// inside one of those only classless elements (paragraphs, lists) are read, and <code>/<pre> never.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"], ["$", "$"]],
    displayMath: [["\\[", "\\]"], ["$$", "$$"]],
    processEscapes: true,
    processEnvironments: true
  },
  options: {ignoreHtmlClass: ".+", processHtmlClass: "arithmatex|jp-MarkdownOutput"}
};
document$.subscribe(() => { MathJax.typesetPromise && MathJax.typesetPromise(); });
