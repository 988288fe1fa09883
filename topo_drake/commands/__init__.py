"""The sub-commands of ``topo-drake`` (parser registration and handler, one module each):
``objects``, ``loops``, ``grasp`` and ``experiment``; ``options`` holds the option groups
they share and ``inputs`` the input stage of loops and grasp. ``topo_drake.cli`` assembles
the parser and runs ``main``; the argument types are in ``topo_drake.arguments``."""
