"""MkDocs hooks of the foulingjax site: the scene parameter tables are generated from
the scene declarations (foulingjax.declare), so the docs cannot drift from the code."""

import importlib
import re

_TABLE = re.compile(r"\{\{\s*scene_table\(\s*\"([\w.]+):(\w+)\"\s*\)\s*\}\}")


def on_page_markdown(markdown, page, config, files):
    from foulingjax import declare

    def table(m):
        cls = getattr(importlib.import_module(m.group(1)), m.group(2))
        return declare.table(cls)

    return _TABLE.sub(table, markdown)
