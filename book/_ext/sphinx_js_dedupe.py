"""Drop the second copy of each inline <script> that Sphinx 7.4 emits (sphinx-doc/sphinx#13402).

Sphinx 7.x registers an ``app.add_js_file(None, body=...)`` script twice (once as filename
None, once as ''), so sphinx-thebe's ``const THEBE_JS_URL`` is declared twice and every page
throws "Identifier 'THEBE_JS_URL' has already been declared". Fixed upstream in Sphinx 8.2.2,
which jupyter-book 1.x (sphinx~=7.0) cannot use.
"""


def _dedupe_scripts(app, pagename, templatename, context, doctree):
    seen, scripts = set(), []
    for js in context.get("script_files", []):
        key = (js.filename or "", js.priority, tuple(sorted(js.attributes.items())))
        if key not in seen:
            seen.add(key)
            scripts.append(js)
    context["script_files"] = scripts


def setup(app):
    app.connect("html-page-context", _dedupe_scripts)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
