"""Pictures: matplotlib figures of the paper and the meshcat browser view.

Leaf modules: core modules never import this package. matplotlib (``pip install
"ovf-pin[viz]"``) and meshcat are imported only when a function here is called.
"""
