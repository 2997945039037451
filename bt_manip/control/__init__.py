"""Control-flow nodes: composites, decorators and pure-logic leaves (py_trees semantics)."""
